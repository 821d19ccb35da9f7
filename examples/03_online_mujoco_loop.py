"""The scaler as a real client would run it: one call per 1 ms control period, driving
MuJoCo's own simulation of the robot, with a time law the operator changes mid-run.

    python examples/03_online_mujoco_loop.py            # headless: prints the worst limit ratios, draws them
    python examples/03_online_mujoco_loop.py --view     # with MuJoCo's viewer, where a display exists

The loop, every period T = 1 ms:
1. the operator's time law gives the reference u_d, u̇_d (path speed 1.0, then 2.5 from
   t = 1.5 s: faster than the limits allow, then a stop at t = 3 s);
2. ``step(state, reference)`` (:func:`jaxscale.compile_step`) gives the scaled u and the
   path's joint reference q, q̇, q̈ within the paper's five limits (§V: q̇, q̈, q⃛, τ, τ̇);
3. a computed-torque controller, τ = ID(q, q̇, q̈) + Kp (q − q_m) + Kv (q̇ − q̇_m), with MuJoCo's
   ``mj_inverse`` as ID, drives the plant: MuJoCo's ``mj_step`` on the robot's MJCF as it
   is (friction loss through MuJoCo's constraint solver, not the scaler's smooth model), five
   plant steps per period.

The scaler's limits hold on its reference by construction; what the plant applies differs by
the tracking error and the friction model, and both are printed. Runs in well under a minute
on a 2-core CPU (most of it compiling the step).
"""

from __future__ import annotations

import argparse
import os
import time

import jax

jax.config.update("jax_enable_x64", True)
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

import jaxscale as js  # noqa: E402


def operator_speed(t: float) -> float:
    """The path speed the operator asks for at time t: 1.0, then 2.5, then a stop."""
    return 1.0 if t < 1.5 else (2.5 if t < 3.0 else 0.0)


def main(view: bool = False, duration: float = 4.0, plot: str | None = None) -> dict:
    limits = js.paper.rp_limits()
    robot = js.load_robot("rp")
    scaler = js.Scaler(js.paper.rp_ellipse(),
                       js.BoundsEstimator(limits, robot=robot, lookahead=js.Lookahead(16)), dt=1e-3)
    t0 = time.perf_counter()
    step = js.compile_step(scaler)
    print(f"compiled the step in {time.perf_counter() - t0:.1f} s")

    plant = mujoco.MjModel.from_xml_path(str(js.model_path("rp")))  # the MJCF as it is: real friction loss
    data = mujoco.MjData(plant)
    ref_model = js.mj_model("rp")  # the controller's inverse-dynamics model (friction left to feedback)
    ref_data = mujoco.MjData(ref_model)
    data.qpos[:] = np.asarray(scaler.path(0.0))  # the robot starts at rest at the path's start
    substeps = round(scaler.dt / plant.opt.timestep)
    kp, kv = np.array([900.0, 900.0]), np.array([60.0, 60.0])

    state = js.scaler_init(scaler)
    u_d, n = 0.0, round(duration / scaler.dt)
    rec = {k: [] for k in ("t", "u", "u_d", "dq", "ddq", "dddq", "tau", "dtau", "tau_applied", "err")}
    calls = []
    viewer = None
    if view and (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        from mujoco import viewer as mj_viewer

        viewer = mj_viewer.launch_passive(plant, data)
    elif view:
        print("no display: running without the viewer")
    for k in range(n):
        t = k * scaler.dt
        s_d = operator_speed(t)
        u_d = min(u_d + s_d * scaler.dt, float(scaler.path.u_end))
        reference = js.Reference(u_d, s_d if u_d < float(scaler.path.u_end) else 0.0, 0.0, 0.0)
        c0 = time.perf_counter()
        state, sample = step(state, reference)
        calls.append(time.perf_counter() - c0)
        q, dq, ddq = (np.asarray(x) for x in (sample.q, sample.dq, sample.ddq))
        ref_data.qpos[:], ref_data.qvel[:], ref_data.qacc[:] = q, dq, ddq
        mujoco.mj_inverse(ref_model, ref_data)
        tau = ref_data.qfrc_inverse + kp * (q - data.qpos) + kv * (dq - data.qvel)
        data.ctrl[:] = tau
        for _ in range(substeps):
            mujoco.mj_step(plant, data)
        rec["t"].append(t)
        rec["u"].append(float(sample.u))
        rec["u_d"].append(u_d)
        for key, x in (("dq", dq), ("ddq", ddq), ("dddq", sample.dddq), ("tau", sample.extra.tau),
                       ("dtau", sample.extra.dtau), ("tau_applied", tau)):
            rec[key].append(np.asarray(x, float))
        rec["err"].append(float(np.max(np.abs(q - data.qpos))))
        if viewer is not None:
            if not viewer.is_running():
                break
            viewer.sync()
            time.sleep(max(0.0, scaler.dt - (time.perf_counter() - c0)))
    if viewer is not None:
        viewer.close()

    rec = {k: np.asarray(v) for k, v in rec.items()}

    def ratio(x, lim):  # the largest |x| as a fraction of the limit on its side
        x = np.asarray(x)
        return float(np.max(np.where(x >= 0, x / np.asarray(lim.hi), x / np.asarray(lim.lo))))

    applied_rate = np.diff(rec["tau_applied"], axis=0) / scaler.dt
    worst = {"q̇": ratio(rec["dq"], limits.qd), "q̈": ratio(rec["ddq"], limits.qdd), "q⃛": ratio(rec["dddq"], limits.qddd),
             "τ (model)": ratio(rec["tau"], limits.tau), "τ̇ (model)": ratio(rec["dtau"], limits.taud),
             "τ (applied)": ratio(rec["tau_applied"], limits.tau), "τ̇ (applied)": ratio(applied_rate, limits.taud)}
    print("worst limit ratio over the run (1 = at the limit):")
    for name, r in worst.items():
        print(f"  {name:12s} {r:.3f}")
    lag = rec["u_d"] - rec["u"]
    print(f"u at t = {duration:.1f} s: {rec['u'][-1]:.6f}, the operator stopped u_d at {rec['u_d'][-1]:.6f} "
          f"(u went {rec['u'][-1] - rec['u_d'][-1]:+.1e} past it); largest lag u_d − u {np.max(lag):.3f}; "
          f"largest tracking error |q − q_m| {np.max(rec['err']):.2e}")
    us = np.asarray(calls[10:]) * 1e6
    print(f"step call: median {np.median(us):.0f} µs, p99 {np.percentile(us, 99):.0f} µs over {len(us)} calls")
    out = {"worst": worst, "u": rec["u"], "u_d": rec["u_d"], "t": rec["t"]}
    if plot:
        draw(plot, rec, limits, scaler.dt)
    return out


def draw(path: str, rec: dict, limits: js.JointLimits, dt: float) -> None:
    """u against the operator's u_d, and each limit's ratio along the run (1: at the limit)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = rec["t"]
    fig, ax = plt.subplots(1, 2, figsize=(11, 3.6))
    ax[0].plot(t, rec["u_d"], "--", label="u_d (operator)")
    ax[0].plot(t, rec["u"], label="u (scaled)")
    ax[0].set_xlabel("t [s]")
    ax[0].legend(fontsize=8)
    side = lambda x, lim: np.max(np.where(x >= 0, x / np.asarray(lim.hi), x / np.asarray(lim.lo)), axis=1)  # noqa: E731
    for key, lim, name in (("dq", limits.qd, "q̇"), ("ddq", limits.qdd, "q̈"), ("dddq", limits.qddd, "q⃛"),
                           ("tau", limits.tau, "τ (model)"), ("dtau", limits.taud, "τ̇ (model)")):
        ax[1].plot(t, side(rec[key], lim), lw=0.8, label=name)
    ax[1].plot(t[1:], side(np.diff(rec["tau_applied"], axis=0) / dt, limits.taud), lw=0.6, alpha=0.6,
               label="τ̇ (applied)")
    ax[1].axhline(1.0, color="k", lw=0.6)
    ax[1].set_ylim(-0.05, 1.6)
    ax[1].set_xlabel("t [s]")
    ax[1].set_ylabel("fraction of the limit")
    ax[1].legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--view", action="store_true", help="show MuJoCo's passive viewer (needs a display)")
    parser.add_argument("--duration", type=float, default=4.0, help="seconds to run (default 4)")
    parser.add_argument("--plot", default="03_online_mujoco_loop.png", help="PNG to write ('' for none; matplotlib)")
    args = parser.parse_args()
    main(args.view, args.duration, args.plot or None)

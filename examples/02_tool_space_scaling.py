"""Operational-space scaling on the 7-DOF arm (thesis ch. 3).

    python examples/02_tool_space_scaling.py [--speed 0.3] [--lookahead 16] [--json out.json] [--plot F.png]

The Panda's tool (gripper pointing down) draws

- ``line``: a straight line at 6 cm from the axis of joint 1, where the arm is near its
  shoulder singularity (joint 1 turns by ~2.8 rad over 0.7 m; at the tool speed limit the
  joints would need up to 1.92 × their velocity limit, printed as ``unscaled``), and
- ``circle``: a circle of radius 0.12 m, turning the gripper by 90° about its axis,

each from rest to rest, the reference u_d = speed·t asking for more than the tool speed
limit. Limits: the Panda's joint velocity, acceleration and jerk limits; tool linear
velocity ±0.25 m/s, acceleration ±2 m/s², jerk ±20 m/s³ per component and angular ±1 rad/s,
±5 rad/s², ±50 rad/s³. Joint references by inverse kinematics (joint 3 held at 0).

Each run is re-checked outside jaxscale: the tool pose of the sampled q by MuJoCo's C API
(``mj_kinematics``), its twist, acceleration and jerk by finite differences, and the joint
velocity, acceleration and jerk by finite differences of q; the tool's distance from the
path is measured at each sample. ``unscaled`` is the same path at the constant tool speed
0.25 m/s (the tool limit), without the scaler: what the joints would have to do.
"""

from __future__ import annotations

import argparse
import json
import time

import jax

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxscale as js  # noqa: E402

DT = 1e-3
DOWN = np.diag([1.0, -1.0, -1.0])  # gripper pointing down
HOME = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
V_TOOL, W_TOOL = 0.25, 1.0


def sym(x) -> js.Limit:
    x = np.asarray(x, float)
    return js.limit(-x, x)


TOOL_LIMITS = js.ToolLimits(v=sym([V_TOOL] * 3 + [W_TOOL] * 3), a=sym([2.0] * 3 + [5.0] * 3),
                            j=sym([20.0] * 3 + [50.0] * 3))


def tool_paths() -> dict[str, js.ToolPath]:
    return {
        "line": js.tool_line([0.06, -0.35, 0.45], [0.06, 0.35, 0.45], DOWN),
        "circle": js.tool_circle([0.45, 0.0, 0.30], 0.12, start=(-1.0, 0.0, 0.0), rotation=DOWN,
                                 turn=((0.0, 0.0, 1.0), np.pi / 2)),
    }


def joint_path(robot: js.Robot, tp: js.ToolPath) -> js.Path:
    """IK path of ``tp`` (joint 3 fixed at 0), on the branch reached from HOME by a straight
    approach of the tool to the path's start."""
    p_home, _ = js.path.forward_kinematics(js.path.kinematic_chain(robot), jnp.asarray(HOME))
    p0, r0 = tp(0.0)
    approach = js.ik_path(robot, js.tool_line(np.asarray(p_home), np.asarray(p0), np.asarray(r0)), HOME,
                          fixed={2: 0.0})
    return js.ik_path(robot, tp, np.asarray(approach(approach.u_end)), fixed={2: 0.0})


def excess(x: np.ndarray, lim: js.Limit) -> np.ndarray:
    """Per-component worst of max(x − hi, lo − x, 0) / (hi − lo) (finite components)."""
    lo, hi = np.broadcast_to(np.asarray(lim.lo), x.shape[-1:]), np.broadcast_to(np.asarray(lim.hi), x.shape[-1:])
    span = np.where(np.isfinite(hi - lo), hi - lo, np.inf)
    return np.max(np.maximum(np.maximum(x - hi, lo - x), 0.0) / span, axis=0, initial=0.0)


def recheck(mj, tp: js.ToolPath, q: np.ndarray, u: np.ndarray, limits: js.JointLimits) -> dict:
    pos, v, a, j = js.path.sampled_tool_motion(mj, q, DT)
    p_d = np.asarray(jax.vmap(lambda s: tp(s)[0])(jnp.asarray(u)))
    out = {"path_error_m": float(np.max(np.linalg.norm(pos - p_d, axis=1)))}
    for name, x, lim in (("tool_v", v, TOOL_LIMITS.v), ("tool_a", a, TOOL_LIMITS.a), ("tool_j", j, TOOL_LIMITS.j)):
        out[name] = float(np.max(excess(x, lim)))
    for k, (name, lim) in enumerate((("qd", limits.qd), ("qdd", limits.qdd), ("qddd", limits.qddd)), start=1):
        out[name] = float(np.max(excess(np.diff(q, n=k, axis=0) / DT**k, lim)))
    out["peak_tool_speed"] = float(np.max(np.linalg.norm(v[:, :3], axis=1)))
    return out


def run(name: str, tp: js.ToolPath, speed: float, lookahead: int, n_steps: int) -> dict:
    robot = js.load_robot("panda7")
    mj = js.mj_model("panda7")
    lim = js.paper.panda_limits()
    limits = js.JointLimits(qd=lim.qd, qdd=lim.qdd, qddd=lim.qddd)
    path = joint_path(robot, tp)
    # the joints at the constant tool speed V_TOOL without scaling
    s = jnp.linspace(0.0, float(path.u_end), 2001)
    f1 = np.asarray(jax.vmap(lambda x: js.path_derivatives(path, x).f1)(s))
    unscaled_qd = float(np.max(np.abs(f1 * V_TOOL) / np.asarray(lim.qd.hi)))
    scaler = js.Scaler(path,
                       js.BoundsEstimator(limits, tool_limits=TOOL_LIMITS, lookahead=js.Lookahead(lookahead)), dt=DT)
    law = js.constant_speed(speed)
    t0 = time.perf_counter()
    fn = jax.jit(js.scale, static_argnums=2).lower(scaler, law, n_steps).compile()
    t1 = time.perf_counter()
    tr = jax.block_until_ready(fn(scaler, law))
    t2 = time.perf_counter()
    smp = jax.tree.map(np.asarray, tr.samples)
    n = int(np.argmax(smp.done)) if smp.done.any() else n_steps - 1
    out = {"path": name, "length_m": float(path.u_end), "traversal_time_s": float(tr.traversal_time),
           "length_over_v_tool_s": float(path.u_end) / V_TOOL, "empty_samples": int(np.sum(smp.empty[:n].any(-1))),
           "any_bad": bool(tr.any_bad), "unscaled_peak_qd_over_limit": unscaled_qd,
           "compile_s": t1 - t0, "run_s": t2 - t1, "us_per_step": (t2 - t1) / n_steps * 1e6}
    out.update(recheck(mj, tp, smp.q[: n + 1], smp.u[: n + 1], limits))
    kinds = smp.binding.kind[:n, 1]
    names = {int(k): k.name.lower() for k in js.Kind}
    out["du_max_binding"] = {names[int(k)]: int(c) for k, c in zip(*np.unique(kinds, return_counts=True), strict=True)}
    slow = np.argmin(np.where(np.arange(n) > n // 10, smp.du[:n], np.inf)[: int(0.9 * n)])
    out["slowest_speed_mps"] = float(smp.du[slow])
    out["slowest_at_s"] = float(smp.u[slow])
    out["trace"] = {"u": smp.u[: n + 1], "du": smp.du[: n + 1], "du_max": smp.bounds.du_max[: n + 1]}
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--speed", type=float, default=0.3, help="reference tool speed u̇_d (m/s)")
    ap.add_argument("--lookahead", type=int, default=16, help="look-ahead preview points (0: off)")
    ap.add_argument("--steps", type=int, default=8000)
    ap.add_argument("--paths", nargs="+", default=["line", "circle"])
    ap.add_argument("--json", help="write the results to this file")
    ap.add_argument("--plot", default="02_tool_space_scaling.png", help="PNG to write ('' for none; matplotlib)")
    args = ap.parse_args(argv)
    paths = tool_paths()
    rows = [run(p, paths[p], args.speed, args.lookahead, args.steps) for p in args.paths]
    for r in rows:
        print(f"\n{r['path']}: {r['length_m']:.3f} m, T = {r['traversal_time_s']:.3f} s "
              f"(length / 0.25 m/s: {r['length_over_v_tool_s']:.3f} s; the limit is per component), "
              f"slowest {r['slowest_speed_mps']:.3f} m/s "
              f"at s = {r['slowest_at_s']:.3f} m; unscaled peak |q̇|/limit {r['unscaled_peak_qd_over_limit']:.2f}")
        print("  worst excess (fraction of range): " + ", ".join(
            f"{k} {r[k]:.1e}" for k in ("tool_v", "tool_a", "tool_j", "qd", "qdd", "qddd")))
        print(f"  path error {r['path_error_m']:.1e} m, empty {r['empty_samples']}, R⁺ bound by {r['du_max_binding']}, "
              f"compile {r['compile_s']:.1f} s, run {r['us_per_step']:.0f} µs per step")
    traces = {r["path"]: r.pop("trace") for r in rows}
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"args": vars(args), "rows": rows}, fh, indent=1)
    if args.plot:
        draw(args.plot, traces)


def draw(path: str, traces: dict) -> None:
    """The tool's speed along each path against R⁺ (the slow-down near the singularity)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(traces), figsize=(5.5 * len(traces), 3.4), squeeze=False)
    for ax, (name, tr) in zip(axes[0], traces.items(), strict=True):
        ax.plot(tr["u"], np.minimum(tr["du_max"], 2 * V_TOOL), ":", label="R⁺")
        ax.plot(tr["u"], tr["du"], label="ṡ (tool speed along the path)")
        ax.axhline(V_TOOL, color="k", lw=0.6, ls="--", label="tool speed limit per component")
        ax.set_xlabel("s [m]")
        ax.set_ylabel("m/s")
        ax.set_title(name)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()

"""Randomised property suite: random splines, asymmetric limits, reference laws and start points.

    python benchmarks/property_suite.py [--cases 100000] [--chunk 2048] [--seed 0] [--robots rp panda7]

Each case: a random 5-waypoint spline for the robot (RP or the Panda-like arm), random
asymmetric limits (each side of each of the five limits × U(0.5, 1.5) of the nominal ones),
a constant-speed reference u_d = u0 + v·t with v ~ U(0.3, 3), and a random start u0 ~ U(0, 0.2)
at rest; jaxscale in model-based mode (torque and torque-rate rows, look-ahead 16) scales it.

Re-checked outside jaxscale's own numbers:
- joint velocity, acceleration, jerk by first, second and third finite differences of the
  sampled positions q (an average of the continuous derivative over the stencil, so it lies
  inside the limits whenever the motion does);
- torque by MuJoCo's C ``mj_inverse`` (+ the model's Coulomb term) at the samples where
  jaxscale's own τ and τ̇ use the largest fraction of their limits (τ/τ⁺ for τ ≥ 0, τ/τ⁻
  below), and τ̇ by central differences of the C torque around the latter.
Counted per case: violation beyond ``--tol`` (fraction of the limit's range) of each limit,
NaN anywhere, not finished within the horizon, an empty bound interval.
"""

from __future__ import annotations

import argparse
import json
import time

from jaxscale._env import set_default_xla_flags

set_default_xla_flags()
import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

import jaxscale as js  # noqa: E402
from jaxscale._path import _spline_fn  # noqa: E402

DT = 1e-3
N_WP = 5
HOME = {"panda7": np.array([0.0, 0.0, 0.0, -1.57, 0.0, 1.57, -0.785]), "rp": np.asarray(js.rp_ellipse()(0.0))}
SPREAD = {"panda7": 0.5, "rp": 0.4}
STEPS = {"panda7": 6000, "rp": 6000}  # 6 s: the median traversal takes 2–2.5 s


def nominal(name: str) -> js.JointLimits:
    return js.panda_limits() if name == "panda7" else js.rp_limits()


def spline_second(w: np.ndarray) -> np.ndarray:
    """Natural-spline second derivatives of a batch of waypoint arrays (B, N+1, n)."""
    n_seg = w.shape[1] - 1
    h = 1.0 / n_seg
    k = n_seg - 1
    a = 4.0 * np.eye(k) + np.eye(k, k=1) + np.eye(k, k=-1)
    rhs = 6.0 / h**2 * (w[:, 2:] - 2.0 * w[:, 1:-1] + w[:, :-2])
    inner = np.linalg.solve(a, rhs)
    z = np.zeros((w.shape[0], 1, w.shape[2]))
    return np.concatenate([z, inner, z], axis=1)


def draw(name: str, n: int, rng: np.random.Generator):
    """Host-side random cases (numpy arrays, one row per case)."""
    home = HOME[name]
    lo_joint, hi_joint = (np.asarray(x) for x in js.load_robot(name).joint_range())
    w = home + rng.uniform(-SPREAD[name], SPREAD[name], (n, N_WP, home.size))
    lo_w = np.where(np.isfinite(lo_joint), lo_joint + 0.05, -1e9)
    hi_w = np.where(np.isfinite(hi_joint), hi_joint - 0.05, 1e9)
    w = np.clip(w, lo_w, hi_w)
    lim = nominal(name)
    f = lambda: rng.uniform(0.5, 1.5, (n, home.size))  # noqa: E731
    scale = {k: (f(), f()) for k in ("qd", "qdd", "qddd", "tau", "taud")}
    lims = {k: (np.asarray(getattr(lim, k).lo) * a, np.asarray(getattr(lim, k).hi) * b) for k, (a, b) in scale.items()}
    return {"w": w, "m": spline_second(w), "lims": lims, "v": rng.uniform(0.3, 3.0, n), "u0": rng.uniform(0.0, 0.2, n)}


def make_case(robot: js.Robot, c: dict) -> tuple[js.Scaler, js.TimeLaw, jax.Array]:
    path = js.Path(_spline_fn, {"waypoints": c["w"], "second": c["m"]}, jnp.asarray(1.0))
    lim = js.JointLimits(**{k: js.Limit(lo, hi) for k, (lo, hi) in c["lims"].items()})
    sc = js.Scaler(path, lim, dt=DT, robot=robot, lookahead_points=16)
    law = js.TimeLaw(jnp.asarray([-1e30, 0.0]), jnp.stack([jnp.stack([c["u0"], 0.0 * c["v"]]),
                                                           jnp.stack([c["u0"], c["v"]])]))
    return sc, law, c["u0"]


def run_chunk(robot, c, n_steps):
    sc, law, u0 = make_case(robot, c)
    tr = js.scale(sc, law, n_steps, u0)
    s = tr.samples
    n_done = jnp.argmax(s.done)  # first sample at the end (0 if never)
    finished = jnp.any(s.done)
    valid = jnp.arange(n_steps) <= jnp.where(finished, n_done, n_steps)
    q = s.q

    def excess(x, lim, mask):
        span = lim.hi - lim.lo
        e = jnp.maximum(jnp.maximum(x - lim.hi, lim.lo - x), 0.0) / span
        return jnp.max(jnp.where(mask[:, None], e, 0.0))

    v = (q[1:] - q[:-1]) / DT
    a = (q[2:] - 2 * q[1:-1] + q[:-2]) / DT**2
    j = (q[3:] - 3 * q[2:-1] + 3 * q[1:-2] - q[:-3]) / DT**3
    lim = sc.limits
    out = {
        "qd": excess(v, lim.qd, valid[1:]), "qdd": excess(a, lim.qdd, valid[2:]),
        "qddd": excess(j, lim.qddd, valid[3:]),
        "nan": ~jnp.all(jnp.isfinite(jnp.stack([jnp.sum(s.q), jnp.sum(s.dq), jnp.sum(s.u), jnp.sum(s.extra.tau)]))),
        "unfinished": ~finished, "empty": jnp.any(s.empty & valid[:, None]),
        "T": tr.traversal_time,
    }
    # samples for the C-API torque re-check: where jaxscale's own τ and τ̇ use the largest
    # fraction of their (asymmetric) limits, x/hi for x ≥ 0 and x/lo for x < 0
    def used(x, l):
        return jnp.max(jnp.where(x >= 0, x / l.hi, x / l.lo), axis=1)

    rt, rd = used(s.extra.tau, lim.tau), used(s.extra.dtau, lim.taud)
    kt = jnp.argmax(jnp.where(valid, rt, -1.0))
    kd = jnp.clip(jnp.argmax(jnp.where(valid, rd, -1.0)), 1, n_steps - 2)
    idx = jnp.stack([kt, kd - 1, kd, kd + 1])
    out["probe"] = jnp.stack([s.q[idx], s.dq[idx], s.ddq[idx]])  # (3, 4, n)
    return out


def c_torque(m, d, coulomb, eps, q, dq, ddq):
    d.qpos[:], d.qvel[:], d.qacc[:] = q, dq, ddq
    mujoco.mj_inverse(m, d)
    return d.qfrc_inverse + coulomb * np.tanh(dq / eps)


def run(name: str, n_cases: int, chunk: int, seed: int, tol: float, log=print,
        max_seconds: float = float("inf")) -> dict:
    robot = js.load_robot(name)
    m = js.mj_model(name)
    d = mujoco.MjData(m)
    coulomb, eps = np.asarray(robot.coulomb), float(robot.eps)
    rng = np.random.default_rng(seed)
    fn = jax.jit(jax.vmap(lambda c: run_chunk(robot, c, STEPS[name])))
    keys = ("qd", "qdd", "qddd", "tau", "taud")
    counts = {k: 0 for k in (*keys, "nan", "unfinished", "empty")}
    worst = {k: 0.0 for k in keys}
    T = []
    t0 = time.perf_counter()
    done = 0
    while done < n_cases and time.perf_counter() - t0 < max_seconds:
        b = min(chunk, n_cases - done)
        c = draw(name, chunk, rng)  # always a full chunk: one compiled shape
        out = jax.tree.map(np.asarray, fn(jax.tree.map(jnp.asarray, c)))
        for i in range(b):
            lim = {k: c["lims"][k] for k in ("tau", "taud")}
            qs, dqs, ddqs = out["probe"][i]
            taus = np.stack([c_torque(m, d, coulomb, eps, qs[r], dqs[r], ddqs[r]) for r in range(4)])
            e_tau = np.max(np.maximum(np.maximum(taus[0] - lim["tau"][1][i], lim["tau"][0][i] - taus[0]), 0)
                           / (lim["tau"][1][i] - lim["tau"][0][i]))
            rate = (taus[3] - taus[1]) / (2 * DT)
            e_rate = np.max(np.maximum(np.maximum(rate - lim["taud"][1][i], lim["taud"][0][i] - rate), 0)
                            / (lim["taud"][1][i] - lim["taud"][0][i]))
            vals = {"qd": out["qd"][i], "qdd": out["qdd"][i], "qddd": out["qddd"][i], "tau": e_tau, "taud": e_rate}
            for k in keys:
                worst[k] = max(worst[k], float(vals[k]))
                counts[k] += int(vals[k] > tol)
            for k in ("nan", "unfinished", "empty"):
                counts[k] += int(out[k][i])
        T.extend(out["T"][:b].tolist())
        done += b
        rate_ = done / (time.perf_counter() - t0)
        log(f"  {name}: {done}/{n_cases} cases ({rate_:.1f} cases/s, compile included)")
    return {"robot": name, "cases": done, "steps": STEPS[name], "seed": seed, "tol": tol, "counts": counts,
            "worst": worst, "traversal_time_median": float(np.median(T)), "seconds": time.perf_counter() - t0}


def row(r: dict) -> str:
    c, w = r["counts"], r["worst"]
    return (f"| {r['robot']} | {r['cases']} | {c['qd']} | {c['qdd']} | {c['qddd']} | {c['tau']} | {c['taud']} | "
            f"{c['nan']} | {c['unfinished']} | {c['empty']} | "
            + " ".join(f"{w[k]:.1e}" for k in ("qd", "qdd", "qddd", "tau", "taud"))
            + f" | {r['traversal_time_median']:.3f} | {r['seconds']:.0f} |")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases", type=int, default=100000, help="total, split evenly over the robots")
    ap.add_argument("--chunk", type=int, default=2048)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tol", type=float, default=1e-3)
    ap.add_argument("--robots", nargs="*", default=["rp", "panda7"])
    ap.add_argument("--json", default=None)
    ap.add_argument("--max-seconds", type=float, default=float("inf"), help="per robot; stops after a chunk")
    a = ap.parse_args()
    print(f"jax {jax.__version__}, device {jax.devices()[0].device_kind}")
    header = ("| robot | cases | q̇ | q̈ | q⃛ | τ | τ̇ | NaN | unfinished | empty interval | worst (q̇ q̈ q⃛ τ τ̇) "
              "| median T [s] | s |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    res = []
    for i, r in enumerate(a.robots):  # each robot's row is printed as soon as it is done
        res.append(run(r, a.cases // len(a.robots), a.chunk, a.seed + i, a.tol, max_seconds=a.max_seconds))
        print(header, row(res[-1]), sep="\n", flush=True)
        if a.json:
            with open(a.json, "w") as fh:
                json.dump(res, fh, indent=1)
    print(header, *map(row, res), sep="\n")


if __name__ == "__main__":
    main()

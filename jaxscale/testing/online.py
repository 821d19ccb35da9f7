"""A speed-reduction request at a random period: the property suite's random cases, ψ lowered
online (``BoundsEstimator.psi`` replaced at one period, as a safety controller's reduced-speed request
does), and every sample re-checked outside jaxscale.

Each case: a random spline, random limits, a constant-speed reference and a start point
(:func:`jaxscale.testing.cases.draw`), scaled with the path's plan built for ψ = 1; at a
random time t_c ∈ U(0.3, 1.2) s the scaler's ψ becomes ψ' ∼ U(0.3, 0.7) for the rest of the
run. Re-checked: joint acceleration, jerk (finite differences of the sampled q) and torque
(MuJoCo's C ``mj_inverse`` + the model's friction term) at every sample — the limits that
still apply through the transition —, and joint velocity against ψ'·q̇ after the transition
window: from the first sample at which every q̇ is within its new limit again (the end of the
``"joint velocity above its limit"`` event :func:`jaxscale.diagnose` reports). The window's length is set
beside the time a per-joint Ruckig velocity brake (the joint's own acceleration and jerk
limits, to the nearest velocity within ψ'·q̇ at zero acceleration) takes from the state at t_c.

``benchmarks/limits_online.py`` is its command line; ``tests/scaler/test_limits_online.py``
runs it at a small size.
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from jax import lax

import jaxscale as js

from . import cases

TOL = 1e-9  # relative: a joint velocity beyond ψ'·limit by more than this is outside it


def _scaled_run(robot, c, n_steps: int, curve: int):
    """One case's whole trajectory with ψ lowered to c["psi"] from period c["k"] on."""
    sc, law, u0 = cases.make_case(robot, c, curve)
    state, plan = js.scaler.without_plan(js.scaler_init(sc, u0))  # the plan: a constant of the loop
    u_end = sc.path.u_end
    psi_new = c["psi"].astype(u0.dtype)

    def body(st, k):
        sc_k = js.scaler.with_estimator(sc, psi=jnp.where(k >= c["k"], psi_new, jnp.ones_like(psi_new)))
        return js.scaler.planned_step(sc_k, plan, st, js.reference_at(law, st.t, u_end))

    _, samples = lax.scan(body, state, jnp.arange(n_steps))
    return samples


def ruckig_brake(dq, ddq, target, acc: tuple, jerk: float) -> float:
    """Time a Ruckig velocity-interface brake of one joint takes from (q̇, q̈) to (target, 0)
    with acceleration limits ``acc`` = (lo, hi) and jerk limit ``jerk``."""
    import ruckig

    inp = ruckig.InputParameter(1)
    inp.control_interface = ruckig.ControlInterface.Velocity
    inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [float(dq)], [float(ddq)]
    inp.target_velocity, inp.target_acceleration = [float(target)], [0.0]
    inp.max_velocity = [1e6]
    inp.max_acceleration, inp.min_acceleration = [float(acc[1])], [float(acc[0])]
    inp.max_jerk = [float(jerk)]
    traj = ruckig.Trajectory(1)
    result = ruckig.Ruckig(1).calculate(inp, traj)
    if result not in (ruckig.Result.Working, ruckig.Result.Finished):
        raise RuntimeError(f"ruckig: {result}")
    return float(traj.duration)


def run(name: str, n_cases: int, seed: int, steps: int | None = None, curve: int = cases.CURVE, log=print) -> dict:
    """Run ``n_cases`` speed-reduction cases (see the module docstring).

    Returns:
      ``{"seconds", "cases": [...]}``, per case: ``t_c``, ``psi``, ``window`` (s from t_c until u̇
      is within its bound again; 0 if it never left it), ``ruckig`` (the slowest joint's
      brake, s), ``events`` (1 where a joint velocity was above its new limit: the "joint velocity
      above its limit" event of :func:`jaxscale.diagnose` that starts at t_c), ``later_events`` (such events after it),
      ``excess`` (fractions of each range: ``qd_after`` against ψ'·q̇ after the window,
      ``qdd``, ``qddd``, ``tau`` over the whole run), ``nan``, ``empty``, ``finished``.
    """
    steps = 2 * cases.STEPS[name] if steps is None else steps  # the lowered speed takes longer
    rng = np.random.default_rng(seed)
    c = cases.draw(name, n_cases, rng)
    c["k"] = np.round(rng.uniform(0.3, 1.2, n_cases) / cases.DT).astype(np.int32)
    c["psi"] = rng.uniform(0.3, 0.7, n_cases)
    robot = js.load_robot(name)
    m = js.mj_model(name)
    d = mujoco.MjData(m)
    v2, eps = np.asarray(robot.coulomb), float(robot.eps)
    t0 = time.perf_counter()
    fn = jax.jit(jax.vmap(lambda ci: _scaled_run(robot, ci, steps, curve)))
    s = jax.tree.map(np.asarray, fn(jax.tree.map(jnp.asarray, c)))
    out = []
    dt = cases.DT
    for i in range(n_cases):
        lims = {k: (lo[i], hi[i]) for k, (lo, hi) in c["lims"].items()}
        end = np.nonzero(s.done[i])[0]
        n = int(end[0]) + 1 if end.size else steps
        q, dq, ddq = s.q[i, :n], s.dq[i, :n], s.ddq[i, :n]
        kc, psi = int(c["k"][i]), float(c["psi"][i])
        traj = js.Trajectory(jax.tree.map(lambda x, i=i: x[i], s), np.inf, False, False)
        psi_k = np.where(np.arange(steps) >= kc, psi, 1.0)
        lim = js.JointLimits(qd=js.Limit(*lims["qd"]))
        above = [e for e in js.diagnose(traj, limits=lim, psi=psi_k) if e.level == "joint velocity above its limit"]
        t = s.t[i]
        # the transition: the event that starts at the request (the state at kc is above already)
        events = [e for e in above if abs(e.t_first - t[kc]) < 0.5 * dt]
        w_end = round(events[0].t_last / dt) if events else kc  # its last sample above the limit
        lo_v, hi_v = psi * lims["qd"][0], psi * lims["qd"][1]
        after = slice(min(w_end + 1, n - 1), n)
        fd1 = np.diff(q[after], axis=0) / dt
        fd2 = np.diff(q, 2, axis=0) / dt**2
        fd3 = np.diff(q, 3, axis=0) / dt**3
        tau = np.stack([cases.c_torque(m, d, v2, eps, q[k], dq[k], ddq[k]) for k in range(n)])
        acc, jerk = lims["qdd"], lims["qddd"]
        brake = max(ruckig_brake(dq[kc, j], ddq[kc, j], np.clip(dq[kc, j], lo_v[j], hi_v[j]),
                                 (acc[0][j], acc[1][j]), max(-jerk[0][j], jerk[1][j])) for j in range(q.shape[1]))
        out.append({
            "t_c": float(t[kc]), "psi": psi, "window": float(t[w_end] - t[kc]) if events else 0.0,
            "ruckig": brake, "events": len(events), "later_events": len(above) - len(events),
            "excess": {"qd_after": cases.range_excess(fd1, lo_v, hi_v), "qdd": cases.range_excess(fd2, *lims["qdd"]),
                       "qddd": cases.range_excess(fd3, *lims["qddd"]), "tau": cases.range_excess(tau, *lims["tau"])},
            "nan": bool(not np.all(np.isfinite(s.q[i])) or not np.all(np.isfinite(s.du[i]))),
            "empty": bool(np.any(s.empty[i, :n])), "finished": bool(end.size)})
    log(f"  {name}: {n_cases} cases, {time.perf_counter() - t0:.0f} s")
    return {"seconds": time.perf_counter() - t0, "cases": out}

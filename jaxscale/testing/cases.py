"""Randomised property suite: random splines, asymmetric limits, reference laws and start points.

The cases, their runs and their re-checks outside jaxscale, shared by the command line
``benchmarks/property_suite.py`` and the tests that replay recorded cases. A run may be
split over calls (a device lent for minutes at a time): ``--first-chunk K`` skips the first
K chunks of the seed's draws (they are drawn and dropped, so case numbers and inputs
are those of one long run), and ``--merge`` adds up the JSONs of disjoint chunk ranges of one
seed into the figures of their union (counts, worst excesses, the median traversal time from
the merged histogram of traversal periods). Within a call, ``--split-steps`` runs each chunk
in two passes, its few long cases resumed apart (:func:`run`).

The JSON (``{"manifest": …, "data": [one record per robot]}``, :mod:`jaxscale.testing.results`)
keeps, per robot, the counts, the number of failing cases, the inputs of up to 200
failing cases and of the case of each limit's worst excess; ``replay(robot, record)``
re-runs one of them alone with its whole trajectory.

Each case: a random 5-waypoint spline for the robot (RP or the Panda-like arm), random
asymmetric limits (each side of each of the five limits × U(0.5, 1.5) of the nominal ones;
a torque limit is then widened where the gravity torque at rest on the path, g(q(u)), would
come within 1 % of the nominal limit of it: such a problem is infeasible at any speed, and
no scaler can keep it; :func:`fit_gravity`),
a constant-speed reference u_d = u0 + v·t with v ~ U(0.3, 3), and a random start u0 ~ U(0, 0.2)
at rest; jaxscale in model-based mode (torque and torque-rate rows, look-ahead 16 with a
512-point velocity curve, ``--curve``, with its default 8 samples per cell) scales it.

Re-checked outside jaxscale's own numbers:
- joint velocity, acceleration, jerk by first, second and third finite differences of the
  sampled positions q (an average of the continuous derivative over the stencil, so it lies
  inside the limits whenever the motion does);
- torque by MuJoCo's C ``mj_inverse`` (+ the model's Coulomb term) at the samples where
  jaxscale's own τ and τ̇ use the largest fraction of their limits (τ/τ⁺ for τ ≥ 0, τ/τ⁻
  below), and τ̇ by central differences of the C torque around the latter.
Counted per case: violation beyond ``--tol`` (fraction of the limit's range) of each limit,
NaN anywhere, not finished within the horizon, an empty bound interval. ``failed``: any of
them; ``violated``: any but an empty interval (a limit beyond the tolerance, NaN or not
finished: the issue's three counts; an empty interval the scaler reports and rides out
without an excess is diagnosed infeasibility, counted apart).
"""

from __future__ import annotations

import functools
import time

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from jax import lax

import jaxscale as js

from .._util.loops import style as loop_style
from ..path._path import _spline_fn

DT = 1e-3


N_WP = 5


HOME = {"panda7": np.array([0.0, 0.0, 0.0, -1.57, 0.0, 1.57, -0.785]), "rp": np.asarray(js.paper.rp_ellipse()(0.0))}


SPREAD = {"panda7": 0.5, "rp": 0.4}


MAX_RECORDS = 200  # failing cases kept (inputs and excesses) per robot


CURVE = 512  # points of the scaler's plan (js.Lookahead.curve_points; 0: none); --curve


# The horizon in periods; the median traversal takes 2–2.5 s. 12 s for both: 2 of the 254 016
# RP cases of seeds 16 and 17 were still moving at 6 s (u̇ 0.11 and 0.17) and finish in 6.02 and
# 6.06 s, and Panda case 20753 of seed 1702 (a long stretch at R⁺ ≈ 0.15) in 7.006 s; a chunk
# runs only until its slowest case is done.
STEPS = {"panda7": 12000, "rp": 12000}


def nominal(name: str) -> js.JointLimits:
    """The robot's nominal limits, around which the cases draw theirs (``panda7`` or ``rp``)."""
    return js.paper.panda_limits() if name == "panda7" else js.paper.rp_limits()


def spline_second(w: np.ndarray) -> np.ndarray:
    """Natural-spline second derivatives of a batch of waypoint arrays (B, N+1, n), host side
    (``js.spline_path`` of the batch; the cases then build their paths from them under vmap)."""
    return np.asarray(js.spline_path(w).params["second"])


GRAVITY_SAMPLES = 101  # points of u ∈ [0, 1] at which fit_gravity evaluates g(q(u))
GRAVITY_MARGIN = 0.01  # headroom kept beyond the gravity torque, a fraction of the nominal limit


@functools.cache
def _gravity_fn(name: str):
    robot = js.load_robot(name)
    us = jnp.linspace(0.0, 1.0, GRAVITY_SAMPLES)

    def one(w, m):
        path = js.Path(_spline_fn, {"waypoints": w, "second": m}, jnp.asarray(1.0))
        q = jax.vmap(path)(us)
        zero = jnp.zeros_like(q[0])
        return jax.vmap(lambda qi: robot.inverse_dynamics(qi, zero, zero))(q)

    return jax.jit(jax.vmap(one))


def fit_gravity(name: str, w: np.ndarray, m: np.ndarray, tau: tuple) -> tuple[np.ndarray, np.ndarray]:
    """The drawn torque limits (lo, hi), widened so that the gravity torque at rest along each
    case's path, g(q(u)) at GRAVITY_SAMPLES points, keeps GRAVITY_MARGIN of the nominal limit
    inside them: lo ≤ min g − margin·|τ⁻|, hi ≥ max g + margin·τ⁺. A path on which gravity
    alone leaves the limits cannot be scaled into them at any speed (the scaler stops before
    such a stretch, or flags the empty interval where it starts inside one); the suite tests
    the scaler, so it draws feasible problems. Cases whose limits are not widened are those
    of the plain draw, number for number (no random numbers are consumed).

    Args:
      name: the robot; w, m: the cases' waypoints and spline second derivatives, (B, N+1, n);
      tau: the drawn (lo, hi), each (B, n).
    Returns:
      (lo, hi), each (B, n).
    """
    g = np.asarray(_gravity_fn(name)(jnp.asarray(w), jnp.asarray(m)))  # (B, samples, n)
    nom = nominal(name).tau
    pad_lo, pad_hi = GRAVITY_MARGIN * np.abs(np.asarray(nom.lo)), GRAVITY_MARGIN * np.asarray(nom.hi)
    lo, hi = tau
    return np.minimum(lo, g.min(axis=1) - pad_lo), np.maximum(hi, g.max(axis=1) + pad_hi)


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
    m = spline_second(w)
    lims["tau"] = fit_gravity(name, w, m, lims["tau"])
    return {"w": w, "m": m, "lims": lims, "v": rng.uniform(0.3, 3.0, n), "u0": rng.uniform(0.0, 0.2, n)}


def make_case(robot: js.Robot, c: dict, curve: int = CURVE,
              plan_chunk: int = 0) -> tuple[js.Scaler, js.TimeLaw, jax.Array]:
    """One drawn case as (scaler, time law, u0): its spline, limits, look-ahead 16 and, with
    ``curve`` > 0, the path's plan, built ``plan_chunk`` samples at a time
    (``js.Lookahead.plan_chunk``; 0: all at once); traceable, so a chunk of cases is built
    under ``vmap``."""
    path = js.Path(_spline_fn, {"waypoints": c["w"], "second": c["m"]}, jnp.asarray(1.0))
    lim = js.JointLimits(**{k: js.Limit(lo, hi) for k, (lo, hi) in c["lims"].items()})
    la = js.Lookahead(16, curve_points=curve, plan_chunk=plan_chunk)
    sc = js.Scaler(path, js.BoundsEstimator(lim, robot=robot, lookahead=la), dt=DT)
    law = js.TimeLaw(jnp.asarray([-1e30, 0.0]), jnp.stack([jnp.stack([c["u0"], 0.0 * c["v"]]),
                                                           jnp.stack([c["u0"], c["v"]])]))
    return sc, law, c["u0"]


def run_chunk(robot, c, n_steps, curve: int = CURVE, plan_chunk: int = 0, *,
              stop: int | None = None, carry=None, keep: bool = False):
    """One case, its checks accumulated step by step (memory independent of the horizon).

    A ``lax.while_loop`` that stops at the first sample at the path end (or after
    ``n_steps``); under ``vmap`` a chunk runs until its last case is done.

    A case may be run in two passes (see :func:`run`): ``stop`` ends the loop after that many
    steps (the case is then reported unfinished unless it is done), ``keep=True`` returns
    ``(output, the loop's carry)``, and ``carry`` (such a carry) resumes the loop where it
    stopped. The carry holds the whole state of the loop (the scaler's state without its
    plan, the last positions, the accumulated checks), and the plan is rebuilt from the
    case, so a case run in two passes gives the output of one pass, to rounding (each
    compiled program rounds in its own last bits).
    """
    sc, law, u0 = make_case(robot, c, curve, plan_chunk)
    lim = sc.estimator.limits
    state, plan = js.scaler.without_plan(js.scaler_init(sc, u0))  # the plan: a constant of the loop
    u_end = sc.path.u_end
    n = c["w"].shape[-1]
    zero_q = jnp.zeros(n, u0.dtype)
    neg = jnp.asarray(-1.0, u0.dtype)

    def excess(x, l):
        return jnp.max(jnp.maximum(jnp.maximum(x - l.hi, l.lo - x), 0.0) / (l.hi - l.lo))

    def used(x, l):  # fraction of the (asymmetric) limit: x/hi for x ≥ 0, x/lo below
        return jnp.max(jnp.where(x >= 0, x / l.hi, x / l.lo))

    def body(carry):
        k, st, hist, acc, probe, done = carry
        nxt, s = js.scaler.planned_step(sc, plan, st, js.reference_at(law, st.t, u_end))
        q0, q1, q2 = hist  # q_{k−1}, q_{k−2}, q_{k−3}
        q = s.q
        e = jnp.stack([
            jnp.where(k >= 1, excess((q - q0) / DT, lim.qd), 0.0),
            jnp.where(k >= 2, excess((q - 2 * q0 + q1) / DT**2, lim.qdd), 0.0),
            jnp.where(k >= 3, excess((q - 3 * q0 + 3 * q1 - q2) / DT**3, lim.qddd), 0.0),
        ])
        finite = jnp.all(jnp.isfinite(jnp.stack([jnp.sum(s.q), jnp.sum(s.dq), s.u, jnp.sum(s.extra.tau)])))
        acc = {"fd": jnp.maximum(acc["fd"], e), "nan": acc["nan"] | ~finite,
               "empty": acc["empty"] | jnp.any(s.empty)}
        # the C-API probes: the sample where τ uses most of its limit, and the one where τ̇
        # does with its two neighbours (the next one is filled in at the next step)
        x = jnp.stack([s.q, s.dq, s.ddq])
        rt, rd = used(s.extra.tau, lim.tau), used(s.extra.dtau, lim.taud)
        bt, bd = rt > probe["rt"], (rd > probe["rd"]) & (k >= 1)
        rate = probe["rate"]
        rate = jnp.where(probe["pending"], rate.at[2].set(x), rate)
        rate = jnp.where(bd, rate.at[0].set(probe["prev"]).at[1].set(x).at[2].set(x), rate)
        probe = {"rt": jnp.where(bt, rt, probe["rt"]), "tau": jnp.where(bt, x, probe["tau"]),
                 "rd": jnp.where(bd, rd, probe["rd"]), "rate": rate, "pending": bd, "prev": x}
        return k + 1, nxt, (q, q0, q1), acc, probe, s.done

    if carry is None:
        x0 = jnp.zeros((3, n), u0.dtype)
        carry = (jnp.asarray(0), state, (zero_q, zero_q, zero_q),
                 {"fd": jnp.zeros(3, u0.dtype), "nan": jnp.asarray(False), "empty": jnp.asarray(False)},
                 {"rt": neg, "tau": x0, "rd": neg, "rate": jnp.zeros((3, 3, n), u0.dtype),
                  "pending": jnp.asarray(False), "prev": x0},
                 jnp.asarray(False))
    last = n_steps if stop is None else jnp.minimum(stop, n_steps)  # stop may be traced
    carry = lax.while_loop(lambda cr: (cr[0] < last) & ~cr[5], body, carry)
    k, st, _, acc, probe, done = carry
    # the τ̇ probe's last neighbour when its sample is the last one: repeat it (one-sided)
    rate = jnp.where(probe["pending"], probe["rate"].at[2].set(probe["prev"]), probe["rate"])
    out = {"qd": acc["fd"][0], "qdd": acc["fd"][1], "qddd": acc["fd"][2], "nan": acc["nan"],
           "unfinished": ~done, "empty": acc["empty"],
           "T": jnp.where(done, st.t - sc.dt, jnp.inf),  # t of the first sample at the end
           "probe": jnp.concatenate([probe["tau"][:, None], jnp.moveaxis(rate, 0, 1)], axis=1)}  # (3, 4, n)
    return (out, carry) if keep else out


def range_excess(x, lo, hi) -> float:
    """Worst excess of samples ``x`` over [lo, hi], a fraction of the range (0: within)."""
    x, lo, hi = np.asarray(x), np.asarray(lo), np.asarray(hi)
    return float(np.max(np.maximum(np.maximum(x - hi, lo - x), 0.0) / (hi - lo), initial=0.0))


def c_torque(m, d, coulomb, eps, q, dq, ddq):
    """τ by MuJoCo's C ``mj_inverse`` plus the smooth Coulomb term V₂·tanh(q̇/ε), one sample."""
    d.qpos[:], d.qvel[:], d.qacc[:] = q, dq, ddq
    mujoco.mj_inverse(m, d)
    return d.qfrc_inverse + coulomb * np.tanh(dq / eps)


KEYS = ("qd", "qdd", "qddd", "tau", "taud")


def recheck(out: dict, c: dict, i: int, m, d, coulomb, eps, tol: float) -> tuple[dict, list[str]]:
    """Case i of a chunk's output: the excess of each limit (fraction of its range; joint
    rates from ``run_chunk``'s finite differences, τ and τ̇ from MuJoCo's C API at its
    probes) and the names of those beyond ``tol``, plus NaN / unfinished / empty flags."""
    lim = {k: c["lims"][k] for k in ("tau", "taud")}
    qs, dqs, ddqs = out["probe"][i]
    taus = np.stack([c_torque(m, d, coulomb, eps, qs[r], dqs[r], ddqs[r]) for r in range(4)])
    e_tau = range_excess(taus[0], lim["tau"][0][i], lim["tau"][1][i])
    rate = (taus[3] - taus[1]) / (2 * DT)
    e_rate = range_excess(rate, lim["taud"][0][i], lim["taud"][1][i])
    vals = {"qd": out["qd"][i], "qdd": out["qdd"][i], "qddd": out["qddd"][i], "tau": e_tau, "taud": e_rate}
    flags = [k for k in KEYS if vals[k] > tol] + [k for k in ("nan", "unfinished", "empty") if out[k][i]]
    return vals, flags


def cases_of(records: list[dict]) -> dict:
    """The batch of cases (``draw``'s layout) of recorded ``failures`` entries, to re-run them."""
    inp = [r["input"] for r in records]
    w = np.array([x["w"] for x in inp])
    return {"w": w, "m": spline_second(w), "v": np.array([x["v"] for x in inp]),
            "u0": np.array([x["u0"] for x in inp]),
            "lims": {k: (np.array([x["lims"][k][0] for x in inp]), np.array([x["lims"][k][1] for x in inp]))
                     for k in inp[0]["lims"]}}


def chunks(name: str, chunk: int, seed: int, first_chunk: int = 0):
    """The seed's chunks of cases (``draw``), from chunk ``first_chunk`` on: the chunks before it
    are drawn and dropped, so chunk i is the same whether a run starts at 0 or at i."""
    if first_chunk < 0:
        raise ValueError(f"first_chunk: expected >= 0, got {first_chunk}")
    rng = np.random.default_rng(seed)

    def gen():
        for _ in range(first_chunk):
            draw(name, chunk, rng)
        while True:
            yield draw(name, chunk, rng)

    return gen()


@functools.cache
def _programs(name: str, dynamics: str | None, n_steps: int, curve: int, plan_chunk: int, loops: str):
    """The robot and a chunk's two jitted programs (first pass up to a traced step count,
    resume from a carry), kept so that runs of one configuration compile them once
    (``loops`` is read at their first trace)."""
    robot = js.load_robot(name) if dynamics is None else js.load_robot(name, dynamics=dynamics)
    fn = jax.jit(jax.vmap(lambda c, stop: run_chunk(robot, c, n_steps, curve, plan_chunk, stop=stop, keep=True),
                          in_axes=(0, None)))
    resume = jax.jit(jax.vmap(lambda c, cr: run_chunk(robot, c, n_steps, curve, plan_chunk, carry=cr)))
    return robot, fn, resume


def run(name: str, n_cases: int, chunk: int, seed: int, tol: float, log=print,
        max_seconds: float = float("inf"), on_chunk=None, curve: int = CURVE, first_chunk: int = 0,
        loops: str = "auto", dynamics: str | None = None, plan_chunk: int = 0,
        split_steps: int = 0, straggler_batch: int = 0) -> dict:
    """Run ``n_cases`` cases in chunks, from chunk ``first_chunk`` of the seed's draws on;
    ``on_chunk(result so far)`` after each chunk. ``loops``: the bisections traced rolled or
    unrolled (``auto``: by platform, jaxscale/_util/loops.py); ``dynamics``: ``js.load_robot``'s
    (None: its default); ``plan_chunk``: ``js.Lookahead.plan_chunk`` (the plan's working
    memory; its values are the same to rounding).

    ``split_steps`` > 0 runs each chunk in two passes: the whole chunk for that many steps,
    then its stragglers (the cases still moving) resumed from their carry
    (:func:`run_chunk`) in batches of ``straggler_batch`` (0: a sixteenth of the chunk, at
    least 1) up to the horizon. A vmapped loop runs until its slowest case is done and every
    lane computes every step, so the few long cases no longer hold the whole chunk. Each
    case's output is that of one pass (the carry is the whole loop state), to rounding;
    only the time changes."""
    if loops not in ("auto", "rolled", "unrolled"):
        raise ValueError(f"loops: 'auto', 'rolled' or 'unrolled', got {loops!r}")
    if split_steps < 0:
        raise ValueError(f"split_steps: expected >= 0, got {split_steps}")
    if straggler_batch < 0:
        raise ValueError(f"straggler_batch: expected >= 0, got {straggler_batch}")
    n_steps = STEPS[name]
    split = 0 < split_steps < n_steps  # at or past the horizon: one pass
    b2 = straggler_batch or max(chunk // 16, 1)
    robot, fn, resume = _programs(name, dynamics, n_steps, curve, plan_chunk, loops)
    m = js.mj_model(name)
    d = mujoco.MjData(m)
    coulomb, eps = np.asarray(robot.coulomb), float(robot.eps)
    cases = chunks(name, chunk, seed, first_chunk)
    first = first_chunk * chunk  # the number of this call's first case
    stop = jnp.asarray(split_steps if split else n_steps)
    stragglers = 0
    counts = {k: 0 for k in (*KEYS, "nan", "unfinished", "empty")}
    worst = {k: 0.0 for k in KEYS}
    worst_case: dict[str, dict] = {}  # the case of each worst excess, kept beyond MAX_RECORDS
    failed = 0
    violated = 0  # the count: a limit beyond the tolerance, NaN, or not finished (no empty-only)
    periods: dict[int, int] = {}  # histogram of the traversal times in periods (finished cases)
    failures: list[dict] = []
    per_case: list[dict] = []  # every case: traversal time, each limit's excess, its flags

    def record(i, c, flags, vals, base):  # the case itself, to re-run it alone
        return {"case": base + i, "flags": flags, "excess": {k: float(vals[k]) for k in KEYS},
                "input": {"w": c["w"][i].tolist(), "v": float(c["v"][i]), "u0": float(c["u0"][i]),
                          "lims": {k: [lo[i].tolist(), hi[i].tolist()] for k, (lo, hi) in c["lims"].items()}}}

    t0 = time.perf_counter()
    done = 0
    while done < n_cases and time.perf_counter() - t0 < max_seconds:
        b = min(chunk, n_cases - done)
        c = next(cases)  # always a full chunk: one compiled shape
        with loop_style(None if loops == "auto" else loops):  # read when each function is first traced
            out, carry = fn(jax.tree.map(jnp.asarray, c), stop)
            out = jax.tree.map(np.array, out)  # writable: the stragglers' figures go in below
            late = []
            if split:  # the stragglers: stopped by split_steps, not by the horizon (their k < n_steps)
                carry = jax.tree.map(np.asarray, carry)
                late = np.flatnonzero(out["unfinished"][:b] & (carry[0][:b] < n_steps))
            for j0 in range(0, len(late), b2):  # each batch full (the last padded with repeats)
                idx = late[j0:j0 + b2]
                pick = np.resize(idx, b2)
                sub = jax.tree.map(lambda x, p=pick: jnp.asarray(x[p]), (c, carry))
                o2 = jax.tree.map(np.asarray, resume(*sub))
                for k_, v in o2.items():
                    out[k_][idx] = v[:len(idx)]
            stragglers += len(late)
        for i in range(b):
            vals, flags = recheck(out, c, i, m, d, coulomb, eps, tol)
            for k in KEYS:
                if vals[k] > tol and vals[k] > worst[k]:
                    worst_case[k] = record(i, c, flags, vals, first + done)
                worst[k] = max(worst[k], float(vals[k]))
                counts[k] += int(vals[k] > tol)
            for k in ("nan", "unfinished", "empty"):
                counts[k] += int(out[k][i])
            failed += int(bool(flags))
            per_case.append({"case": first + done + i, "T": float(out["T"][i]), "flags": flags,
                             **{k: float(vals[k]) for k in KEYS}})
            violated += int(any(f != "empty" for f in flags))
            if flags and len(failures) < MAX_RECORDS:
                failures.append(record(i, c, flags, vals, first + done))
        for x in out["T"][:b][np.isfinite(out["T"][:b])]:
            p = round(float(x) / DT)
            periods[p] = periods.get(p, 0) + 1
        done += b
        rate_ = done / (time.perf_counter() - t0)
        log(f"  {name}: {done}/{n_cases} cases ({rate_:.1f} cases/s, compile included"
            + (f"; {stragglers} resumed past {split_steps} steps)" if split else ")"))
        res = {"robot": name, "cases": done, "first_case": first, "steps": STEPS[name], "seed": seed, "tol": tol,
               "curve": curve, "plan_chunk": plan_chunk, "loops": loops,
               "split_steps": split_steps if split else 0, "straggler_batch": b2 if split else 0,
               "stragglers": stragglers,
               "dynamics": dynamics or "default", "periods": dict(sorted(periods.items())),
               "failed": failed, "violated": violated, "counts": dict(counts), "worst": dict(worst),
               "traversal_time_median": median_time(periods, counts["unfinished"]),
               "seconds": time.perf_counter() - t0, "chunk": chunk,
               "failures": failures, "worst_cases": worst_case, "per_case": per_case}
        if on_chunk is not None:
            on_chunk(res)
    return res


def median_time(periods: dict, unfinished: int) -> float:
    """Median traversal time [s] of a histogram of traversal periods, unfinished cases as +inf."""
    t = np.repeat(np.array([int(n) for n in periods], float) * DT, list(periods.values()))
    return float(np.median(np.concatenate([t, np.full(unfinished, np.inf)])))


def merge(parts: list[dict]) -> dict:
    """The figures of the union of runs of disjoint chunk ranges of one seed (``run``'s results).

    Counts, failing and violating cases and seconds add up; the worst excesses are the largest
    (with their cases); the failures kept are the first ``MAX_RECORDS`` by case number; the
    median traversal time is that of the merged histogram of periods (unfinished cases as +inf).
    """
    if not parts:
        raise ValueError("parts: nothing to merge")
    same = ("robot", "seed", "chunk", "curve", "tol", "steps", "loops", "dynamics")
    parts = [{"loops": "auto", "dynamics": "default"} | p for p in parts]  # JSONs written before these options
    for p in parts:
        if "periods" not in p or "first_case" not in p:
            raise ValueError(f"parts: a {p['robot']} result without 'periods'/'first_case' "
                             "(written before --first-chunk existed)")
        diff = [k for k in same if p[k] != parts[0][k]]
        if diff:
            raise ValueError(f"parts: results differ in {diff}; only ranges of one run's draws merge")
    parts = sorted(parts, key=lambda p: p["first_case"])
    for a, b in zip(parts, parts[1:]):
        if a["first_case"] + a["cases"] > b["first_case"]:
            raise ValueError(f"parts: case ranges overlap ({a['first_case']}+{a['cases']} and {b['first_case']})")
    out = {k: parts[0][k] for k in same}
    out["ranges"] = [[p["first_case"], p["first_case"] + p["cases"]] for p in parts]
    out["first_case"] = parts[0]["first_case"]
    for k in ("cases", "failed", "violated", "seconds"):
        out[k] = sum(p[k] for p in parts)
    out["counts"] = {k: sum(p["counts"][k] for p in parts) for k in parts[0]["counts"]}
    out["worst"], out["worst_cases"] = {}, {}
    for k in KEYS:
        best = max(parts, key=lambda p: p["worst"][k])
        out["worst"][k] = best["worst"][k]
        if k in best["worst_cases"]:
            out["worst_cases"][k] = best["worst_cases"][k]
    out["failures"] = sorted((f for p in parts for f in p["failures"]), key=lambda f: f["case"])[:MAX_RECORDS]
    periods: dict[int, int] = {}
    for p in parts:
        for n, c in p["periods"].items():
            periods[int(n)] = periods.get(int(n), 0) + c
    out["periods"] = dict(sorted(periods.items()))
    out["traversal_time_median"] = median_time(periods, out["counts"]["unfinished"])
    return out


def replay(name: str, record: dict, n_steps: int | None = None, curve: int = CURVE):
    """Re-run one recorded failing case alone (``failures`` entry of the JSON): its trajectory."""
    inp = record["input"]
    w = np.asarray(inp["w"])[None]
    c = {"w": w[0], "m": spline_second(w)[0], "v": np.asarray(inp["v"]), "u0": np.asarray(inp["u0"]),
         "lims": {k: (np.asarray(lo), np.asarray(hi)) for k, (lo, hi) in inp["lims"].items()}}
    c = jax.tree.map(jnp.asarray, c)
    sc, law, u0 = make_case(js.load_robot(name), c, curve)
    return sc, jax.jit(js.scale, static_argnums=2)(sc, law, n_steps or STEPS[name], u0)

"""Sensor and actuator faults in the paper's closed loop: the study table of
``benchmarks/faults.py`` (fault kind × severity → path error, limits, clipped periods,
rejected measurements), run at a small size by ``tests/closedloop/test_faults.py``.

The paper's "full" scenario (RP robot, all five limits, look-ahead, the exact model) with one
fault from period ``start`` on: measurements lost (NaN) or frozen for ``n`` periods, a bias
step of ``b`` on the measured q, or an actuator whose torque limit is a fraction ``f`` of the
model's (the scaler's limits stay the model's). All runs of a table are one ``vmap``.
"""

from __future__ import annotations

import dataclasses
import time

import jax
import jax.numpy as jnp
import numpy as np

import jaxscale as js

KINDS = ("none", "lost", "frozen", "bias", "actuator")


def fault_of(kind: str, severity: float, start: int, n_dof: int) -> tuple[js.closedloop.Faults, float]:
    """(the :class:`~jaxscale.closedloop.Faults`, the plant's torque-limit factor) of one run;
    ``severity``: periods (lost, frozen), the bias in rad/m (bias), the factor (actuator)."""
    if kind not in KINDS:
        raise ValueError(f"kind: one of {KINDS}, got {kind!r}")
    f = js.closedloop.Faults(bias=jnp.zeros(n_dof))
    if kind == "lost":
        f = dataclasses.replace(f, drop_start=start, drop_periods=int(severity))
    elif kind == "frozen":
        f = dataclasses.replace(f, freeze_start=start, freeze_periods=int(severity))
    elif kind == "bias":
        f = dataclasses.replace(f, bias_start=start, bias=jnp.full(n_dof, float(severity)))
    return f, (float(severity) if kind == "actuator" else 1.0)


def simulate_rows(rows: list[tuple[str, float]], start: int = 2200, n_steps: int | None = None,
                  record: bool = False):
    """The closed loop once per (kind, severity) in ``rows``, as one vmapped program: what
    :func:`jaxscale.simulate` returns (the metrics, with ``record`` the signals first), each
    leaf with a leading axis over the rows, as NumPy arrays."""
    cl, law, n = js.paper.paper_scenario("full")
    n = n if n_steps is None else n_steps
    n_dof = cl.scaler.estimator.robot.n_dof
    runs = [fault_of(k, s, start, n_dof) for k, s in rows]
    faults = jax.tree.map(lambda *x: jnp.stack([jnp.asarray(v) for v in x]), *[f for f, _ in runs])
    factor = jnp.asarray([a for _, a in runs])
    tau = cl.plant.tau

    def one(f, a):
        plant = dataclasses.replace(cl.plant, tau=js.Limit(a * tau.lo, a * tau.hi))
        return js.simulate(dataclasses.replace(cl, faults=f, plant=plant), law, n, record=record)

    return jax.tree.map(np.asarray, jax.jit(jax.vmap(one))(faults, factor))


def records(rows: list[tuple[str, float]], metrics) -> list[dict]:
    """One record per row: the :class:`~jaxscale.closedloop.Metrics` as floats, with ``kind``
    and ``severity``."""
    return [{"kind": k, "severity": s, **{name: float(getattr(metrics, name)[i]) for name in metrics._fields}}
            for i, (k, s) in enumerate(rows)]


def run(rows: list[tuple[str, float]], start: int = 2200, n_steps: int | None = None, log=print) -> list[dict]:
    """The study table: :func:`records` of :func:`simulate_rows` (metrics only)."""
    t0 = time.perf_counter()
    m = simulate_rows(rows, start, n_steps)
    log(f"  {len(rows)} closed-loop runs: {time.perf_counter() - t0:.0f} s")
    return records(rows, m)

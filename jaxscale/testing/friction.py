"""Torque limits under real Coulomb friction: the property suite's random cases scaled with
and without the friction-robust torque rows (``js.load_robot(..., friction_band=δ)``), and
every sample's torque re-checked outside jaxscale by MuJoCo's C ``mj_inverse`` twice:

- with MuJoCo's own friction loss (``frictionloss`` through its soft-constraint solver, as a
  MuJoCo plant applies it: near a velocity reversal its sign follows q̈ + b·q̇ with b the
  constraint's damping, ~105 /s for MuJoCo's default solver parameters, not q̇ alone);
- with the model jaxscale's rows use, the rigid body plus V₂·tanh(q̇/ε).

``benchmarks/friction.py`` is its command line; ``tests/bounds/test_friction.py`` runs it
at a small size.
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

import jaxscale as js

from ..dynamics._model import compile_model
from . import cases


def mj_friction_model(name: str) -> mujoco.MjModel:
    """The C model of ``name`` with its ``frictionloss`` applied by MuJoCo's constraint solver
    (contacts and the implicit Euler damping off, as in :func:`jaxscale.mj_model`)."""
    m = compile_model(name)[0]
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT) | int(mujoco.mjtDisableBit.mjDSBL_EULERDAMP)
    return m


def inverse(m, d, q, dq, ddq) -> np.ndarray:
    """``qfrc_inverse`` of every sample (rows of q, q̇, q̈)."""
    out = np.empty_like(q)
    for i in range(q.shape[0]):
        d.qpos[:], d.qvel[:], d.qacc[:] = q[i], dq[i], ddq[i]
        mujoco.mj_inverse(m, d)
        out[i] = d.qfrc_inverse
    return out


def run(name: str, n_cases: int, seed: int, bands, steps: int = 4000, log=print) -> list[dict]:
    """Scale ``n_cases`` random cases (:func:`jaxscale.testing.cases.draw`, seed ``seed``) with
    each friction band δ in ``bands`` and re-check every sample's torque until the path end.

    Returns:
      one record per δ: ``band``, ``seconds`` (compile included), per case ``T`` (traversal
      time, inf if not finished within ``steps``), ``mujoco`` and ``tanh`` (the torque's worst
      excess, fraction of the range, with MuJoCo's friction loss and with the model's term),
      ``empty`` (an empty bound interval).
    """
    c = cases.draw(name, n_cases, np.random.default_rng(seed))
    m_f, m_0 = mj_friction_model(name), js.mj_model(name)
    d_f, d_0 = mujoco.MjData(m_f), mujoco.MjData(m_0)
    out = []
    for band in bands:
        robot = js.load_robot(name, friction_band=float(band))
        v2, eps = np.asarray(robot.coulomb), float(robot.eps)

        def one(ci, robot=robot):
            sc, law, u0 = cases.make_case(robot, ci)
            return js.scale(sc, law, steps, u0=u0)

        t0 = time.perf_counter()
        tr = jax.jit(jax.vmap(one))(jax.tree.map(jnp.asarray, c))
        s = jax.tree.map(np.asarray, tr.samples)
        rec = {"band": float(band), "T": np.asarray(tr.traversal_time).tolist(), "mujoco": [], "tanh": [],
               "empty": np.asarray(tr.any_empty).tolist()}
        for i in range(n_cases):
            lo, hi = c["lims"]["tau"][0][i], c["lims"]["tau"][1][i]
            end = np.nonzero(s.done[i])[0]
            k = int(end[0]) if end.size else steps
            q, dq, ddq = s.q[i, :k], s.dq[i, :k], s.ddq[i, :k]
            rec["mujoco"].append(cases.range_excess(inverse(m_f, d_f, q, dq, ddq), lo, hi))
            rec["tanh"].append(cases.range_excess(inverse(m_0, d_0, q, dq, ddq) + v2 * np.tanh(dq / eps), lo, hi))
        rec["seconds"] = time.perf_counter() - t0
        log(f"  {name}: band {band:g}: {rec['seconds']:.0f} s, worst excess MuJoCo {max(rec['mujoco']):.3g}, "
            f"tanh {max(rec['tanh']):.3g}")
        out.append(rec)
    return out

"""Gradient tuning of controller gains and scaler parameters over a batch of perturbed plants.

Parameters θ (a pytree, all unconstrained):
  log_kp, log_kv: the IDC gains are K_p·exp(log_kp), K_v·exp(log_kv) (per joint);
  logit_psi: the scaler's global bound factor ψ = sigmoid(logit_psi) (thesis ch. 2);
  logit_margin: the feasibility margin κ = 0.5·sigmoid(logit_margin) (the local R̃⁺).

Objective over a batch of Monte-Carlo draws (:func:`~jaxscale.draw`):
  J(θ) = mean_b [ 1e3·mean_k e_curve,k  +  w_lag·mean_k (u_d,k − u_k)⁺
                  + w_pen·mean_k (softplus-free squared excess of |τ_cmd| and |τ̇_cmd|) ].

Where the gradient is true and where it is relaxed:
- The closed loop is differentiated exactly as simulated: the plant's torque saturation
  (``clip``) and the filter's switching (``sign``/``where``) are piecewise smooth, and JAX
  returns the derivative of the active branch. The filter's switching surfaces are crossed
  on a set of measure zero, so J is differentiable almost everywhere; across a switch the
  gradient sees only the branch taken (no relaxation is applied).
- Coulomb friction uses tanh(q̇/ε) in the models (already smooth).
- The objective itself uses squared positive parts (C¹) for the lag and the penalties, and the
  *mean* path error rather than the max (a max has a gradient on a single sample only).
- The gradient is taken in forward mode (``jax.jacfwd``, one tangent per parameter): with
  five to seven parameters it is cheaper to compile and to run than reverse mode through a
  6000-step ``lax.scan``, and it gives the same numbers (checked against central finite
  differences in the tests).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.flatten_util
import jax.numpy as jnp
import numpy as np
import optax

from ..closedloop import ClosedLoop, simulate
from ..scaler import with_estimator
from ..timelaw import TimeLaw
from ._montecarlo import Draws, sample_closed_loop


class Weights(NamedTuple):
    """Weights of the tuning objective's terms next to the mean path error: the lag
    (u_d − u)⁺² and the squared excess of commanded |τ|, |τ̇| over their limits."""

    lag: float = 1.0
    penalty: float = 1.0


def initial_params(psi: float = 0.95, margin: float = 0.1) -> dict:
    """θ at the nominal gains and the given ψ, κ."""
    psi = jnp.asarray(psi, float)
    k = jnp.asarray(2 * margin, float)
    return {"log_kp": jnp.zeros(2), "log_kv": jnp.zeros(2),
            "logit_psi": jnp.log(psi / (1 - psi)), "logit_margin": jnp.log(k / (1 - k))}


def apply_params(cl: ClosedLoop, theta: dict) -> ClosedLoop:
    """The closed loop with θ applied (gains, ψ, κ)."""
    ctrl = dataclasses.replace(cl.controller, kp=cl.controller.kp * jnp.exp(theta["log_kp"]),
                               kv=cl.controller.kv * jnp.exp(theta["log_kv"]))
    scaler = with_estimator(cl.scaler, psi=jax.nn.sigmoid(theta["logit_psi"]),
                            feasibility_margin=0.5 * jax.nn.sigmoid(theta["logit_margin"]))
    return dataclasses.replace(cl, controller=ctrl, scaler=scaler)


def objective(theta: dict, base: ClosedLoop, law: TimeLaw, draws: Draws, n_steps: int,
              weights: Weights | None = None) -> jax.Array:
    """J(θ) over the batch ``draws`` (see the module docstring)."""
    weights = Weights() if weights is None else weights
    lim = base.scaler.estimator.limits
    tau_hi = jnp.maximum(jnp.abs(lim.tau.lo), jnp.abs(lim.tau.hi))
    rate = lim.taud
    taud_hi = None if rate is None else jnp.maximum(jnp.abs(rate.lo), jnp.abs(rate.hi))

    def one(d: Draws) -> jax.Array:
        cl = apply_params(sample_closed_loop(base, d), theta)
        s, _ = simulate(cl, law, n_steps, d.key)
        lag = jnp.mean(jnp.maximum(s.u_d - s.u, 0.0) ** 2)
        pen = jnp.mean((jnp.maximum(jnp.abs(s.tau_cmd) - d.tau_scale * tau_hi, 0.0) / tau_hi) ** 2)
        if taud_hi is not None:
            pen = pen + jnp.mean((jnp.maximum(jnp.abs(s.dtau_cmd[1:]) - taud_hi, 0.0) / taud_hi) ** 2)
        return 1e3 * jnp.mean(s.error_curve) + weights.lag * 1e3 * lag + weights.penalty * 1e2 * pen

    return jnp.mean(jax.vmap(one)(draws))


def value_and_grad_fwd(f: Callable[[dict], jax.Array]) -> Callable[[dict], tuple[jax.Array, dict]]:
    """(f(θ), ∇f(θ)) in forward mode: one jvp per scalar parameter, batched with vmap."""

    def vg(theta: dict):
        flat, unravel = jax.flatten_util.ravel_pytree(theta)
        g = lambda x: f(unravel(x))  # noqa: E731
        basis = jnp.eye(flat.size, dtype=flat.dtype)
        vals, grads = jax.vmap(lambda v: jax.jvp(g, (flat,), (v,)))(basis)
        return vals[0], unravel(grads)

    return vg


@functools.partial(jax.jit, static_argnames=("n_steps",))
def _value_and_grad(theta, base, law, draws, weights, n_steps):
    return value_and_grad_fwd(lambda th: objective(th, base, law, draws, n_steps, weights))(theta)


def _canonical(theta: dict, weights: Weights | None) -> tuple[dict, Weights]:
    # one compiled function per shape: no weak types, weights always given, and host values
    # (optax's updates are committed to a device; a committed argument is another signature)
    dtype = jnp.result_type(float)
    theta = jax.tree.map(lambda x: jnp.asarray(np.asarray(x), dtype), theta)
    weights = Weights() if weights is None else weights
    return theta, Weights(*(jnp.asarray(w, dtype) for w in weights))


def objective_value_and_grad(theta: dict, base: ClosedLoop, law: TimeLaw, draws: Draws, n_steps: int,
                             weights: Weights | None = None) -> tuple[jax.Array, dict]:
    """(J(θ), ∇J(θ)) by forward mode, compiled once per shape (what :func:`tune` iterates)."""
    theta, weights = _canonical(theta, weights)
    return _value_and_grad(theta, base, law, draws, weights, n_steps)


def tune(base: ClosedLoop, law: TimeLaw, train: Draws, n_steps: int, iters: int,
         theta: dict | None = None, optimizer: optax.GradientTransformation | None = None,
         weights: Weights | None = None, callback: Callable[[int, float], None] | None = None
         ) -> tuple[dict, list[float]]:
    """Run ``iters`` optax steps on J over ``train``; returns (θ, training objectives).

    Iterates whose objective is NaN are rejected (reported in the history as NaN and θ kept).
    """
    theta = initial_params() if theta is None else theta
    optimizer = optax.adam(0.05) if optimizer is None else optimizer
    state = optimizer.init(theta)
    history = []
    for i in range(iters):
        val, grad = objective_value_and_grad(theta, base, law, train, n_steps, weights)
        val = float(val)
        history.append(val)
        if callback is not None:
            callback(i, val)
        if not jnp.isfinite(val) or not all(bool(jnp.all(jnp.isfinite(g))) for g in jax.tree.leaves(grad)):
            continue
        upd, state = optimizer.update(grad, state, theta)
        theta = optax.apply_updates(theta, upd)
    return theta, history

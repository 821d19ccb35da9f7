"""Tune the IDC gains K_p, K_v and the scaler's ψ by gradient descent (optax) on perturbed RP models.

    python examples/tune_rp.py [--steps 1500] [--iters 15] [--batch 4]

Objective over a batch of plants (masses, inertias ×U(0.8, 1.2), model without viscous
friction and half the Coulomb friction, as in the paper's Fig. 7):
  mean path error [mm] + w_lag · mean (u_d − u)⁺ + w_pen · (smooth penalty on τ and τ̇ excess).
The gradient is the true one of the simulated closed loop (saturations give the exact
gradient of the clipped function; Coulomb friction is smooth), taken by ``jax.grad``
through ``simulate``. Prints the objective on a held-out batch before and after.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import jax
import jax.numpy as jnp

jax.config.update("jax_enable_x64", True)
import optax  # noqa: E402

import jaxscale as js  # noqa: E402


def objective(theta, draws, study, w_lag=1.0, w_pen=1.0):
    base, law, _ = js.paper_scenario("full")

    def one(d):
        cl = js.sample_closed_loop(base, d)
        ctrl = dataclasses.replace(cl.controller, kp=cl.controller.kp * jnp.exp(theta["log_kp"]),
                                   kv=cl.controller.kv * jnp.exp(theta["log_kv"]))
        scaler = dataclasses.replace(cl.scaler, psi=jax.nn.sigmoid(theta["logit_psi"]))
        cl = dataclasses.replace(cl, controller=ctrl, scaler=scaler)
        s, _ = js.simulate(cl, law, study.n_steps, d.key)
        lag = jnp.mean(jnp.maximum(s.u_d - s.u, 0.0))
        tau_x = jnp.maximum(jnp.abs(s.tau_cmd) - 20.0, 0.0)
        taud_x = jnp.maximum(jnp.abs(s.dtau_cmd[1:]) - 300.0, 0.0) / 300.0
        pen = jnp.mean(tau_x**2) + jnp.mean(taud_x**2)
        return 1e3 * jnp.mean(s.error_curve) + w_lag * lag + w_pen * pen

    return jnp.mean(jax.vmap(one)(draws))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=1500)
    ap.add_argument("--iters", type=int, default=15)
    ap.add_argument("--batch", type=int, default=4)
    args = ap.parse_args()
    study = js.Study(n_samples=args.batch, n_steps=args.steps, seed=1)
    train = js.draw(study, 3)
    held = js.draw(dataclasses.replace(study, seed=2), 3)
    theta = {"log_kp": jnp.zeros(2), "log_kv": jnp.zeros(2), "logit_psi": jnp.asarray(3.0)}
    f = jax.jit(lambda th, d: objective(th, d, study))
    g = jax.jit(jax.value_and_grad(lambda th, d: objective(th, d, study)))
    opt = optax.adam(0.1)
    state = opt.init(theta)
    t0 = time.perf_counter()
    before = float(f(theta, held))
    print(f"held-out objective before: {before:.4f}  ({time.perf_counter() - t0:.0f} s incl. compile)", flush=True)
    for i in range(args.iters):
        val, grad = g(theta, train)
        upd, state = opt.update(grad, state)
        theta = optax.apply_updates(theta, upd)
        print(f"iter {i:2d} train objective {float(val):.4f}", flush=True)
    after = float(f(theta, held))
    print(f"held-out objective after:  {after:.4f}  (K_p ×{jnp.exp(theta['log_kp'])}, K_v ×{jnp.exp(theta['log_kv'])}, "
          f"ψ = {float(jax.nn.sigmoid(theta['logit_psi'])):.3f}; {time.perf_counter() - t0:.0f} s total)")


if __name__ == "__main__":
    main()

"""Tune the IDC gains K_p, K_v, the scaler's ψ and feasibility margin κ with optax on perturbed RP models.

    python examples/05_tune_rp.py [--steps 1500] [--iters 20] [--batch 8] [--plot F.png]

The plants are the paper's uncertain-model case (masses, inertias × U(0.8, 1.2); the
controller's model has no viscous friction and half the Coulomb friction). The objective
(``js.studies.objective``) is mean path error [mm] + lag of u behind u_d + a smooth
penalty on commanded τ, τ̇ excess; its gradient is the forward-mode derivative of the
simulated closed loop. Prints the objective on a held-out batch (other seed) before and after.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import optax  # noqa: E402

import jaxscale as js  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=1500)
    ap.add_argument("--iters", type=int, default=20)
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--lr", type=float, default=0.1)
    ap.add_argument("--plot", default="05_tune_rp.png", help="PNG to write ('' for none; matplotlib)")
    args = ap.parse_args()
    base, law, _ = js.paper.paper_scenario("full")
    study = js.studies.Study(n_samples=args.batch, n_steps=args.steps, seed=1)
    train = js.studies.draw(study, 3)
    held = js.studies.draw(dataclasses.replace(study, seed=2), 3)
    f = jax.jit(lambda th: js.studies.objective(th, base, law, held, args.steps))
    theta0 = js.studies.initial_params()
    t0 = time.perf_counter()
    before = float(f(theta0))
    print(f"held-out objective before: {before:.4f}", flush=True)
    theta, hist = js.studies.tune(base, law, train, args.steps, args.iters, theta0, optax.adam(args.lr),
                          callback=lambda i, v: print(f"iter {i:2d}  train objective {v:.4f}", flush=True))
    after = float(f(theta))
    print(f"held-out objective after:  {after:.4f}  ({after / before:.3f} × before)")
    print(f"K_p × {jnp.exp(theta['log_kp'])}, K_v × {jnp.exp(theta['log_kv'])}, "
          f"ψ = {float(jax.nn.sigmoid(theta['logit_psi'])):.3f}, "
          f"κ = {float(0.5 * jax.nn.sigmoid(theta['logit_margin'])):.3f}; {time.perf_counter() - t0:.0f} s")
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6, 3.4))
        ax.plot(range(len(hist)), hist, "o-", ms=3, label="training batch")
        ax.axhline(before, color="C1", ls="--", lw=0.8, label="held-out, before")
        ax.axhline(after, color="C2", ls="--", lw=0.8, label="held-out, after")
        ax.set_xlabel("optax iteration")
        ax.set_ylabel("objective")
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(args.plot, dpi=110)
        print(f"wrote {args.plot}")


if __name__ == "__main__":
    main()

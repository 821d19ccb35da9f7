"""Gradient tuning (issue 5): forward-mode gradient of the batch objective against central
differences, and a few optax steps lowering the objective on a held-out batch."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

import jaxscale as js

N_STEPS = 300
BATCH = 2


@pytest.fixture(scope="module")
def setup():
    base, law, _ = js.paper_scenario("full")
    study = js.Study(n_samples=BATCH, n_steps=N_STEPS, seed=1)
    train = js.draw(study, 3)
    held = js.draw(dataclasses.replace(study, seed=2), 3)
    jf = jax.jit(js.tuning_objective, static_argnames="n_steps")

    def f(theta, *args, **kw):  # host values: one compiled signature for every θ
        return jf(jax.tree.map(lambda x: jnp.asarray(np.asarray(x)), theta), *args, **kw)

    return base, law, train, held, f


def test_tuning_gradient_matches_central_differences(setup):
    base, law, train, _, f = setup
    theta = js.tuning_initial_params()
    val, grad = js.tuning_value_and_grad(theta, base, law, train, N_STEPS)
    assert float(val) == pytest.approx(float(f(theta, base, law, train, n_steps=N_STEPS)), rel=1e-12)
    h = 1e-4
    for name, idx in (("log_kp", 1), ("log_kv", 0), ("logit_psi", None), ("logit_margin", None)):
        def shifted(s, name=name, idx=idx):
            x = theta[name]
            x = x + s if idx is None else x.at[idx].add(s)
            return float(f({**theta, name: x}, base, law, train, n_steps=N_STEPS))

        fd = (shifted(h) - shifted(-h)) / (2 * h)
        g = float(grad[name] if idx is None else grad[name][idx])
        assert np.isfinite(g)
        assert g == pytest.approx(fd, rel=2e-3, abs=1e-7), name


def test_tuning_lowers_the_held_out_objective(setup):
    base, law, train, held, f = setup
    theta0 = js.tuning_initial_params()
    theta, hist = js.tune(base, law, train, N_STEPS, 4, theta0, optax.adam(0.1))
    assert all(np.isfinite(hist)) and hist[-1] < hist[0]
    before = float(f(theta0, base, law, held, n_steps=N_STEPS))
    after = float(f(theta, base, law, held, n_steps=N_STEPS))
    assert after < 0.97 * before, (before, after)
    assert not any(bool(jnp.allclose(theta[k], theta0[k])) for k in ("log_kp", "log_kv"))

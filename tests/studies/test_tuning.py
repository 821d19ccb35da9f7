"""Gradient tuning (issue 5): forward-mode gradient of the batch objective against central
differences, and a few optax steps lowering the objective on a held-out batch.

All three are slow (``--runslow``): compiling the closed loop's forward mode takes minutes
on 2 cores. The first two run the closed loop without the velocity look-ahead, every
evaluation through the one compiled value-and-gradient function; the full scenario,
look-ahead included, is checked against a separately compiled objective.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

import jaxscale as js

N_STEPS = 300
BATCH = 2
PARAMS = (("log_kp", 1), ("log_kv", 0), ("logit_psi", None), ("logit_margin", None))


def _draws():
    study = js.studies.Study(n_samples=BATCH, n_steps=N_STEPS, seed=1)
    return js.studies.draw(study, 3), js.studies.draw(dataclasses.replace(study, seed=2), 3)


@pytest.fixture(scope="module")
def light():
    base, law, _ = js.paper.paper_scenario("full", lookahead_points=0)
    return (base, law, *_draws())


def _shift(theta, name, idx, s):
    x = theta[name]
    return {**theta, name: x + s if idx is None else x.at[idx].add(s)}


def _check_gradient(value, theta, grad, h=1e-4):
    for name, idx in PARAMS:
        fd = (value(_shift(theta, name, idx, h)) - value(_shift(theta, name, idx, -h))) / (2 * h)
        g = float(grad[name] if idx is None else grad[name][idx])
        assert np.isfinite(g)
        assert g == pytest.approx(fd, rel=2e-3, abs=1e-7), name


@pytest.mark.slow  # ~220 s (12 gradient evaluations)
def test_tuning_gradient_matches_central_differences(light):
    base, law, train, _ = light
    theta = js.studies.initial_params()
    _, grad = js.studies.objective_value_and_grad(theta, base, law, train, N_STEPS)

    def value(th):  # the primal of the same compiled function
        return float(js.studies.objective_value_and_grad(th, base, law, train, N_STEPS)[0])

    _check_gradient(value, theta, grad)


@pytest.mark.slow  # ~270 s, mostly compiling the objective's gradient (--runslow)
def test_tuning_lowers_the_held_out_objective(light):
    base, law, train, held = light
    theta0 = js.studies.initial_params()
    theta, hist = js.studies.tune(base, law, train, N_STEPS, 4, theta0, optax.adam(0.1))
    assert all(np.isfinite(hist)) and hist[-1] < hist[0]
    before = float(js.studies.objective_value_and_grad(theta0, base, law, held, N_STEPS)[0])
    after = float(js.studies.objective_value_and_grad(theta, base, law, held, N_STEPS)[0])
    assert after < 0.97 * before, (before, after)
    assert not any(bool(jnp.allclose(theta[k], theta0[k])) for k in ("log_kp", "log_kv"))


@pytest.mark.slow
def test_tuning_gradient_of_the_full_scenario_matches_central_differences():
    """The paper's full scenario with its 16-point look-ahead; the value equals a separately
    compiled objective, and the gradient central differences of it."""
    base, law, _ = js.paper.paper_scenario("full")
    train, _ = _draws()
    jf = jax.jit(js.studies.objective, static_argnames="n_steps")

    def value(th):  # host values: one compiled signature for every θ
        return float(jf(jax.tree.map(lambda x: jnp.asarray(np.asarray(x)), th), base, law, train, n_steps=N_STEPS))

    theta = js.studies.initial_params()
    val, grad = js.studies.objective_value_and_grad(theta, base, law, train, N_STEPS)
    assert float(val) == pytest.approx(value(theta), rel=1e-12)
    _check_gradient(value, theta, grad)

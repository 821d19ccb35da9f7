"""Monte-Carlo studies: batched = single runs, chunking and sharding do not change results."""

import json
import subprocess
import sys
import textwrap

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxscale as js
from jaxscale import cli

# Without the look-ahead: these tests are about batching, chunking and sharding, and the
# closed loop compiles several times faster (the look-ahead is in test_closed_loop).
STUDY = js.studies.Study(n_samples=6, seed=3, noise_std=(0.0, 2e-3), axes=(0.9, 1.1), tau_scale=(0.9, 1.1),
                 n_steps=300, chunk_size=4, lookahead_points=0)


@pytest.fixture(scope="module")
def study_run():
    return js.studies.run_study(STUDY, shard=False)


@pytest.mark.slow  # ~60 s of single runs after the study's
def test_study_samples_equal_single_simulate_calls(study_run):
    draws, metrics = study_run
    single = jax.jit(lambda d: js.studies.run_sample(STUDY, d))
    for i in range(STUDY.n_samples):
        m = single(jax.tree.map(lambda x: x[i], draws))
        for k in m._fields:
            np.testing.assert_allclose(np.asarray(getattr(m, k)), getattr(metrics, k)[i], rtol=1e-8, atol=1e-12,
                                       err_msg=k)
    assert len(set(np.round(metrics.error_curve, 12))) == STUDY.n_samples  # the samples differ


def test_draws_are_reproducible_and_independent_of_chunking():
    a = js.studies.draw(STUDY, 3)
    b = js.studies.draw(js.studies.Study(**{**STUDY.__dict__, "chunk_size": 2}), 3)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    assert np.all(np.abs(np.asarray(a.mass) - 1) <= 0.2)


def test_bad_study_arguments_are_named(tmp_path):
    with pytest.raises(ValueError, match="coulomb"):
        js.studies.Study(coulomb=(1.0, 0.5))
    with pytest.raises(ValueError, match="n_samples"):
        js.studies.Study(n_samples=0)
    with pytest.raises(ValueError, match="lookahead_points"):
        js.studies.Study(lookahead_points=-1)
    p = tmp_path / "s.json"
    p.write_text(json.dumps({"n_sample": 3}))
    with pytest.raises(ValueError, match="unknown keys"):
        js.studies.load_study(p)


@pytest.mark.parametrize("text, key", [
    ("[" * 100000 + "]" * 100000, "nested too deeply"),
    ("[1, 2]", "study: expected an object"),
    ('{"n_samples": ', "study: cannot read"),
    ('{"n_samples": "many"}', "n_samples: expected an integer, got 'many'"),
    ('{"n_samples": 2.5}', "n_samples: expected an integer"),
    ('{"chunk_size": true}', "chunk_size: expected an integer"),
    ('{"seed": null}', "seed: expected an integer"),
    ('{"mass": "0.1"}', "mass: a perturbation range in [0, 1)"),
    ('{"axes": [1, "x"]}', "axes: need [lo, hi]"),
    ('{"axes": 1.0}', "axes: need [lo, hi]"),
    ('{"noise_std": [0, 1, 2]}', "noise_std: need [lo, hi]"),
    ('{"tau_scale": [1, NaN]}', "tau_scale: need [lo, hi]"),
    ('{"n_steps": 0}', "n_steps: must be >= 1"),
    ('{"n_samples": 10000000000000}', "n_samples: 10000000000000 samples' draws and metrics would need"),
])
def test_hostile_study_files_get_one_line_and_no_output(tmp_path, capsys, text, key):
    path = tmp_path / "study.json"
    path.write_text(text)
    out = tmp_path / "out"
    assert cli.main(["montecarlo", str(path), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"jaxscale montecarlo: error: {path}: "), err
    assert key in err and "Traceback" not in err, err
    assert not out.exists()


def test_a_chunk_that_cannot_fit_its_device_is_refused_before_it_runs(monkeypatch):
    """``check_chunk`` reads XLA's memory analysis of the compiled program (here 2 × 8 MB of
    argument and output) and compares it with the device's memory."""
    from jaxscale.studies import _montecarlo

    compiled = jax.jit(lambda x: 2.0 * x).lower(jax.ShapeDtypeStruct((1000, 1000), jnp.float64)).compile()
    monkeypatch.setattr(_montecarlo, "device_memory", lambda device: 64_000_000)
    _montecarlo.check_chunk(compiled, 1000)  # 16 MB of 32 MB
    monkeypatch.setattr(_montecarlo, "device_memory", lambda device: 20_000_000)
    with pytest.raises(ValueError, match=r"^chunk_size: a chunk of 1000 samples .* would need ~0.016 GB"):
        _montecarlo.check_chunk(compiled, 1000)


def test_write_study(tmp_path, study_run):
    draws, metrics = study_run
    report = js.studies.write_study(STUDY, draws, metrics, tmp_path)
    text = report.read_text()
    assert "error_curve" in text and "clipped" in text
    z = np.load(tmp_path / "metrics.npz")
    np.testing.assert_array_equal(z["error_curve"], metrics.error_curve)


def test_check_metrics_names_the_run(study_run):
    from jax.experimental import checkify

    _, m = study_run
    m = jax.tree.map(jnp.asarray, m)

    def check(**kw):
        return jax.jit(checkify.checkify(lambda x: js.check_metrics(x, **kw)))

    assert not np.any(m.any_nan) and not np.any(m.any_empty)
    assert check()(m)[0].get() is None
    with pytest.raises(checkify.JaxRuntimeError, match=r"NaN in u, q, q̇ or the commanded torque in run 4"):
        check()(m._replace(any_nan=m.any_nan.at[4].set(True)))[0].throw()
    with pytest.raises(checkify.JaxRuntimeError, match=r"empty bound interval in run 2"):
        check()(m._replace(any_empty=m.any_empty.at[2].set(True)))[0].throw()
    assert check(allow_empty=True)(m._replace(any_empty=m.any_empty.at[2].set(True)))[0].get() is None
    # 300 periods end before the path does: every run is unfinished, the first is named
    assert not np.any(np.isfinite(m.traversal_time))
    with pytest.raises(checkify.JaxRuntimeError, match=r"run 0 did not reach the path end"):
        check(require_finished=True)(m)[0].throw()
    # the largest violation of the study, just under it: only that field and run fail
    names = ("viol_qd", "viol_qdd", "viol_qddd", "viol_tau", "viol_taud")
    v = np.stack([np.asarray(getattr(m, k)) for k in names])
    field, run = np.unravel_index(np.argmax(v), v.shape)
    top = float(v[field, run])
    assert top > 0 and np.sum(v > 0.999 * top) == 1
    with pytest.raises(checkify.JaxRuntimeError, match=rf"{names[field]} = .* in run {run}\b"):
        check(max_violation=0.999 * top)(m)[0].throw()
    assert check(max_violation=top)(m)[0].get() is None
    with pytest.raises(ValueError, match="max_violation"):
        js.check_metrics(m, max_violation=-1.0)


SHARDED = textwrap.dedent("""
    import os, sys
    os.environ["XLA_FLAGS"] = "--xla_force_host_platform_device_count=4 " + os.environ.get("XLA_FLAGS", "")
    import jax
    jax.config.update("jax_enable_x64", True)
    import numpy as np
    import jaxscale as js
    assert len(jax.devices()) == 4
    study = js.studies.Study(n_samples=6, seed=3, noise_std=(0.0, 2e-3), axes=(0.9, 1.1), tau_scale=(0.9, 1.1),
                     n_steps=300, chunk_size=4, lookahead_points=0)
    draws, m = js.studies.run_study(study, shard=True)
    np.save(sys.argv[1], np.stack([m.error_curve, m.viol_taud, m.traversal_time]))
    if sys.argv[2] == "full":  # simulate_batch over the same samples, sharded (6 -> padded to 8)
        base, law, _ = js.paper.paper_scenario("full", lookahead_points=0)
        loops = jax.vmap(lambda d: js.studies.sample_closed_loop(base, d))(jax.tree.map(jax.numpy.asarray, draws))
        mb = js.simulate_batch(loops, law, study.n_steps, draws.key)
        for k in m._fields:
            np.testing.assert_allclose(np.asarray(getattr(mb, k)), getattr(m, k), rtol=1e-8, atol=1e-12, err_msg=k)
    # scale_batch: 3 kinematic spline paths on 4 devices and on one
    rng = np.random.default_rng(0)
    paths = js.stack_paths([js.spline_path(rng.uniform(-1, 1, (5, 2))) for _ in range(3)])
    lim = js.JointLimits(qd=js.limit([-1, -1], [1, 1]), qdd=js.limit([-5, -5], [5, 5]),
                         qddd=js.limit([-50, -50], [50, 50]))
    scalers = js.Scaler(paths, js.BoundsEstimator(lim), dt=1e-3)
    law = js.constant_speed(2.0)
    axes = (js.batch_axes(scalers, "path"), None)
    four = js.scale_batch(scalers, law, 400, in_axes=axes)
    one = js.scale_batch(scalers, law, 400, in_axes=axes, mesh=js.studies.batch_mesh(jax.devices()[:1]))
    assert four.samples.u.shape[0] == 3
    assert len(four.samples.u.sharding.device_set) in (1, 4)
    # separate compilations may round differently (measured: 1 ulp in 4 of 1200 samples)
    np.testing.assert_allclose(np.asarray(four.samples.u), np.asarray(one.samples.u), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(np.asarray(four.samples.dq), np.asarray(one.samples.dq), rtol=1e-12, atol=1e-15)
""")


def _sharded(tmp_path, study_run, what):
    out = tmp_path / "sharded.npy"
    # the parent's XLA_FLAGS (the tests' flags) plus four host devices
    subprocess.run([sys.executable, "-c", SHARDED, str(out), what], check=True, timeout=1200)
    sharded = np.load(out)
    _, m = study_run
    np.testing.assert_allclose(sharded, np.stack([m.error_curve, m.viol_taud, m.traversal_time]), rtol=1e-8, atol=1e-12)


@pytest.mark.slow  # ~120 s in a subprocess with four host devices
def test_sharded_over_four_host_devices_equals_unsharded(tmp_path, study_run):
    """run_study and scale_batch on 4 host devices (a fresh process: the device count is set
    before jax starts)."""
    _sharded(tmp_path, study_run, "study")


@pytest.mark.slow
def test_simulate_batch_sharded_over_four_host_devices_equals_the_study(tmp_path, study_run):
    """The same, plus simulate_batch over the study's closed loops (one more closed-loop
    compilation: ~70 s on the CI machine)."""
    _sharded(tmp_path, study_run, "full")

"""``batch_axes``: vmap prefixes for the configuration's dataclasses, nested fields included."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxscale as js

LIM = js.JointLimits(qd=js.limit([-1.0, -1.0], [1.0, 1.0]), qdd=js.limit([-5.0, -5.0], [5.0, 5.0]),
                     qddd=js.limit([-50.0, -50.0], [50.0, 50.0]))


def test_a_dotted_field_batches_inside_the_estimator():
    """Two paths and two sets of limits, one shared look-ahead and dt: each run of the
    vmapped scale equals the run of its own scaler."""
    rng = np.random.default_rng(4)
    paths = [js.spline_path(rng.uniform(-1, 1, (4, 2))) for _ in range(2)]
    lims = [LIM, jax.tree.map(lambda x: 0.5 * x, LIM)]
    est = js.BoundsEstimator(jax.tree.map(lambda *x: jnp.stack(x), *lims), lookahead=js.Lookahead(4))
    batch = js.Scaler(js.stack_paths(paths), est, dt=1e-3)
    axes = js.batch_axes(batch, "path", "estimator.limits")
    assert axes.dt is None and axes.estimator.psi is None and axes.estimator.limits == 0
    assert axes.estimator.lookahead is None and axes.path == 0
    law = js.constant_speed(1.0)
    u = jax.jit(jax.vmap(lambda sc: js.scale(sc, law, 300).samples.u, in_axes=(axes,)))(batch)
    for i in range(2):
        one = js.Scaler(paths[i], js.BoundsEstimator(lims[i], lookahead=js.Lookahead(4)), dt=1e-3)
        np.testing.assert_allclose(u[i], jax.jit(lambda sc: js.scale(sc, law, 300).samples.u)(one), rtol=1e-12)
    with pytest.raises(ValueError, match="no field 'limits'"):
        js.batch_axes(batch, "limits")
    with pytest.raises(ValueError, match="no dataclass"):
        js.batch_axes(batch, "estimator.limits.qd")

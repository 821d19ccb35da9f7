"""Paths: autodiff derivatives against finite differences, splines, built-ins."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxscale as js

PATHS = {
    "ellipse": (js.paper.rp_ellipse, 0.3, 5.9),
    "thesis2": (js.paper.thesis_path2, 0.05, 0.95),
    "thesis3": (js.paper.thesis_path3, 0.05, 0.95),
    "spline": (lambda: js.spline_path(np.random.default_rng(0).normal(size=(7, 3))), 0.03, 0.97),
}


@pytest.mark.parametrize("name", PATHS)
def test_derivatives_match_finite_differences(name):
    make, a, b = PATHS[name]
    path = make()
    us = np.linspace(a, b, 13)
    h = 1e-4
    for u in us:
        d = path.derivatives(jnp.asarray(u))
        f = lambda x: np.asarray(path(jnp.asarray(x)))  # noqa: E731
        fd1 = (f(u + 1e-5) - f(u - 1e-5)) / 2e-5
        fd2 = (f(u + h) - 2 * f(u) + f(u - h)) / h**2
        # third derivative from centred differences of the (autodiff-checked) second derivative
        f2 = lambda x: np.asarray(path.derivatives(jnp.asarray(x)).f2)  # noqa: E731
        h3 = 1e-5
        fd3 = (f2(u + h3) - f2(u - h3)) / (2 * h3)
        np.testing.assert_allclose(d.f, f(u), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(d.f1, fd1, rtol=1e-6, atol=1e-6)
        if name == "spline" and abs(u * 6 - round(u * 6)) < 2 * h * 6:
            continue  # f''' jumps at the knots: differences across one are not a reference
        np.testing.assert_allclose(d.f2, fd2, rtol=1e-4, atol=1e-4)
        np.testing.assert_allclose(d.f3, fd3, rtol=1e-5, atol=1e-5)


def test_float32_derivatives_close_to_float64():
    path64 = js.paper.rp_ellipse()
    path32 = jax.tree.map(lambda x: jnp.asarray(x, jnp.float32), path64)
    for u in np.linspace(0.1, 6.0, 7):
        d64 = path64.derivatives(jnp.float64(u))
        d32 = path32.derivatives(jnp.float32(u))
        assert d32.f3.dtype == jnp.float32
        for x32, x64 in zip(d32[:4], d64[:4], strict=True):  # f, f1, f2, f3 (no tool pose)
            np.testing.assert_allclose(np.asarray(x32, np.float64), np.asarray(x64), rtol=1e-4, atol=1e-4)


def test_ellipse_traces_the_tool_ellipse():
    path = js.paper.rp_ellipse()
    u = jnp.linspace(0.0, 2 * np.pi, 101)
    q = jax.vmap(path)(u)
    x, y = q[:, 1] * jnp.cos(q[:, 0]), q[:, 1] * jnp.sin(q[:, 0])
    np.testing.assert_allclose(x, 0.4 * np.cos(u), atol=1e-12)
    np.testing.assert_allclose(y, 0.8 * np.sin(u), atol=1e-12)
    assert np.all(np.diff(np.asarray(q[:, 0])) > 0)  # the angle is unwrapped (continuous)


def test_spline_interpolates_and_is_c2():
    w = np.random.default_rng(1).normal(size=(6, 2))
    p = js.spline_path(w)
    for i, u in enumerate(np.linspace(0, 1, 6)):
        np.testing.assert_allclose(p(jnp.asarray(u)), w[i], atol=1e-12)
    for u in np.linspace(0, 1, 6)[1:-1]:
        lo, hi = p.derivatives(jnp.asarray(u - 1e-9)), p.derivatives(jnp.asarray(u + 1e-9))
        np.testing.assert_allclose(lo.f1, hi.f1, atol=1e-6)
        np.testing.assert_allclose(lo.f2, hi.f2, atol=1e-5)
    np.testing.assert_allclose(p.derivatives(jnp.asarray(0.0)).f2, 0.0, atol=1e-9)  # natural end


def test_spline_matches_scipy_natural_cubic_spline():
    """An independent reference: SciPy's natural cubic spline through the same knots, its
    value and first three derivatives (f‴ just inside each cell, where it is constant)."""
    from scipy.interpolate import CubicSpline

    w = np.random.default_rng(3).normal(size=(9, 3))
    ref = CubicSpline(np.linspace(0, 1, 9), w, bc_type="natural")
    p = js.spline_path(w)
    for u in np.linspace(0.01, 0.99, 23):
        d = p.derivatives(jnp.asarray(u))
        for order, got in enumerate((d.f, d.f1, d.f2, d.f3)):
            np.testing.assert_allclose(got, ref(u, order), rtol=1e-10, atol=1e-10 * 8**order)


def test_spline_of_many_waypoints_is_linear_in_their_count():
    """2·10⁵ waypoints: a dense solve would need a 320 GB matrix; the banded one stays
    linear, and its knots' second derivatives match SciPy's (a different algorithm)."""
    from scipy.interpolate import CubicSpline

    n = 200_001
    x = np.linspace(0, 1, n)
    # random knots: their second differences are O(1), so both solves see a well-conditioned
    # right-hand side (a smooth curve's would be rounding-dominated at h = 5e-6)
    w = np.random.default_rng(5).normal(size=(n, 2))
    m = np.asarray(js.spline_path(w).params["second"])
    ref = CubicSpline(x, w, bc_type="natural")(x, 2)
    np.testing.assert_allclose(m, ref, rtol=0, atol=1e-10 * np.max(np.abs(ref)))


def test_spline_gradient_in_the_waypoints_matches_finite_differences():
    w = np.random.default_rng(4).normal(size=(6, 2))

    def loss(w_):
        d = js.spline_path(w_).derivatives(jnp.asarray(0.37))
        return jnp.sum(d.f * d.f2) + jnp.sum(d.f3)

    g = np.asarray(jax.grad(loss)(jnp.asarray(w)))
    eps, fd = 1e-6, np.zeros_like(w)
    for idx in np.ndindex(*w.shape):
        e = np.zeros_like(w)
        e[idx] = eps
        fd[idx] = (float(loss(jnp.asarray(w + e))) - float(loss(jnp.asarray(w - e)))) / (2 * eps)
    np.testing.assert_allclose(g, fd, rtol=1e-6, atol=1e-6)


def test_spline_batch_vmaps():
    ws = np.random.default_rng(2).normal(size=(5, 4, 2))
    batch = js.stack_paths([js.spline_path(w) for w in ws])
    q = jax.vmap(lambda p: p(jnp.asarray(0.3)))(batch)
    for i, w in enumerate(ws):
        np.testing.assert_allclose(q[i], js.spline_path(w)(jnp.asarray(0.3)), atol=1e-12)
    # a (B, N+1, n) array gives the same batch in one solve
    direct = js.spline_path(ws)
    assert direct.u_end.shape == (5,)
    for a, b in zip(jax.tree.leaves(direct), jax.tree.leaves(batch), strict=True):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), atol=1e-12)


def test_spline_rejects_bad_waypoints():
    with pytest.raises(ValueError, match="waypoints"):
        js.spline_path(np.zeros((1, 2)))
    with pytest.raises(ValueError, match="waypoints"):
        js.spline_path(np.zeros((2, 3, 4, 2)))
    with pytest.raises(ValueError, match="waypoints"):
        js.spline_path(np.array([[0.0, np.nan], [1.0, 1.0]]))


def test_time_laws():
    law = js.paper.paper_time_law()
    t = jnp.asarray([0.25, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0])
    r = jax.vmap(law)(t)
    np.testing.assert_allclose(r.u, [0.125, 0.5, 1.5, 2.5, 3.0, 4.0, 5.5])
    np.testing.assert_allclose(r.du, [1.0, 2.0, 2.0, 1.0, 1.0, 1.5, 1.5])
    np.testing.assert_allclose(r.ddu, [4.0, 0, 0, 0, 0, 0, 0])
    # double S: reaches the distance with the right duration, derivatives consistent
    ds = js.double_s(1.0, 1.0, 5.0, 50.0)
    ts = jnp.linspace(0, 1.4, 1401)
    rs = jax.vmap(ds)(ts)
    assert float(rs.u[-1]) == pytest.approx(1.0, abs=1e-12)
    assert float(jnp.max(rs.du)) <= 1.0 + 1e-12 and float(jnp.max(rs.ddu)) <= 5.0 + 1e-12
    assert float(jnp.max(jnp.abs(rs.dddu))) == pytest.approx(50.0)
    np.testing.assert_allclose(np.gradient(np.asarray(rs.u), 1e-3)[5:-5], np.asarray(rs.du)[5:-5], atol=1e-3)
    with pytest.raises(ValueError, match="speed"):
        js.constant_speed(-1.0)
    with pytest.raises(ValueError, match="distance"):
        js.double_s(-1.0, 1, 1, 1)

"""The property suite draws feasible problems: torque limits that gravity alone would exceed
somewhere on the path are widened (``jaxscale.testing.cases.fit_gravity``)."""

import jax
import mujoco
import numpy as np

import jaxscale as js
from jaxscale.testing import cases as ps

# Seed-102 case 3620 of the Panda suite (an H100 run): gravity at rest on joint 2 is 1.25 % of
# the range beyond its drawn lower limit τ₂⁻ = −44.41 N·m for u ∈ [0.036, 0.121], and the case
# starts inside that stretch (u0 = 0.093); the scaler flagged the empty interval and τ₂ went
# 2.9 % over. Cases 1668 and 4689 of that run had such a stretch ahead: the scaler stopped
# before it (R⁺ → 0) and they never finished. Nothing a scaler can do; not a case to draw.
W = [[0.45935761175909773, 0.4527966452349562, 0.22359066661987648, -1.2935034086758805, -0.006737478203377223,
      1.9659087690704289, -0.5389021702102351],
     [0.281167403552535, 0.40392983716612885, -0.30291643450087646, -1.7013905435018088, -0.21626501670289877,
      1.7847253040746618, -1.2743018095535747],
     [-0.018634141381865366, -0.383231740608443, 0.45053499807832165, -1.3960911031528114, 0.09188472492764954,
      1.567687354461015, -0.7464418343492947],
     [0.18344838576909217, 0.2375334186810214, 0.37346522287557726, -1.247783214410044, 0.2194514607290462,
      1.258099618928799, -0.892934647777311],
     [-0.274443324486611, 0.0006504851805938516, -0.09057138552641952, -1.7369612869364255, -0.16484962700041528,
      1.4842759051353185, -0.634996910381241]]
TAU_LO = [-112.73608830103277, -44.412890748114386, -93.77219578213204, -96.5748683034476, -8.83138990671032,
          -6.028636631211789, -15.79134437025124]
TAU_HI = [116.4043073751067, 65.52949943464581, 106.45295441024672, 107.59325054098929, 8.638507499100495,
          16.07911120254453, 16.86138049665135]


def _c_gravity(w: np.ndarray, n: int = 401) -> np.ndarray:
    """g(q(u)) by MuJoCo's C mj_inverse at rest, on a finer grid than fit_gravity's."""
    m = js.mj_model("panda7")
    d = mujoco.MjData(m)
    path = js.spline_path(np.asarray(w))
    out = []
    for u in np.linspace(0.0, 1.0, n):
        d.qpos[:], d.qvel[:], d.qacc[:] = np.asarray(path(u)), 0.0, 0.0
        mujoco.mj_inverse(m, d)
        out.append(d.qfrc_inverse.copy())
    return np.array(out)


def test_infeasible_torque_limits_are_widened_past_gravity():
    jax.config.update("jax_enable_x64", True)
    w = np.asarray(W)[None]
    lo, hi = np.asarray(TAU_LO)[None], np.asarray(TAU_HI)[None]
    g = _c_gravity(W)
    assert g[:, 1].min() < lo[0, 1]  # the drawn problem is infeasible at rest
    new_lo, new_hi = ps.fit_gravity("panda7", w, ps.spline_second(w), (lo, hi))
    np.testing.assert_array_equal(new_hi, hi)  # gravity stays far from every upper limit
    np.testing.assert_array_equal(np.delete(new_lo, 1, axis=1), np.delete(lo, 1, axis=1))
    margin = ps.GRAVITY_MARGIN * 87.0  # of joint 2's nominal limit
    # gravity on the 4× finer C-API grid keeps most of the margin (measured: 0.866 of 0.87 N·m;
    # the 101-point grid misses a little of the minimum between its samples)
    assert g[:, 1].min() - new_lo[0, 1] > 0.9 * margin
    assert g[:, 1].min() - new_lo[0, 1] < margin * 1.01


def test_feasible_draws_keep_their_limits_number_for_number(monkeypatch):
    jax.config.update("jax_enable_x64", True)
    rng = np.random.default_rng(7)
    c = ps.draw("panda7", 48, rng)
    g = np.stack([_c_gravity(w, 101) for w in c["w"]])
    lo, hi = c["lims"]["tau"]
    pad = ps.GRAVITY_MARGIN * np.asarray(js.paper.panda_limits().tau.hi)
    assert np.all(g.min(axis=1) - lo >= pad * (1 - 1e-9)) and np.all(hi - g.max(axis=1) >= pad * (1 - 1e-9))
    # the plain draw (no widening): the same random numbers, and the same limits wherever
    # gravity kept its margin inside them
    monkeypatch.setattr(ps, "fit_gravity", lambda name, w, m, tau: tau)
    plain_rng = np.random.default_rng(7)
    plain = ps.draw("panda7", 48, plain_rng)
    assert rng.random() == plain_rng.random()
    p_lo, p_hi = plain["lims"]["tau"]
    kept = (g.min(axis=1) - p_lo >= pad) & (p_hi - g.max(axis=1) >= pad)
    assert kept.mean() > 0.9  # most joints keep theirs (in 48 cases of this seed: all)
    np.testing.assert_array_equal(lo[kept], p_lo[kept])
    np.testing.assert_array_equal(hi[kept], p_hi[kept])
    for k in ("qd", "qdd", "qddd", "taud"):
        np.testing.assert_array_equal(c["lims"][k][0], plain["lims"][k][0])

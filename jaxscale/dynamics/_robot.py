"""Robot models: MJCF → inverse dynamics (§3); the torque and torque-rate rows built on it are
in :mod:`jaxscale.bounds` (``_torque``, ``_torque_rate``).

Inverse dynamics ID(q, q̇, q̈) = Ĥ(q) q̈ + Ĉ(q, q̇) q̇ + ĝ(q) + v̂(q̇) is MuJoCo's
``qfrc_inverse`` with contacts and constraints off (rigid body, gravity, armature, joint
damping = viscous friction V₁, joint springs) plus an explicit smooth Coulomb term
V₂·tanh(q̇/ε). Three implementations of the same function (``load_robot(dynamics=...)``):
``"rnea_unrolled"``, a recursive Newton–Euler pass over the MJCF's tree written as fused
element-wise arithmetic (:mod:`jaxscale.dynamics._rnea`), ``"rnea_compact"``, the same pass as
array operations over the bodies (a smaller program: faster to compile), and ``"mjx"``,
``mjx.inverse``; ``"rnea"`` (the default) is the first for arms of up to 4 dof and the second
above (:func:`rnea_form`). All are checked against MuJoCo's C ``mj_inverse``. MuJoCo's
``frictionloss`` (V₂ in the MJCF) is read and zeroed: through the constraint solver it would
make τ jump by 2V₂ at every velocity reversal, so τ̇ would be unbounded there and gradients
undefined. ε is stated per robot (default 0.05 rad/s or m/s).

The torque rate τ̇ is one ``jax.jvp`` of ID along (q̇, q̈, q⃛) — no finite differences, no
hand-written extended Newton–Euler. The robot is a pytree: its MJX model's arrays (masses,
inertias, damping) and the Coulomb coefficients are leaves, so perturbed models batch with
``vmap`` without recompiling.
"""

from __future__ import annotations

import dataclasses
import pathlib

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from .._util.quiet import dependency_notices
from . import _rnea
from ._model import ModelInfo, compile_model

with dependency_notices():  # mujoco-mjx reports its optional Warp backend missing
    from mujoco import mjx

Array = jax.Array

@dataclasses.dataclass(frozen=True)
class Measurement:
    """Controller mode: measured q, q̇, estimated q̈ and the controller's gains (docs/theory/formulation.md §3).

    ``feedforward=False``: the inverse-dynamics controller (20), whose model terms are
    evaluated at the measured state. ``True``: the feedforward controller with position and
    velocity feedback (FCPV), whose model terms are evaluated on the reference.
    ``tau_prev``: the torque commanded one period earlier. When given (and the scaler is
    predictive), the torque-rate limit becomes the discrete row
    τ̇⁻ ≤ (τ_k − τ_{k−1})/T ≤ τ̇⁺ with τ_k = a1·(ü_k + T·u⃛) + a2 at the predicted state, which
    is what a rate-limited actuator sees; otherwise the continuous form (31) is used.
    """

    q: Array
    dq: Array
    ddq: Array
    kp: Array
    kv: Array
    feedforward: bool = False
    tau_prev: Array | None = None


jax.tree_util.register_dataclass(
    Measurement, data_fields=["q", "dq", "ddq", "kp", "kv", "tau_prev"], meta_fields=["feedforward"]
)


_RNEA = {"rnea_unrolled": _rnea.inverse, "rnea_compact": _rnea.inverse_compact}
DYNAMICS = ("rnea", *_RNEA, "mjx")
"""The values of ``load_robot(..., dynamics=)``."""
UNROLLED_MAX_DOF = 4
"""The largest arm for which ``dynamics="rnea"`` is the unrolled pass (:func:`rnea_form`)."""


def rnea_form(n_dof: int) -> str:
    """The form ``dynamics="rnea"`` takes: ``"rnea_unrolled"`` up to :data:`UNROLLED_MAX_DOF`
    dof, ``"rnea_compact"`` above.

    The unrolled pass is one fused kernel of scalar arithmetic. Under XLA:CPU's fusion
    emitters (XLA's default; the only choice from jaxlib 0.11 on) that kernel re-evaluates
    shared sub-expressions, at a cost that grows exponentially with the chain: torque +
    torque rate, unbatched, the 7-dof arm takes ~100x longer unrolled than compact
    (``benchmarks/results/rnea_forms_cpu_emitters_*.json``, from ``benchmarks/dynamics.py`` on
    arms cut after 3 to 7 joints; a whole 7-dof ``compile_step`` on jaxlib 0.11.2: 33 ms
    against 0.6 ms). With the emitters off (jaxlib < 0.11 and
    ``--xla_cpu_use_fusion_emitters=false``) the unrolled pass runs a 7-dof step without
    look-ahead ~20 % faster, but it compiles several times slower and in several times the
    memory, and a step with look-ahead runs slower (``jaxscale scale`` on a 7-dof spline with
    look-ahead, 2 cores: 335 s and 9.7 GB unrolled, 110 s and 2.6 GB compact). Up to 4 dof the
    unrolled pass is as fast or faster either way.

    Args:
      n_dof: the robot's number of degrees of freedom.
    Returns:
      ``"rnea_unrolled"`` or ``"rnea_compact"``.
    """
    return "rnea_unrolled" if n_dof <= UNROLLED_MAX_DOF else "rnea_compact"


@dataclasses.dataclass(frozen=True)
class Robot:
    """A fixed-base robot for the bounds estimator (a pytree)."""

    model: mjx.Model
    coulomb: Array  # V₂ per dof
    eps: Array  # smoothing velocity of the Coulomb term
    n_dof: int
    tool_site: int = -1  # id of the MJCF site named "tool" (−1: none)
    dynamics: str = "mjx"  # "rnea_unrolled" or "rnea_compact" (with ``tree``), or "mjx"
    tree: _rnea.Tree | None = None
    info: ModelInfo | None = None  # joint names and the limits the model states (model_limits)
    # δ ≥ 0: where |q̇| ≲ δ the torque rows take the Coulomb friction as any value in [−V₂, V₂]
    # (jaxscale.bounds.friction_band); 0: the model's V₂·tanh(q̇/ε) exactly
    friction_band: float = 0.0

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The path's joints as the model names them (``joint k`` where it names none)."""
        names = self.info.joints if self.info is not None else ("",) * self.n_dof
        return tuple(n or f"joint {k}" for k, n in enumerate(names))

    def inverse_dynamics(self, q, dq, ddq) -> Array:
        """ID(q, q̇, q̈): generalised forces, smooth Coulomb friction included."""
        if self.dynamics in _RNEA:
            tau = _RNEA[self.dynamics](self.model, self.tree, q, dq, ddq)
        else:
            d = mjx.make_data(self.model)
            d = d.replace(qpos=q, qvel=dq, qacc=ddq)
            tau = mjx.inverse(self.model, d).qfrc_inverse
        return tau + self.coulomb * jnp.tanh(dq / self.eps)

    def joint_range(self) -> tuple[Array, Array]:
        """(lo, hi) of each joint's position (±inf where the MJCF gives no range)."""
        m = self.model
        lim = jnp.asarray(m.jnt_limited, bool)
        rng = jnp.asarray(m.jnt_range)
        return jnp.where(lim, rng[:, 0], -jnp.inf), jnp.where(lim, rng[:, 1], jnp.inf)

    def forward_dynamics(self, q, dq, tau) -> Array:
        """q̈ = FD(q, q̇, τ), the inverse of :meth:`inverse_dynamics`: ``"rnea"`` solves
        M(q)q̈ = τ − ID(q, q̇, 0) with M = ∂ID/∂q̈ (forward-mode, Cholesky); ``"mjx"`` is
        ``mjx.forward``. Unbatched (q of shape (nv,))."""
        if self.dynamics in _RNEA:
            zero = jnp.zeros_like(dq)
            bias = self.inverse_dynamics(q, dq, zero)
            M = jax.jacfwd(lambda a: _RNEA[self.dynamics](self.model, self.tree, q, zero, a))(zero)
            return jax.scipy.linalg.cho_solve(jax.scipy.linalg.cho_factor(M), tau - bias)
        d = mjx.make_data(self.model)
        d = d.replace(qpos=q, qvel=dq, qfrc_applied=tau - self.coulomb * jnp.tanh(dq / self.eps))
        return mjx.forward(self.model, d).qacc

    def tool_position(self, q) -> Array:
        """World position of the site named "tool" (forward kinematics by ``mjx.kinematics``)."""
        if self.tool_site < 0:
            raise ValueError("robot: the MJCF has no site named 'tool'")
        d = mjx.kinematics(self.model, mjx.make_data(self.model).replace(qpos=q))
        return d.site_xpos[self.tool_site]

    def torque_rate(self, q, dq, ddq, dddq) -> tuple[Array, Array]:
        """(τ, τ̇) with τ̇ = d/dt ID along (q̇, q̈, q⃛), by one ``jax.jvp``."""
        return jax.jvp(self.inverse_dynamics, (q, dq, ddq), (dq, ddq, dddq))

    def mass_times(self, q, x) -> Array:
        """M(q)·x: the joint-space inertia times x (ID is affine in q̈; one linearised pass)."""
        zero = jnp.zeros_like(q)
        return jax.jvp(lambda a: self.inverse_dynamics(q, zero, a), (zero,), (x,))[1]


jax.tree_util.register_dataclass(
    Robot, data_fields=["model", "coulomb", "eps"],
    meta_fields=["n_dof", "tool_site", "dynamics", "tree", "info", "friction_band"]
)


def perturb_robot(robot: Robot, *, mass=1.0, inertia=1.0, damping=1.0, coulomb=1.0) -> Robot:
    """A copy of ``robot`` with scaled parameters (model error, Monte-Carlo studies).

    mass, inertia: factors on each body's mass and principal inertias (scalars or one per
    body, world body included); damping, coulomb: factors on V₁, V₂ (scalars or one per dof).
    Traced values are fine: perturbed models batch with ``vmap`` without recompiling.
    """
    m = robot.model
    model = m.replace(
        body_mass=m.body_mass * jnp.asarray(mass),
        body_inertia=m.body_inertia * jnp.reshape(jnp.asarray(inertia), (-1, 1)),
        dof_damping=m.dof_damping * jnp.asarray(damping),
    )
    return dataclasses.replace(robot, model=model, coulomb=robot.coulomb * jnp.asarray(coulomb))


def _prepare(m: mujoco.MjModel) -> mujoco.MjModel:
    """Zero frictionloss (applied smoothly instead); disable contacts, constraints, Euler damping."""
    m.dof_frictionloss[:] = 0.0
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT) | int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_EULERDAMP)
    return m


def load_robot(mjcf: str | pathlib.Path, *, joints=None, hold=None, eps: float = 0.05,
               dynamics: str = "rnea", friction_band: float = 0.3) -> Robot:
    """Load a fixed-base robot from an MJCF or URDF file, a built-in name ("rp") or an XML string.

    The model may be a scene that includes the robot, and its mesh files may be missing where
    no body takes its inertia from them (:mod:`jaxscale.dynamics._model`). Contacts and
    constraints are disabled in the MJX model (pure inverse dynamics); ``frictionloss``
    (URDF ``friction``) becomes the smooth Coulomb term V₂·tanh(q̇/ε).

    Args:
      mjcf: the model: a file (MJCF or URDF), a built-in name or an MJCF string.
      joints: names of the joints on the path, in the model's order (default: all). The others
        (a gripper's fingers, say) are held fixed; their bodies' mass still counts.
      hold: {joint name: position} for joints not on the path (default: the model's
        reference position).
      eps: the smoothing velocity ε of the Coulomb term (> 0).
      dynamics: the same function in one of three implementations:

        - ``"rnea"`` (default): the recursive Newton–Euler pass of
          :mod:`jaxscale.dynamics._rnea`, unrolled for arms of up to 4 dof, compact above
          (:func:`rnea_form`);
        - ``"rnea_unrolled"`` or ``"rnea_compact"``: that pass in the form named (scalar
          arithmetic unrolled body by body; array operations over the bodies, which compiles
          several times faster for arms of many bodies);
        - ``"mjx"``: ``mjx.inverse``.
      friction_band: δ ≥ 0 (rad/s or m/s): the torque rows hold for any Coulomb friction in
        [V₂·tanh((q̇ − δ)/ε), V₂·tanh((q̇ + δ)/ε)], which is [−V₂, V₂] where |q̇| ≲ δ − 2ε and
        the model's term where |q̇| ≳ δ + 2ε (:func:`jaxscale.bounds.friction_band`,
        docs/theory/dynamics.md#friction). 0: the model's V₂·tanh(q̇/ε) exactly.
    Returns:
      the :class:`Robot`; its ``dynamics`` names the implementation taken (never ``"rnea"``),
      its ``joint_names`` the path's joints, its ``info`` what the model says of its limits
      (:func:`jaxscale.model_limits`).
    """
    if dynamics not in DYNAMICS:
        raise ValueError(f"dynamics: must be one of {', '.join(map(repr, DYNAMICS))}, got {dynamics!r}")
    if not eps > 0:
        raise ValueError(f"eps: must be > 0, got {eps}")
    if not (isinstance(friction_band, (int, float)) and 0 <= friction_band < float("inf")):
        raise ValueError(f"friction_band: expected a finite number >= 0 (a velocity), got {friction_band!r}")
    m, info = compile_model(mjcf, joints=joints, hold=hold)
    coulomb = np.array(m.dof_frictionloss)
    tool = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "tool")
    m = _prepare(m)
    why = _rnea.unsupported(m)
    if dynamics != "mjx" and why:
        raise ValueError(f"robot: {why}, which dynamics={dynamics!r} does not model; use dynamics='mjx'")
    tree = _rnea.tree_of(m)
    if dynamics == "rnea":
        dynamics = rnea_form(int(m.nv))
    model = mjx.put_model(m, impl="jax")
    return Robot(model, jnp.asarray(coulomb), jnp.asarray(eps), int(m.nv), int(tool), dynamics, tree, info,
                 float(friction_band))


def mj_model(robot_src: str | pathlib.Path, *, joints=None, hold=None) -> mujoco.MjModel:
    """The C-API model matching :func:`load_robot` (frictionloss zeroed, same flags).

    Args:
      robot_src: as for :func:`load_robot`.
      joints: as for :func:`load_robot`.
      hold: as for :func:`load_robot`.
    Returns:
      the ``mujoco.MjModel`` whose ``mj_inverse`` the inverse dynamics reproduce.
    """
    return _prepare(compile_model(robot_src, joints=joints, hold=hold)[0])

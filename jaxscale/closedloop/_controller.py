"""Controller block: inverse-dynamics controller (20) and feedforward controller (FCPV).

Both use an *estimated* robot model (:class:`~jaxscale.Robot`), which may differ from the
plant's. With e = q_d − q (the stable sign, docs/theory/formulation.md §3):

- IDC (20):  τ = ÎD(q, q̇, q̈_d) + K_p e + K_v ė   (model terms at the measured state);
- FCPV:      τ = ÎD(q_d, q̇_d, q̈_d) + K_p e + K_v ė (model terms on the reference).

:meth:`Controller.measurement` gives the bounds estimator the same law, so the torque rows
(21)–(31) describe exactly the torque this controller will command.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from ..dynamics import Measurement, Robot

Array = jax.Array


@dataclasses.dataclass(frozen=True)
class Controller:
    """Joint-space controller (a pytree; ``feedforward`` is static).

    Attributes:
      model: the controller's (estimated) robot model.
      kp, kv: gains per joint (torque per unit position / velocity error).
      feedforward: False for the IDC (20), True for FCPV.
    """

    model: Robot
    kp: Array
    kv: Array
    feedforward: bool = False

    def torque(self, q_d, dq_d, ddq_d, q, dq) -> Array:
        """Commanded generalised force for the set-point (q_d, q̇_d, q̈_d) at the measured (q, q̇)."""
        fb = self.kp * (q_d - q) + self.kv * (dq_d - dq)
        if self.feedforward:
            return self.model.inverse_dynamics(q_d, dq_d, ddq_d) + fb
        return self.model.inverse_dynamics(q, dq, ddq_d) + fb

    def measurement(self, q, dq, ddq, tau_prev=None) -> Measurement:
        """Controller-mode input of the bounds estimator: measured q, q̇, estimated q̈, gains
        (and the previous command, for the discrete torque-rate row)."""
        return Measurement(q, dq, ddq, jnp.asarray(self.kp), jnp.asarray(self.kv), self.feedforward, tau_prev)


jax.tree_util.register_dataclass(Controller, data_fields=["model", "kp", "kv"], meta_fields=["feedforward"])

"""The configuration the estimator's stages read."""

from typing import Any

# The scaler's configuration (:class:`jaxscale.Scaler`): the path, the control period and
# the estimator's fields (limits, ψ, robot, margins, look-ahead, velocity curve). A type
# alias, so that this package does not import the scaler built on it.
Config = Any

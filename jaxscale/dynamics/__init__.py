"""Robot dynamics: MJCF and URDF models as found (``_model``), inverse dynamics (recursive
Newton–Euler or MJX), perturbed models; the built-in models live in ``models/``."""

from ._model import BUILTIN_MODELS, ModelInfo, compile_model, model_path
from ._robot import (
    DYNAMICS,
    UNROLLED_MAX_DOF,
    Measurement,
    Robot,
    load_robot,
    mj_model,
    perturb_robot,
    rnea_form,
)

__all__ = [
    "BUILTIN_MODELS",
    "DYNAMICS",
    "UNROLLED_MAX_DOF",
    "Measurement",
    "ModelInfo",
    "Robot",
    "compile_model",
    "load_robot",
    "mj_model",
    "model_path",
    "perturb_robot",
    "rnea_form",
]

"""Studies over many runs: Monte-Carlo robustness studies, gradient tuning with optax, ψ
adapted over repeated executions, and batches sharded over devices."""

from ._adaptation import CycleCheck, PsiAdaptation, adapt_psi, check_cycle, is_clean
from ._montecarlo import Draws, Study, draw, load_study, run_sample, run_study, sample_closed_loop, write_study
from ._sharding import batch_axes, batch_mesh, replicate, scale_batch, shard_batch, sharded_vmap, simulate_batch
from ._tuning import (
    Weights,
    apply_params,
    initial_params,
    objective,
    objective_value_and_grad,
    tune,
    value_and_grad_fwd,
)

__all__ = [
    "CycleCheck",
    "Draws",
    "PsiAdaptation",
    "Study",
    "Weights",
    "adapt_psi",
    "apply_params",
    "batch_axes",
    "batch_mesh",
    "check_cycle",
    "draw",
    "initial_params",
    "is_clean",
    "load_study",
    "objective",
    "objective_value_and_grad",
    "replicate",
    "run_sample",
    "run_study",
    "sample_closed_loop",
    "scale_batch",
    "shard_batch",
    "sharded_vmap",
    "simulate_batch",
    "tune",
    "value_and_grad_fwd",
    "write_study",
]

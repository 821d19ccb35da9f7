"""Monte-Carlo robustness studies of the closed loop (studies on top of Fig. 2's blocks).

A :class:`Study` describes distributions — plant masses and inertias, the model's viscous
and Coulomb friction, velocity noise, the ellipse's axes, a scale on the torque limits —
around one of the paper's scenarios. :func:`run_study` draws N samples from a seed, runs
``simulate(..., record=False)`` under ``vmap`` in chunks (memory bounded whatever N is),
with the batch axis of each chunk sharded over all visible devices, and returns per-sample
metrics. :func:`write_study` saves them (npz + Markdown summary + histograms).
"""

from __future__ import annotations

import dataclasses
import pathlib
import sys
import time
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .._util.memory import compiled_bytes, device_memory, fits, physical_memory, read_json, too_large
from .._util.progress import bar
from ..bounds import Limit
from ..closedloop import ClosedLoop, Metrics, Sensor, simulate
from ..dynamics import perturb_robot
from ..paper import CUTOFF_HZ, LOOKAHEAD_POINTS, paper_scenario, rp_ellipse
from ..scaler import with_estimator
from ._sharding import batch_mesh, shard_batch

Range = tuple[float, float]


@dataclasses.dataclass(frozen=True)
class Study:
    """Distributions of a study (uniform on each range; all factors multiply nominal values).

    Attributes:
      mass, inertia: each plant body's mass / inertia × U(1 − r, 1 + r), bodies independent.
      viscous, coulomb: the controller model's V₁, V₂ × U(lo, hi) (the paper's uncertain model:
        viscous 0, Coulomb 0.5).
      noise_std: velocity-noise standard deviation ~ U(lo, hi).
      axes: ellipse semi-axes (0.4, 0.8) × U(lo, hi) (one factor per axis).
      tau_scale: torque limits × U(lo, hi).
      lookahead_points: the scaler's velocity look-ahead (the paper scenario's 16; 0 turns it
        off, which also shortens compilation several-fold).
    """

    n_samples: int = 1000
    seed: int = 0
    mass: float = 0.2
    inertia: float = 0.2
    viscous: Range = (0.0, 0.0)
    coulomb: Range = (0.5, 0.5)
    noise_std: Range = (0.0, 0.0)
    axes: Range = (1.0, 1.0)
    tau_scale: Range = (1.0, 1.0)
    n_steps: int = 6000
    chunk_size: int = 256
    lookahead_points: int = LOOKAHEAD_POINTS

    def __post_init__(self):
        for name in ("n_samples", "seed", "n_steps", "chunk_size", "lookahead_points"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
                raise ValueError(f"{name}: expected an integer, got {v!r}")
        for name, least in (("n_samples", 1), ("n_steps", 1), ("chunk_size", 1), ("lookahead_points", 0)):
            if getattr(self, name) < least:
                raise ValueError(f"{name}: must be >= {least}, got {getattr(self, name)}")
        for name in ("mass", "inertia"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating)) or not 0 <= v < 1:
                raise ValueError(f"{name}: a perturbation range in [0, 1), got {v!r}")
        for name in ("viscous", "coulomb", "noise_std", "axes", "tau_scale"):
            v = getattr(self, name)
            ok = isinstance(v, (tuple, list)) and len(v) == 2 and all(
                isinstance(x, (int, float, np.number)) and not isinstance(x, bool) for x in v)
            if not ok or not (np.isfinite(v[0]) and np.isfinite(v[1]) and v[0] <= v[1]):
                raise ValueError(f"{name}: need [lo, hi], finite numbers with lo <= hi, got {v!r}")
            object.__setattr__(self, name, (v[0], v[1]))


class Draws(NamedTuple):
    """One row per sample."""

    mass: jax.Array  # (N, n_body)
    inertia: jax.Array  # (N, n_body)
    viscous: jax.Array  # (N,)
    coulomb: jax.Array
    noise_std: jax.Array
    axes: jax.Array  # (N, 2)
    tau_scale: jax.Array
    key: jax.Array  # (N, 2) noise keys


def draw(study: Study, n_body: int) -> Draws:
    """All samples' parameters from ``study.seed`` (independent of chunking and devices)."""
    k = jax.random.split(jax.random.PRNGKey(study.seed), 8)
    n = study.n_samples
    u = lambda key, shape, lo, hi: jax.random.uniform(key, shape, minval=lo, maxval=hi)  # noqa: E731
    return Draws(
        mass=u(k[0], (n, n_body), 1 - study.mass, 1 + study.mass),
        inertia=u(k[1], (n, n_body), 1 - study.inertia, 1 + study.inertia),
        viscous=u(k[2], (n,), *study.viscous),
        coulomb=u(k[3], (n,), *study.coulomb),
        noise_std=u(k[4], (n,), *study.noise_std),
        axes=u(k[5], (n, 2), *study.axes),
        tau_scale=u(k[6], (n,), *study.tau_scale),
        key=jax.random.split(k[7], n),
    )


def sample_closed_loop(base: ClosedLoop, d: Draws) -> ClosedLoop:
    """The closed loop of one sample (``d`` holds one row of each field)."""
    true = base.plant.robot
    plant_robot = perturb_robot(true, mass=d.mass, inertia=d.inertia)
    model = perturb_robot(true, damping=d.viscous, coulomb=d.coulomb)
    path = rp_ellipse(0.4 * d.axes[0], 0.8 * d.axes[1])
    lim = base.scaler.estimator.limits
    tau = Limit(lim.tau.lo * d.tau_scale, lim.tau.hi * d.tau_scale)
    limits = lim._replace(tau=tau)
    scaler = dataclasses.replace(with_estimator(base.scaler, limits=limits, robot=model), path=path)
    controller = dataclasses.replace(base.controller, model=model)
    plant = dataclasses.replace(base.plant, robot=plant_robot, tau=tau)
    sensor = Sensor(d.noise_std, jnp.where(d.noise_std > 0, CUTOFF_HZ, jnp.inf))
    return dataclasses.replace(base, scaler=scaler, controller=controller, plant=plant, sensor=sensor)


def _base(study: Study) -> tuple[ClosedLoop, object]:
    cl, law, _ = paper_scenario("full", lookahead_points=study.lookahead_points)
    return cl, law


def run_sample(study: Study, d: Draws) -> Metrics:
    """Metrics of one sample (what :func:`run_study` vmaps)."""
    base, law = _base(study)
    return simulate(sample_closed_loop(base, d), law, study.n_steps, d.key, record=False)


def sample_bytes(n_body: int) -> int:
    """An upper estimate of the host bytes one sample of a study keeps: its draws (two
    per-body factors, six scalars, a key) and metrics (:class:`~jaxscale.closedloop.Metrics`),
    each as a float64, three times (the draws, a chunk's copy, the joined results)."""
    return 3 * 8 * (2 * n_body + 8 + len(Metrics._fields))


def check_chunk(compiled, chunk: int) -> None:
    """Raise ``ValueError`` naming ``chunk_size`` where the compiled chunk would need more than
    half of its device's memory (XLA's memory analysis of the program, before it runs)."""
    need = compiled_bytes(compiled)
    have = device_memory(jax.devices()[0])
    if need is not None and not fits(need, have):
        raise ValueError(too_large("chunk_size", f"a chunk of {chunk} samples (XLA's estimate of the compiled "
                                   "closed loop, per device)", need, have) + "; lower chunk_size")


def run_study(study: Study, progress: Callable[[str], None] | None = None, shard: bool = True) -> tuple[Draws, Metrics]:
    """Run every sample of ``study``; returns (draws, per-sample metrics), numpy arrays.

    Before anything is drawn, the samples' draws and metrics are checked against this
    machine's memory (:func:`sample_bytes`), and the compiled chunk against its device's
    (:func:`check_chunk`); either raises ``ValueError`` naming the key.
    Chunks of ``chunk_size`` samples (at most ``n_samples``, rounded up to a multiple of the device count) are
    vmapped; with ``shard`` each chunk's batch axis is split over all visible devices
    (``jax.sharding.NamedSharding`` on a one-axis mesh). The last chunk is padded by
    repeating its final sample and the padding dropped.
    """
    base, _ = _base(study)
    n_body = int(base.plant.robot.model.nbody)
    need, have = study.n_samples * sample_bytes(n_body), physical_memory()
    if not fits(need, have):
        raise ValueError(too_large("n_samples", f"{study.n_samples} samples' draws and metrics", need, have))
    draws = draw(study, n_body)
    n_dev = len(jax.devices()) if shard else 1
    chunk = -(-min(study.chunk_size, study.n_samples) // n_dev) * n_dev
    fn = jax.jit(jax.vmap(lambda d: run_sample(study, d)))
    mesh = batch_mesh() if shard else None
    out, t0, compiled = [], time.perf_counter(), None
    for start in range(0, study.n_samples, chunk):
        idx = np.minimum(np.arange(start, start + chunk), study.n_samples - 1)
        part = jax.tree.map(lambda x: x[idx], draws)
        if mesh is not None:
            part, _ = shard_batch(part, mesh)
        if compiled is None:  # every chunk has the first one's shapes and shardings
            compiled = fn.lower(part).compile()
            check_chunk(compiled, chunk)
        m = jax.tree.map(np.asarray, compiled(part))
        keep = min(chunk, study.n_samples - start)
        out.append(jax.tree.map(lambda x: x[:keep], m))
        if progress is not None:
            done = start + keep
            rate = done / (time.perf_counter() - t0)
            progress(f"  {bar(done, study.n_samples)} samples ({rate:.1f} samples/s, compile included)")
    metrics = jax.tree.map(lambda *xs: np.concatenate(xs), *out)
    return jax.tree.map(np.asarray, draws), metrics


_COLUMNS = ("error_curve", "error_point", "viol_qd", "viol_qdd", "viol_qddd", "viol_tau", "viol_taud",
            "delay", "clipped")


def summary_lines(study: Study, metrics: Metrics, seconds: float | None = None) -> list[str]:
    """A Markdown summary: percentiles of each metric, counts of violations and failures."""
    n = study.n_samples
    lines = [
        f"# Monte-Carlo study: {n} samples, seed {study.seed}",
        "",
        f"Distributions: plant mass ×U({1 - study.mass:g}, {1 + study.mass:g}), inertia "
        f"×U({1 - study.inertia:g}, {1 + study.inertia:g}) per body; model viscous ×U{study.viscous}, "
        f"Coulomb ×U{study.coulomb}; velocity noise U{study.noise_std}; ellipse axes ×U{study.axes}; "
        f"torque limits ×U{study.tau_scale}; {study.n_steps} steps of 1 ms; "
        f"look-ahead {study.lookahead_points} points.",
        "",
        "| metric | p50 | p90 | p99 | max |",
        "|---|---|---|---|---|",
    ]
    for k in _COLUMNS:
        x = np.asarray(getattr(metrics, k), float)
        x = x[np.isfinite(x)]
        if x.size == 0:  # e.g. no sample finished: delay is inf everywhere
            lines.append(f"| {k} | — | — | — | — |")
            continue
        p = np.percentile(x, [50, 90, 99, 100])
        lines.append(f"| {k} | " + " | ".join(f"{v:.3g}" for v in p) + " |")
    clipped = np.asarray(metrics.clipped) > 0
    lines += [
        "",
        f"- samples whose applied torque was clipped: {int(clipped.sum())} of {n} ({100 * clipped.mean():.2f} %)",
        f"- samples with τ over its limit by > 1e-3 of the range: {int((metrics.viol_tau > 1e-3).sum())}",
        f"- samples with τ̇ over its limit by > 1e-3 of the range: {int((metrics.viol_taud > 1e-3).sum())}",
        f"- samples that never reached the path end: {int(np.isinf(metrics.traversal_time).sum())}",
        f"- samples with an empty bound interval somewhere: {int(np.asarray(metrics.any_empty).sum())}",
        f"- samples with NaN: {int(np.asarray(metrics.any_nan).sum())}",
    ]
    if seconds is not None:
        lines.append(f"- wall time {seconds:.1f} s ({n / seconds:.1f} samples/s, compile included)")
    return lines


def write_study(study: Study, draws: Draws, metrics: Metrics, out: str | pathlib.Path,
                seconds: float | None = None) -> pathlib.Path:
    """Save ``metrics.npz`` (draws and metrics), ``report.md`` and ``histograms.png``."""
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    arrays = {f"draw_{k}": np.asarray(v) for k, v in draws._asdict().items()}
    arrays |= {k: np.asarray(v) for k, v in metrics._asdict().items()}
    np.savez(out / "metrics.npz", **arrays)
    lines = summary_lines(study, metrics, seconds) + ["", "![histograms](histograms.png)", ""]
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(1, 3, figsize=(14, 4))
        ax[0].hist(np.asarray(metrics.error_curve) * 1e3, bins=50)
        ax[0].set_xlabel("max path error [mm]")
        ax[1].hist(np.asarray(metrics.viol_taud), bins=50)
        ax[1].set_xlabel("max τ̇ violation (fraction of range)")
        ax[2].scatter(np.asarray(draws.mass).mean(1), np.asarray(metrics.error_curve) * 1e3, s=3)
        ax[2].set_xlabel("mean plant mass factor")
        ax[2].set_ylabel("max path error [mm]")
        fig.tight_layout()
        fig.savefig(out / "histograms.png", dpi=100)
        plt.close(fig)
    except ImportError:  # plotting is an extra
        lines[-2] = "(matplotlib not installed: no histograms)"
    (out / "report.md").write_text("\n".join(lines))
    return out / "report.md"


def load_study(path: str | pathlib.Path) -> Study:
    """A :class:`Study` from a JSON file of its fields; raises ``ValueError`` naming the file's
    key for an unknown key or a value of the wrong type, and for a file that cannot be read,
    is nested too deeply, or is too large to parse on this machine."""
    try:
        spec = read_json(path, "study")
    except ValueError as err:
        msg = str(err)
        raise ValueError(msg if msg.startswith("study:") else f"study: {msg}") from err
    if not isinstance(spec, dict):
        raise ValueError(f"study: expected an object of the study's fields, got {type(spec).__name__}")
    fields = {f.name for f in dataclasses.fields(Study)}
    unknown = sorted(set(spec) - fields)
    if unknown:
        raise ValueError(f"study: unknown keys {unknown}; known: {sorted(fields)}")
    return Study(**spec)


def main(path: str, out: str) -> int:
    study = load_study(path)
    t0 = time.perf_counter()
    draws, metrics = run_study(study, progress=lambda m: print(m, file=sys.stderr, flush=True))
    report = write_study(study, draws, metrics, out, time.perf_counter() - t0)
    print(f"report written to {report}")
    return 0

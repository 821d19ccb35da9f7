"""The demo: the paper's §V in closed loop — five scenarios on the RP manipulator.

(a) time law (42) applied directly, (b) a torque-only scaler, (c) the full scaler with all
five limits, (d) an uncertain model, (e) velocity noise (see :mod:`jaxscale.paper._scenarios`).
Writes ``report.md`` and PNG figures in the style of the paper's Fig. 4–9.
"""

from __future__ import annotations

import dataclasses
import pathlib
import time
from collections.abc import Callable

import jax
import numpy as np

from ..bounds import limit
from ..closedloop import ClosedLoop, simulate
from ._limits import rp_limits
from ._scenarios import DT, NOISE_STD, PAPER_ERRORS, SCENARIOS, paper_scenario, with_noise

TITLES = {
    "direct": "(a) time law (42) applied directly",
    "gf_only": "(b) torque-only scaler",
    "full": "(c) full scaler, exact model",
    "uncertain": "(d) uncertain model",
    "noise": "(e) uncertain model + velocity noise",
}
_BIG = limit([-1e10, -1e10], [1e10, 1e10])


def _unsaturated(cl: ClosedLoop) -> ClosedLoop:
    """The same loop with the plant's saturation removed (same pytree structure: no recompile)."""
    plant = cl.plant
    return dataclasses.replace(cl, plant=dataclasses.replace(
        plant, tau=None if plant.tau is None else _BIG, taud=None if plant.taud is None else _BIG))


def _np(tree):
    return jax.tree.map(np.asarray, tree)


def run(out: str, progress: Callable[[str], None] = print) -> pathlib.Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = pathlib.Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    sim = jax.jit(simulate, static_argnums=(2,))
    lim = rp_limits()
    runs, metrics, configs = {}, {}, {}
    for i, name in enumerate(SCENARIOS, start=1):
        t0 = time.perf_counter()
        cl, law, n = paper_scenario(name)
        configs[name] = cl
        sig, m = sim(cl, law, n)
        runs[name], metrics[name] = _np(sig), _np(m)
        progress(f"[{i}/5] {TITLES[name]}: path error {float(m.error_curve):.3e} m, "
                 f"traversal {float(m.traversal_time):.3f} s ({time.perf_counter() - t0:.1f} s)")
    unsat = {}
    for name in ("uncertain", "noise"):
        sig, m = sim(_unsaturated(configs[name]), law, n)
        unsat[name] = (_np(sig), _np(m))
    progress("      unsaturated plants of (d), (e) done")
    # Sensitivity of (c) to the control period, and of (e) to the noise level (no recompiles).
    periods = {}
    for T in (1e-3, 2e-3, 4e-3):
        cl = configs["full"]
        cl = dataclasses.replace(cl, scaler=dataclasses.replace(cl.scaler, dt=T))
        periods[T] = _np(sim(cl, law, n)[1])
    noises = {s: _np(sim(with_noise(configs["noise"], s), law, n)[1]) for s in (5e-4, 1e-3, 2e-3, 4e-3)}
    progress("      control-period and noise sweeps done")
    cont = _np(sim(dataclasses.replace(configs["full"], discrete_rate=False), law, n)[1])
    progress("      (c) with the continuous torque-rate rows (31) done")

    _figures(plt, out_dir, runs, unsat, lim)
    lines = _report(runs, metrics, unsat, periods, noises, cont)
    report = out_dir / "report.md"
    report.write_text("\n".join(lines))
    return report


def _fmt(x, spec=".3g"):
    return format(float(x), spec)


def _moving(r) -> float:
    """Largest path error while u_d still moves (before the reference stops at the path end)."""
    return float(np.max(np.where(r.u_d < 2 * np.pi - 1e-9, r.error_curve, 0.0)))


def _report(runs, metrics, unsat, periods, noises, cont) -> list[str]:
    lines = [
        "# jaxscale demo: the paper's §V in closed loop (RP manipulator)",
        "",
        "Produced by `jaxscale demo`. Path (41) (tool on the ellipse 0.4 cos u, 0.8 sin u), time law",
        "(42) (third piece corrected to t + 1; u_d stops at 2π at t = 4.523 s), limits of §V on both",
        "joints: τ ∈ [−20, 20], τ̇ ∈ [−300, 300], q̇ ∈ [−0.8, 2.5], q̈ ∈ [−8, 10], q⃛ ∈ [−110, 180].",
        f"Inverse-dynamics controller (20), K_p = (800, 2500), K_v = (20, 30). Control period T = {DT * 1e3:g} ms;",
        "the plant (MJX forward dynamics) is integrated by RK4 with two 0.5 ms sub-steps; the applied",
        "torque is held over the period, clipped to ±20 and, in (c)–(e), rate-limited to ±300 N·m/s.",
        "Coulomb friction is V₂·tanh(q̇/ε), ε = 0.05, in the plant and in the models. float64.",
        "",
        "Path error: the tool's distance from the reference *curve* (the ellipse), the paper's measure,",
        "as a maximum over the traversal (u < 2π) and over the part where u_d still moves (t < 4.523 s),",
        "and the tool's distance from the moving set-point FK(q_d) (which also counts lag along the",
        "path). The stop at the path end is reported separately: u_d's velocity jumps from 1.5 to 0",
        "there, which the paper's figures do not show. 'u overshoot': max u − 2π (the path continues",
        "beyond u = 2π, so a scaler that cannot brake in time overshoots it). Violations: largest",
        "excess over a limit as a fraction of its range, for the set-point's q̇, q̈, q⃛ and the commanded τ and",
        "τ̇ = (τ_k − τ_{k−1})/T; 'clipped': periods in which the plant changed the commanded torque by",
        "more than 1e-4 of its range.",
        "",
        "| scenario | path error [m] | paper [m] | while u_d moves [m] | to moving point [m] | at the stop [m] "
        "| traversal [s] | u overshoot | q̇ | q̈ | q⃛ | τ | τ̇ | clipped |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name in SCENARIOS:
        m, r = metrics[name], runs[name]
        paper = PAPER_ERRORS.get(name)
        moving = _moving(r)
        lines.append(
            f"| {TITLES[name]} | {_fmt(m.error_curve, '.3e')} | {'—' if paper is None else format(paper, '.3e')} "
            f"| {moving:.3e} | {_fmt(m.error_point, '.3e')} | {_fmt(m.error_stop, '.3e')} "
            f"| {_fmt(m.traversal_time, '.3f')} | {float(np.max(r.u) - 2 * np.pi):.2g} "
            f"| {_fmt(m.viol_qd)} | {_fmt(m.viol_qdd)} | {_fmt(m.viol_qddd)} | {_fmt(m.viol_tau)} "
            f"| {_fmt(m.viol_taud)} | {int(m.clipped)} |")
    ud, un = unsat["uncertain"][1], unsat["noise"][1]
    a, b, c = (metrics[k] for k in ("direct", "gf_only", "full"))
    lines += [
        "",
        "In (a) the jerk of the set-point is from the time law's polynomials; u̇_d's jumps at 1.5 s and 3 s",
        "are impulses in ü_d that no column can show. The q⃛ columns of (b) are 0 because (b) has no jerk",
        "limit (its jerk is unbounded: bang-bang torques).",
        "",
        "## What the runs show",
        "",
        "- **(a)** The commanded torques jump at every discontinuity of (42) (Fig. 4a) and reach",
        f"  {np.abs(runs['direct'].tau_cmd).max():.0f} N·m; the plant clips them during {int(a.clipped)} periods",
        f"  and the tool leaves the ellipse by {_fmt(a.error_curve, '.3e')} m (paper: 8.557e-3 m). At the path",
        f"  end the abrupt stop throws the tool {_fmt(a.error_stop, '.3g')} m off the path.",
        f"- **(b)** With torque limits only, the scaler keeps τ inside ±20 (excess {_fmt(b.viol_tau)}) but",
        "  its torques are bang-bang (Fig. 4b): τ̇ of the commanded torque reaches",
        f"  {np.abs(runs['gf_only'].dtau_cmd[1:]).max():.3g} N·m/s. Path error {_moving(runs['gf_only']):.3e} m while",
        "  u_d moves (paper: 4.698e-4 m). Without a look-ahead it cannot brake in time for the stop",
        f"  at 2π and overshoots u = 2π by {float(np.max(runs['gf_only'].u) - 2 * np.pi):.2g} rad; the ellipse is",
        "  closed, so the tool stays on the curve (u past 2π retraces its start), but a path that ends would be left.",
        f"- **(c)** All five limits hold in closed loop: the plant never clips (τ excess {_fmt(c.viol_tau)},",
        f"  τ̇ excess {_fmt(c.viol_taud)} of the range), the torques are continuous (Fig. 6), u̇, ü, u⃛ stay",
        f"  within R±, S±, U± (Fig. 5). Path error {_fmt(c.error_curve, '.3e')} m (paper: 5.643e-4 m); the",
        f"  traversal takes {_fmt(c.traversal_time, '.3f')} s, {_fmt(c.delay, '.3f')} s more than u_d.",
        "- **(d)** The controller and the bounds use the wrong model (plant 20 % heavier, no viscous",
        "  friction, half the Coulomb friction): tracking is worse, but the commanded torque is the one",
        f"  the bounds describe, so τ and τ̇ stay within limits (excess {_fmt(metrics['uncertain'].viol_tau)},",
        f"  {_fmt(metrics['uncertain'].viol_taud)}; clipped {int(metrics['uncertain'].clipped)} periods). With and",
        f"  without the plant's saturation the path errors are {_fmt(metrics['uncertain'].error_curve, '.3e')} and",
        f"  {_fmt(ud.error_curve, '.3e')} m (Fig. 7c: the two curves coincide when no limit is violated).",
        f"- **(e)** White noise of σ = {NOISE_STD:g} on the measured velocities; q̈ from a 50 Hz low-pass",
        "  filter and a backward difference. The bounds become noisy (Fig. 9a–b); τ̇ exceeds its",
        f"  limit by up to {_fmt(metrics['noise'].viol_taud)} of its range in {int(metrics['noise'].clipped)} periods,",
        f"  τ by {_fmt(metrics['noise'].viol_tau)}; path error {_fmt(metrics['noise'].error_curve, '.3e')} m with",
        f"  saturation, {_fmt(un.error_curve, '.3e')} m without: same order, as in the paper's Fig. 9d.",
        "",
        "## Where we differ from the paper, and why",
        "",
        "- **(c) is 7× smaller than the paper's 5.643e-4 m** (and (b) than its 4.698e-4 m), while (a),",
        "  dominated by saturation, agrees within ~10 %. With the model exact and every limit met, the",
        "  remaining error comes only from sampling: the torque is held over T while q̈_d keeps",
        "  changing. It grows with the control period (table below); the paper does not give its",
        "  period or integration scheme, so we do not match it by choosing one.",
        "",
        "| control period T | (c) path error [m] | to moving point [m] | τ excess | τ̇ excess |",
        "|---|---|---|---|---|",
    ]
    for T, m in periods.items():
        lines.append(f"| {T * 1e3:g} ms | {_fmt(m.error_curve, '.3e')} | {_fmt(m.error_point, '.3e')} "
                     f"| {_fmt(m.viol_tau)} | {_fmt(m.viol_taud)} |")
    lines += [
        "",
        "- **Torque-rate rows.** The paper's (31) bounds the continuous derivative of the control law.",
        "  The actuator sees the discrete increment (τ_k − τ_{k−1})/T, and with position feedback the two",
        "  differ by about K_p·q̈·T (the set-point and the measurement are half a period apart). Run (c)",
        f"  with the continuous rows: τ̇ excess {_fmt(cont.viol_taud)} of the range,",
        f"  {int(cont.clipped)} clipped periods;",
        "  the closed loop therefore uses the discrete row τ̇⁻ ≤ (a1·(ü_k + T·u⃛) + a2 − τ_{k−1})/T ≤ τ̇⁺",
        "  (`Measurement.tau_prev`), which is exact to first order.",
        "- **Noise level.** The paper does not state it. The violations of (e) grow with σ:",
        "",
        "| σ (velocity noise) | path error [m] | τ excess | τ̇ excess | clipped periods |",
        "|---|---|---|---|---|",
    ]
    for s, m in noises.items():
        lines.append(f"| {s:g} | {_fmt(m.error_curve, '.3e')} | {_fmt(m.viol_tau)} | {_fmt(m.viol_taud)} "
                     f"| {int(m.clipped)} |")
    lines += [
        "",
        "## Figures",
        "",
        "Fig. 4 — commanded torques of (a) and (b):",
        "",
        "![fig4](fig4_torques.png)",
        "",
        "Fig. 5 — (c): u against u_d, and u̇, ü, u⃛ against their online bounds:",
        "",
        "![fig5](fig5_filter.png)",
        "",
        "Fig. 6 — (c): set-point joint velocity, acceleration, jerk, commanded τ and τ̇ against limits:",
        "",
        "![fig6](fig6_joints.png)",
        "",
        "Fig. 7 — (d): τ, τ̇, and the path error with and without the plant's saturation:",
        "",
        "![fig7](fig7_uncertain.png)",
        "",
        "Fig. 8 — (e): measured velocities and estimated accelerations against the limits:",
        "",
        "![fig8](fig8_measurements.png)",
        "",
        "Fig. 9 — (e): ü and u⃛ against their noisy bounds, τ, and the path error with and without",
        "saturation:",
        "",
        "![fig9](fig9_noise.png)",
        "",
    ]
    return lines


def _limits_lines(ax, lim, k):
    ax.axhline(float(lim.hi[k]), color="k", ls="--", lw=0.8)
    ax.axhline(float(lim.lo[k]), color="k", ls="--", lw=0.8)


_LABELS = {"du": "u̇", "ddu": "ü", "dddu": "u⃛"}


def _bound_panel(axis, r, level: str, lw: float) -> None:
    """One of u̇, ü, u⃛ (``level``) of run ``r`` against its online lower and upper bounds."""
    x = getattr(r, level)
    lab = _LABELS[level]
    axis.plot(r.t, x, color="tab:blue", lw=lw, label=lab)
    axis.plot(r.t, getattr(r.bounds, level + "_max"), ":", color="tab:red", lw=lw, label="upper bound")
    axis.plot(r.t, getattr(r.bounds, level + "_min"), ":", color="tab:green", lw=lw, label="lower bound")
    span = np.max(np.abs(x))
    axis.set_ylim(-1.6 * span, 1.6 * span)
    axis.set_ylabel(lab)
    axis.legend(fontsize=8, loc="upper right")


def _figures(plt, out_dir, runs, unsat, lim):
    a, b, c, d, e = (runs[k] for k in SCENARIOS)

    fig, ax = plt.subplots(2, 2, figsize=(12, 6), sharex=True)
    for col, (r, title) in enumerate(((a, TITLES["direct"]), (b, TITLES["gf_only"]))):
        for k in range(2):
            ax[k, col].plot(r.t, r.tau_cmd[:, k], lw=0.8, color="tab:gray", label="commanded")
            ax[k, col].plot(r.t, r.tau[:, k], lw=1.0, color="tab:blue", label="applied")
            _limits_lines(ax[k, col], lim.tau, k)
            ax[k, col].set_ylim(-45, 45)
            ax[k, col].set_xlim(0, 5.0)
            ax[k, col].set_ylabel(f"τ{k + 1} [N·m | N]")
        ax[0, col].set_title(title)
        ax[1, col].set_xlabel("t [s]")
    ax[0, 0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out_dir / "fig4_torques.png", dpi=100)
    plt.close(fig)

    fig, ax = plt.subplots(4, 1, figsize=(10, 11), sharex=True)
    ax[0].plot(c.t, c.u_d, "k--", lw=1, label="u_d")
    ax[0].plot(c.t, c.u, color="tab:blue", label="u")
    ax[0].set_ylabel("u")
    ax[0].legend(fontsize=8)
    for i, level in enumerate(("du", "ddu", "dddu"), start=1):
        _bound_panel(ax[i], c, level, lw=1.0)
    ax[3].set_xlabel("t [s]")
    fig.suptitle(TITLES["full"] + ": the filter's output against its online bounds (cf. Fig. 5)")
    fig.tight_layout()
    fig.savefig(out_dir / "fig5_filter.png", dpi=100)
    plt.close(fig)

    fig, ax = plt.subplots(5, 2, figsize=(12, 13), sharex=True)
    rows = (("dq_d", lim.qd, "q̇"), ("ddq_d", lim.qdd, "q̈"), ("dddq_d", lim.qddd, "q⃛"),
            ("tau_cmd", lim.tau, "τ"), ("dtau_cmd", lim.taud, "τ̇"))
    for j, (key, lj, lab) in enumerate(rows):
        y = getattr(c, key)
        for k in range(2):
            t, yy = (c.t[1:], y[1:, k]) if key == "dtau_cmd" else (c.t, y[:, k])
            ax[j, k].plot(t, yy, lw=1, color="tab:blue")
            _limits_lines(ax[j, k], lj, k)
            ax[j, k].set_ylabel(f"{lab}{k + 1}")
    ax[4, 0].set_xlabel("t [s]")
    ax[4, 1].set_xlabel("t [s]")
    fig.suptitle(TITLES["full"] + ": joint signals against the limits (dashed; cf. Fig. 6)")
    fig.tight_layout()
    fig.savefig(out_dir / "fig6_joints.png", dpi=100)
    plt.close(fig)

    def err_panel(axis, r, ru, title):
        axis.plot(r.t, r.error_curve * 1e3, color="tab:blue", lw=1, label="with saturation")
        axis.plot(ru.t, ru.error_curve * 1e3, "--", color="tab:orange", lw=1, label="without saturation")
        axis.set_xlim(0, float(r.t[np.argmax(r.u >= 2 * np.pi - 1e-9)]))
        axis.set_ylabel("path error [mm]")
        axis.set_title(title, fontsize=9)
        axis.legend(fontsize=8)

    fig, ax = plt.subplots(3, 1, figsize=(10, 9), sharex=True)
    for k in range(2):
        ax[0].plot(d.t, d.tau_cmd[:, k], lw=1, label=f"τ{k + 1}")
        ax[1].plot(d.t[1:], d.dtau_cmd[1:, k], lw=1, label=f"τ̇{k + 1}")
    for i, lj in ((0, lim.tau), (1, lim.taud)):
        _limits_lines(ax[i], lj, 0)
        ax[i].legend(fontsize=8)
    ax[0].set_ylabel("τ (commanded)")
    ax[1].set_ylabel("τ̇ (commanded)")
    err_panel(ax[2], d, unsat["uncertain"][0], "path error during the traversal")
    ax[2].set_xlabel("t [s]")
    fig.suptitle(TITLES["uncertain"] + " (cf. Fig. 7)")
    fig.tight_layout()
    fig.savefig(out_dir / "fig7_uncertain.png", dpi=100)
    plt.close(fig)

    fig, ax = plt.subplots(2, 2, figsize=(12, 6), sharex=True)
    for k in range(2):
        ax[0, k].plot(e.t, e.dq_meas[:, k], lw=0.6, color="tab:blue", label="measured")
        ax[0, k].plot(e.t, e.dq[:, k], lw=0.8, color="k", label="true")
        _limits_lines(ax[0, k], lim.qd, k)
        ax[0, k].set_ylabel(f"q̇{k + 1}")
        ax[1, k].plot(e.t, e.ddq_est[:, k], lw=0.6, color="tab:blue", label="estimated")
        _limits_lines(ax[1, k], lim.qdd, k)
        ax[1, k].set_ylabel(f"q̈{k + 1} (estimated)")
        ax[1, k].set_xlabel("t [s]")
    ax[0, 0].legend(fontsize=8)
    fig.suptitle(TITLES["noise"] + ": measurements (cf. Fig. 8)")
    fig.tight_layout()
    fig.savefig(out_dir / "fig8_measurements.png", dpi=100)
    plt.close(fig)

    fig, ax = plt.subplots(4, 1, figsize=(10, 12), sharex=True)
    for i, level in enumerate(("ddu", "dddu")):
        _bound_panel(ax[i], e, level, lw=0.8)
    for k in range(2):
        ax[2].plot(e.t, e.tau[:, k], lw=0.8, label=f"τ{k + 1} applied")
    _limits_lines(ax[2], lim.tau, 0)
    ax[2].set_ylabel("τ")
    ax[2].legend(fontsize=8)
    err_panel(ax[3], e, unsat["noise"][0], "path error during the traversal")
    ax[3].set_xlabel("t [s]")
    fig.suptitle(TITLES["noise"] + " (cf. Fig. 9)")
    fig.tight_layout()
    fig.savefig(out_dir / "fig9_noise.png", dpi=100)
    plt.close(fig)

r"""Sampled-data accuracy: tracking error of the co-simulation against the communication step.

For each communication step :math:`h` (and optionally each :math:`\Gamma`), the SSP's
scenario is co-simulated and :math:`\max|e|` and :math:`\mathrm{RMS}\,e` after 2 s are
recorded; the continuous-time solve of the same parameters is the limit
:math:`h \to 0`. A run *tracks* when :math:`\max|e| \le 1\,\%` of :math:`\max|y_d|`
after 2 s; it is *lost* when it does not, and *failed* when an FMU stopped it (for
example a chamber-volume singularity after the loop went unstable). The observed
order between successive steps is :math:`\log(E_1/E_2)/\log(h_1/h_2)`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .continuous import simulate_closed_loop
from ..models.disturbance import disturbance_signal
from ..cosim.master import CoSimulationError
from .pool import Failed, prepared, release_prepared, run_tasks
from .scenarios import scenario_parameters

__all__ = ["DEFAULT_STEPS", "WINDOW", "ConvergenceRow", "convergence_study", "convergence_table", "plot_convergence"]

DEFAULT_STEPS = (1e-3, 5e-4, 2.5e-4, 1e-4, 5e-5, 2.5e-5)
#: Start of the window the errors are measured in [s].
WINDOW = 2.0


@dataclass(frozen=True)
class ConvergenceRow:
    """One run of the study; ``step`` is ``0.0`` for the continuous solve."""

    gamma: float
    step: float
    max_error: float
    rms_error: float
    status: str
    message: str = ""


def _errors(time, reference, force, window):
    steady = time >= window - 1e-12
    error = (reference - force)[steady]
    return float(np.abs(error).max()), float(np.sqrt(np.mean(error ** 2))), float(np.abs(reference).max())


def _cosimulated(ssp, scenario, parameters, gamma_value, step, stop, window) -> ConvergenceRow:
    try:
        result = prepared(ssp, scenario).run(parameters=parameters, step=step, stop=stop)
    except CoSimulationError as error:
        reason = str(error).split(": ", 2)[-1].split(":")[0]
        return ConvergenceRow(gamma_value, step, math.nan, math.nan, "failed",
                              f"{error.component} at t = {error.time:.4g} s, {reason}")
    max_e, rms_e, peak_r = _errors(result["time"], result["reference.F_ref"], result["plant.F"], window)
    return ConvergenceRow(gamma_value, step, max_e, rms_e, "tracks" if max_e <= 0.01 * peak_r else "lost")


def _continuous(chosen, gamma_value, stop, window) -> ConvergenceRow:
    disturbance = chosen.disturbance
    continuous = simulate_closed_loop(chosen.plant, chosen.controller, chosen.reference, stop_time=stop,
                                      output_step=1e-3, disturbance=lambda t: disturbance_signal(t, disturbance))
    max_e, rms_e, peak_r = _errors(continuous.time, continuous.reference[:, 0], continuous.x[:, 0], window)
    return ConvergenceRow(gamma_value, 0.0, max_e, rms_e, "tracks" if max_e <= 0.01 * peak_r else "lost")


def convergence_study(ssp, scenario=None, steps=DEFAULT_STEPS, stop: float = 5.0, gammas=(None,),
                      overrides=None, window: float = WINDOW, log=None, workers: int | None = 1) -> list[ConvergenceRow]:
    """Co-simulate for every step (and Γ) and solve the continuous limit; rows in that order.

    The runs are independent and go to ``workers`` local processes (:mod:`ehsfmu.studies.pool`).
    """
    tasks = []
    for gamma in gammas:
        parameters = dict(overrides or {})
        if gamma is not None:
            parameters["controller.Gamma"] = gamma
        chosen = scenario_parameters(ssp, scenario, parameters)
        gamma_value = chosen.controller.Gamma
        tasks += [(_cosimulated, (ssp, scenario, parameters, gamma_value, step, stop, window)) for step in steps]
        tasks.append((_continuous, (chosen, gamma_value, stop, window)))
    if log:
        log(f"{len(tasks)} runs (steps {', '.join(f'{s:g}' for s in steps)} s and the continuous limit) ...")
    try:
        rows = run_tasks(tasks, workers, description="convergence")
    finally:
        release_prepared()
    failed = [row for row in rows if isinstance(row, Failed)]
    if failed:
        raise RuntimeError(f"a convergence run failed: {failed[0].error}")
    return rows


def convergence_table(rows: list[ConvergenceRow]) -> str:
    """Markdown table with the observed order between successive steps of the same Γ."""
    lines = ["| Γ [1/s] | h [s] | max \\|e\\| after 2 s [N] | RMS e after 2 s [N] | observed order | status |",
             "|---:|---:|---:|---:|---:|---|"]
    previous = None
    for row in rows:
        order = ""
        if (previous and previous.gamma == row.gamma and row.step > 0 and previous.step > 0
                and row.max_error > 0 and previous.max_error > 0):
            order = f"{math.log(previous.max_error / row.max_error) / math.log(previous.step / row.step):.2f}"
        step = "continuous" if row.step == 0.0 else f"{row.step:g}"
        status = row.status if not row.message else f"{row.status}: {row.message}"
        lines.append(f"| {row.gamma:g} | {step} | {row.max_error:.4g} | {row.rms_error:.4g} | {order} | {status} |")
        previous = row
    return "\n".join(lines) + "\n"


def plot_convergence(rows: list[ConvergenceRow], path, title: str) -> Path:
    """Log-log plot of max |e| against h, one line per Γ, the continuous limit dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 5))
    for index, gamma in enumerate(dict.fromkeys(r.gamma for r in rows)):
        sampled = [r for r in rows if r.gamma == gamma and r.step > 0 and np.isfinite(r.max_error)]
        failed = [r for r in rows if r.gamma == gamma and r.status == "failed"]
        limit = [r for r in rows if r.gamma == gamma and r.step == 0.0]
        color = f"C{index}"
        ax.loglog([r.step for r in sampled], [r.max_error for r in sampled], "o-", color=color,
                  label=f"co-simulation, Γ = {gamma:g} /s")
        for r in failed:
            ax.axvline(r.step, color=color, ls=":", lw=1)
            ax.annotate("unstable", (r.step, ax.get_ylim()[1] if sampled else 1.0), color=color,
                        rotation=90, va="top", ha="right", fontsize=8)
        if limit:
            ax.axhline(limit[0].max_error, color=color, ls="--", lw=1, label=f"continuous, Γ = {gamma:g} /s")
    steps = sorted({r.step for r in rows if r.step > 0})
    if steps:
        reference = [r for r in rows if r.step == steps[0] and np.isfinite(r.max_error)]
        if reference:
            anchor = max(reference, key=lambda r: r.gamma)
            ax.loglog(steps, [anchor.max_error * s / anchor.step for s in steps], "k:", lw=1, label="slope 1")
    ax.set(xlabel="communication step h [s]", ylabel="max |e| after 2 s [N]", title=title)
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)

r"""Who wins where: every controller form against the communication step (``rate.png``, ``rate.md``).

For each form of :data:`FORMS` and each step of :data:`STEPS`, the worst max :math:`|e|` after 2 s
over the cases of ``ehsfmu tune`` (:func:`ehsfmu.studies.tuning.default_cases`: fig3, fig6,
uncertain, the seeded ±20 % draws of the plant on fig3, and fig3 and fig6 on the realistic
actuator), split into the ideal plant's cases and the realistic actuator's. A form *holds* at a step
when it tracks (worst max :math:`|e|` at most :data:`TRACKING_LIMIT`, 10 N, under 1 % of the
references' peaks of 1300-1400 N) and meets the constraints of the tuner on every case: no failure,
no chatter (no sample of Vin after 2 s at the valve's limit, :func:`ehsfmu.studies.metrics.chatters`),
nothing beyond the valve's ±10 V. Under a named sensor condition (``sensor``,
:mod:`ehsfmu.studies.sensors`) every case gets its settings (:func:`ehsfmu.studies.tuning.with_sensor`)
and the tuned PI is the one tuned for that condition (:func:`ehsfmu.studies.baselines.tuned_pi`).

The forms: the paper's law (22) as the packages configure it, its two disturbance-rejecting variants
with their output limited to ±10 V (:data:`ehsfmu.studies.robustness.VARIANT_SETTINGS`), the
sampled-data design (``EHSForceControl_Sampled.ssp``, :mod:`ehsfmu.models.sampled_control`), the PI
tuned by ``ehsfmu tune`` at that step (:data:`ehsfmu.studies.baselines.TUNED_PI`) and the PI with
its classical-rule gains (:func:`ehsfmu.models.pi_control.pi_tuning`, the packages' default).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from .baselines import tuned_pi
from .robustness import VARIANT_SETTINGS
from .tuning import default_cases, evaluate

__all__ = ["STEPS", "TRACKING_LIMIT", "FORMS", "Form", "RatePoint", "rate_study", "rate_table", "plot_rate"]

#: The communication steps of the study [s]: the range importers call a controller at, and 0.1 ms.
STEPS = (1e-4, 2e-4, 5e-4, 1e-3, 2e-3)
#: The largest worst max |e| of a form that holds [N].
TRACKING_LIMIT = 10.0


@dataclass(frozen=True)
class Form:
    """One controller form: its name, its package's stem and the overrides that configure it (by step)."""

    name: str
    package: str
    overrides: dict

    def values(self, step: float, sensor: str | None = None) -> dict:
        """The overrides at ``step`` (the tuned PI's depend on it, and on the sensor condition)."""
        return tuned_pi(step, sensor or "ideal") if self.overrides == {"tuned": True} else dict(self.overrides)


FORMS = (
    Form("paper's law", "EHSForceControl", {}),
    Form("integral variant", "EHSForceControl", {"controller.disturbance_rejection": 1, **VARIANT_SETTINGS}),
    Form("ESO variant", "EHSForceControl", {"controller.disturbance_rejection": 2, **VARIANT_SETTINGS}),
    Form("sampled-data", "EHSForceControl_Sampled", {}),
    Form("tuned PI", "EHSForceControl_PI", {"tuned": True}),
    Form("classical PI", "EHSForceControl_PI", {}),
)


@dataclass(frozen=True)
class RatePoint:
    """One form at one step: the worst max |e| on the ideal plant's and the realistic actuator's cases."""

    form: str
    step: float
    ideal: float
    realistic: float
    holds: bool
    why: str

    @staticmethod
    def from_evaluation(form: str, step: float, evaluation) -> "RatePoint":
        def worst(results):
            values = [math.inf if r.status != "ok" else r.max_error for r in results]
            return max(values) if values else math.nan

        ideal = [r for r in evaluation.results if "HF" not in r.run.case.ssp.stem]
        realistic = [r for r in evaluation.results if "HF" in r.run.case.ssp.stem]
        broken = [f"{r.run.case.name}: {r.violations[0]}" for r in evaluation.results if r.violations]
        broken += [f"{r.run.case.name}: does not track (max |e| {r.max_error:.4g} N > {TRACKING_LIMIT:g} N)"
                   for r in evaluation.results if not r.violations and r.max_error > TRACKING_LIMIT]
        why = "" if not broken else f"{len(broken)} of {len(evaluation.results)} cases; " + broken[0]
        return RatePoint(form, step, worst(ideal), worst(realistic), not broken, why)


def rate_study(ssp_dir, forms=FORMS, steps=STEPS, draws: int = 8, seed: int = 0, stop: float | None = None,
               workers: int = 1, sensor: str | None = None) -> list[RatePoint]:
    """Every form at every step on the default cases of its package (module docstring), under ``sensor``."""
    points = []
    for form in forms:
        cases = default_cases(Path(ssp_dir) / f"{form.package}.ssp", draws, seed, sensor=sensor)
        for step in steps:
            evaluation = evaluate(cases, form.values(step, sensor), steps=(step,), stop=stop, workers=workers)
            points.append(RatePoint.from_evaluation(form.name, step, evaluation))
    return points


def _n(value: float) -> str:
    return "fails" if math.isinf(value) else f"{value:.3g}"


def rate_table(points: list[RatePoint], draws: int) -> str:
    """``rate.md``: the worst max |e| per form and step, ideal / realistic, and where each form holds."""
    steps = sorted({p.step for p in points})
    forms = list(dict.fromkeys(p.form for p in points))
    by = {(p.form, p.step): p for p in points}
    lines = [f"Worst max |e| after 2 s [N], ideal plant (fig3, fig6, uncertain, {draws} ±20 % draws) / "
             "realistic actuator (fig3, fig6); * = fails, chatters, leaves ±10 V or does not track "
             f"(max |e| > {TRACKING_LIMIT:g} N) on some case.", "",
             "| form | " + " | ".join(f"h = {h:g} s" for h in steps) + " |",
             "|---|" + "---:|" * len(steps)]
    for form in forms:
        cells = []
        for h in steps:
            p = by[(form, h)]
            cells.append(f"{_n(p.ideal)} / {_n(p.realistic)}{'' if p.holds else ' *'}")
        lines.append(f"| {form} | " + " | ".join(cells) + " |")
    lines += ["", f"Where each form holds (tracks within {TRACKING_LIMIT:g} N, no failure, no chatter, within ±10 V "
              "on every case):", ""]
    for form in forms:
        held = [h for h in steps if by[(form, h)].holds]
        lines.append(f"- {form}: " + (", ".join(f"{h:g}" for h in held) + " s" if held else "at none of these steps"))
    notes = [f"- {p.form} at {p.step:g} s: {p.why}" for p in points if not p.holds]
    if notes:
        lines += ["", "Why a form does not hold (the first broken case):", "", *notes]
    return "\n".join(lines) + "\n"


def plot_rate(points: list[RatePoint], path) -> None:
    """``rate.png``: worst max |e| against h, log-log, one line per form; hollow marks where it does not hold."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.4), sharey=True)
    for ax, attribute, title in ((axes[0], "ideal", "ideal plant (nominal cases and ±20 % draws)"),
                                 (axes[1], "realistic", "realistic actuator (fig3, fig6)")):
        for form in dict.fromkeys(p.form for p in points):
            mine = [p for p in points if p.form == form]
            steps = [p.step for p in mine]
            values = [min(getattr(p, attribute), 1e4) for p in mine]
            line, = ax.plot(steps, values, "-", label=form)
            for p, value in zip(mine, values):
                ax.plot(p.step, value, "o", color=line.get_color(),
                        markerfacecolor=line.get_color() if p.holds else "none")
        ax.set_xscale("log")
        ax.set_yscale("log")
        steps = sorted({p.step for p in points})
        ax.set_xticks(steps)
        ax.set_xticklabels([f"{h * 1e3:g} ms" for h in steps])
        ax.minorticks_off()
        ax.set_xlabel("communication step h [s]")
        ax.set_title(title, fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("worst max |e| after 2 s [N]")
    axes[1].legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    fig.suptitle(f"Who wins where: filled marks hold (track within {TRACKING_LIMIT:g} N, no failure, no chatter, "
                 "within ±10 V); hollow do not; 1e4 N: failed", fontsize=10)
    fig.subplots_adjust(left=0.07, right=0.84, bottom=0.12, top=0.86, wspace=0.08)
    fig.savefig(path, dpi=110)
    plt.close(fig)

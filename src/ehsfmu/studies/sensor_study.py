r"""Who wins where with a real sensor: the sampled-data design told its sensor against the PI tuned for it.

For each named sensor condition (:mod:`ehsfmu.studies.sensors`) and communication step, both
controllers run the cases of ``ehsfmu tune`` (:func:`ehsfmu.studies.tuning.default_cases`) with that
sensor between the plant and the controller, each case under ``seeds`` noise realisations
(:func:`ehsfmu.studies.tuning.with_sensor`: a noise seed per case and per realisation):

- the **sampled-data design** (``EHSForceControl_Sampled.ssp``) told the condition's
  :math:`\sigma_{told}` and delay (``controller.sensor_noise``, ``controller.measurement_delay``);
- the **PI tuned for the same sensor and step** (:func:`ehsfmu.studies.baselines.tuned_pi`, Kp, Ki
  and its low-pass ``filter_cutoff``); where no PI was tuned for that condition and step, the PI
  tuned for a perfect sensor at that step, labelled so.

Every error is the *true* one, :math:`e = F_{ref} - F` of the plant's force (``plant.F``), never the
reading's. The figures of a point, each the worst over its cases and realisations:

- the worst max :math:`|e|` after 2 s on the nominal cases (fig3, fig6, uncertain), the realistic
  actuator (fig3, fig6), the seeded ±20 % draws and the hold-out draws
  (:func:`ehsfmu.studies.tuning.holdout_cases`, plants neither controller was tuned on);
- the valve travel :math:`TV(V_{in})` after 2 s, and the largest ratio of the design's travel to the
  PI's on the same case and realisation;
- whether it holds: no failure, nothing beyond the valve, and no sample at the valve's ±10 V after
  2 s (the chatter test with a noisy sensor, :func:`ehsfmu.studies.metrics.chatters`).

``sensor.png`` and ``sensor.md`` of ``ehsfmu figures`` show the design and the PI against σ and
against the delay at 1 ms (:func:`plot_sensor`, :func:`sensor_table`); ``benchmarks/bench_sensor.py``
prints the full table over every condition and step.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from .baselines import tuned_pi
from .sensors import SENSOR_CONDITIONS
from .tuning import default_cases, evaluate, holdout_cases, with_sensor

__all__ = ["NOISE_AXIS", "DELAY_AXIS", "FIGURE_CONDITIONS", "SensorPoint", "sensor_study", "sensor_table",
           "plot_sensor", "pi_overrides"]

#: The conditions of the noise axis (σ = 0, 0.1, 0.5, 2 N) and of the delay axis (0, 1, 2 steps).
NOISE_AXIS = ("ideal", "loadcell", "noisy", "very-noisy")
DELAY_AXIS = ("ideal", "delay1", "delayed")
#: The conditions ``ehsfmu figures`` runs (both axes and the rig chain).
FIGURE_CONDITIONS = ("ideal", "loadcell", "noisy", "very-noisy", "delay1", "delayed", "rig")
DESIGN = "sampled-data, told its sensor"
PI = "PI tuned for the sensor"
PI_IDEAL = "PI tuned for a perfect sensor"


def pi_overrides(step: float, condition: str) -> tuple[str, dict]:
    """The PI's name and values at ``step`` for ``condition``: tuned for it, else for a perfect sensor (so named)."""
    try:
        return PI, tuned_pi(step, condition)
    except ValueError:
        return PI_IDEAL, tuned_pi(step, "ideal")


@dataclass(frozen=True)
class SensorPoint:
    """One controller under one sensor condition at one step (module docstring)."""

    form: str
    condition: str
    step: float
    nominal: float
    realistic: float
    draws: float
    holdout: float
    travel: float
    holds: bool
    why: str
    #: ``(case name, realisation) -> TV(Vin)`` after the window, for the travel ratio.
    travels: dict

    def worst(self, group: str) -> float:
        return getattr(self, group)


def _group(name: str) -> str:
    if name.startswith("hold-out"):
        return "holdout"
    if name.startswith("HF "):
        return "realistic"
    if name.startswith("draw"):
        return "draws"
    return "nominal"


def _point(form: str, condition: str, step: float, evaluations) -> SensorPoint:
    worst = {"nominal": -math.inf, "realistic": -math.inf, "draws": -math.inf, "holdout": -math.inf}
    travels, broken, travel = {}, [], 0.0
    for realisation, evaluation in enumerate(evaluations):
        for result in evaluation.results:
            name = result.run.case.name
            group = _group(name)
            value = math.inf if result.status != "ok" else result.max_error
            worst[group] = max(worst[group], value)
            travels[(name, realisation)] = result.total_variation_vin
            if group != "holdout" and result.status == "ok":
                travel = max(travel, result.total_variation_vin)
            broken += [f"{name} (noise {realisation}): {v}" for v in result.violations]
    worst = {k: (v if v > -math.inf else math.nan) for k, v in worst.items()}
    why = "" if not broken else f"{len(broken)} case runs; " + broken[0]
    return SensorPoint(form, condition, step, worst["nominal"], worst["realistic"], worst["draws"], worst["holdout"],
                       travel, not broken, why, travels)


def _cases(package: Path, condition: str, realisation: int, draws: int, holdout: int) -> list:
    base = default_cases(package, draws, 0)
    cases = with_sensor(base, condition, seed=realisation)
    if holdout:
        cases += holdout_cases(package, holdout, 0, after=draws, sensor=condition)
    return cases


def sensor_study(ssp_dir, conditions=FIGURE_CONDITIONS, steps=(1e-3,), seeds: int = 1, draws: int = 4,
                 holdout: int = 0, stop: float | None = None, workers: int = 1, bar=None) -> list[SensorPoint]:
    """The design and the PI under every condition at every step (module docstring).

    ``seeds`` noise realisations of every case (1 under a noise-free condition); ``draws`` ±20 %
    plants and ``holdout`` hold-out plants besides the nominal and realistic-actuator cases.
    """
    ssp_dir = Path(ssp_dir)
    points = []
    for condition in conditions:
        noisy = SENSOR_CONDITIONS[condition].noise_std > 0.0
        realisations = range(seeds if noisy else 1)
        for step in steps:
            pi_name, pi_values = pi_overrides(step, condition)
            for form, package, overrides in ((DESIGN, "EHSForceControl_Sampled", {}),
                                             (pi_name, "EHSForceControl_PI", pi_values)):
                evaluations = []
                for realisation in realisations:
                    cases = _cases(ssp_dir / f"{package}.ssp", condition, realisation, draws, holdout)
                    evaluations.append(evaluate(cases, overrides, steps=(step,), stop=stop, workers=workers))
                    if bar is not None:
                        bar.update(len(cases))
                points.append(_point(form, condition, step, evaluations))
    return points


def travel_ratio(design: SensorPoint, pi: SensorPoint) -> float:
    """The largest ratio of the design's valve travel to the PI's on the same case and noise realisation."""
    ratios = [design.travels[key] / pi.travels[key] for key in design.travels
              if key in pi.travels and pi.travels[key] > 0.0 and math.isfinite(design.travels[key])]
    return max(ratios) if ratios else math.nan


def _n(value: float) -> str:
    return "fails" if math.isinf(value) else "-" if math.isnan(value) else f"{value:.3g}"


def _pairs(points):
    by = {}
    for p in points:
        by.setdefault((p.condition, p.step), {})["design" if p.form == DESIGN else "pi"] = p
    return by


def sensor_table(points: list[SensorPoint], draws: int, seeds: int, holdout: int = 0) -> str:
    """``sensor.md``: per condition and step, the design against the PI on every group, ratios and travel."""
    groups = ["nominal", "realistic", "draws"] + (["holdout"] if holdout else [])
    head = {"nominal": "nominal", "realistic": "realistic actuator", "draws": f"{draws} ±20 % draws",
            "holdout": f"{holdout} hold-out draws"}
    lines = [f"Worst true max |e| after 2 s [N] (plant.F, not the reading), the sampled-data design told its sensor "
             f"/ the PI tuned for the same sensor and step (its ratio); {seeds} noise realisation(s) of every case "
             "under a noisy condition; valve travel TV(Vin) after 2 s, the design's largest over the PI's on the "
             "same case; * = fails, leaves the valve or reaches ±10 V after 2 s on some case.", "",
             "| sensor | h [s] | " + " | ".join(head[g] for g in groups) + " | travel ratio | PI |",
             "|---|---:|" + "---:|" * len(groups) + "---:|---|"]
    for (condition, step), pair in _pairs(points).items():
        design, pi = pair["design"], pair["pi"]
        cells = []
        for g in groups:
            d, p = design.worst(g), pi.worst(g)
            ratio = f" (1/{p / d:.3g})" if d > 0 and math.isfinite(d) and math.isfinite(p) and p > d else (
                f" ({d / p:.3g}×)" if p > 0 and math.isfinite(d) and math.isfinite(p) else "")
            cells.append(f"{_n(d)}{'' if design.holds else ' *'} / {_n(p)}{'' if pi.holds else ' *'}{ratio}")
        tv = travel_ratio(design, pi)
        lines.append(f"| {condition} | {step:g} | " + " | ".join(cells) + f" | {_n(tv)} | "
                     f"{'tuned for it' if pi.form == PI else 'tuned for a perfect sensor'} |")
    notes = [f"- {p.form}, {p.condition} at {p.step:g} s: {p.why}" for p in points if not p.holds]
    if notes:
        lines += ["", "Where a controller does not hold (the first broken case):", "", *notes]
    lines += ["", "Sensor conditions:", ""]
    lines += [f"- `{c.name}`: {c.description}" for c in SENSOR_CONDITIONS.values()
              if c.name in {p.condition for p in points}]
    return "\n".join(lines) + "\n"


def plot_sensor(points: list[SensorPoint], path, step: float = 1e-3) -> None:
    """``sensor.png``: worst true max |e| and valve travel against σ and against the delay, at ``step``.

    Each row shares its y axis, so the two axes of a quantity compare at a glance; one legend above
    the panels names the controllers and the line styles (solid: the nominal cases, dashed: the
    realistic actuator).
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.ticker import FuncFormatter

    at = [p for p in points if abs(p.step - step) <= 1e-12]
    fig, axes = plt.subplots(2, 2, figsize=(12, 7.8), sharey="row")
    axis_sets = ((NOISE_AXIS, [SENSOR_CONDITIONS[c].noise_std for c in NOISE_AXIS], "noise σ [N]", "symlog",
                  "against the noise (no delay)"),
                 (DELAY_AXIS, [SENSOR_CONDITIONS[c].delay_samples for c in DELAY_AXIS], "delay [steps]", "linear",
                  "against the delay (no noise)"))
    styles = {DESIGN: ("tab:blue", "o"), PI: ("tab:orange", "s"), PI_IDEAL: ("tab:gray", "^")}
    drawn = []
    for column, (names, xs, label, scale, title) in enumerate(axis_sets):
        for row, attribute in enumerate(("error", "travel")):
            ax = axes[row][column]
            for form in (DESIGN, PI, PI_IDEAL):
                mine = {p.condition: p for p in at if p.form == form and p.condition in names}
                if not mine:
                    continue
                drawn.append(form)
                shown = [c for c in names if c in mine]
                x = [v for c, v in zip(names, xs) if c in mine]
                colour, marker = styles[form]
                for group, ls in (("nominal", "-"), ("realistic", "--")):
                    if attribute == "travel" and group == "realistic":
                        continue
                    y = [min(mine[c].worst(group) if attribute == "error" else mine[c].travel, 1e4) for c in shown]
                    ax.plot(x, y, ls, color=colour, marker=marker)
                    for c, xv, yv in zip(shown, x, y):
                        if not mine[c].holds:
                            ax.plot(xv, yv, marker, color="none", markeredgecolor="red", markersize=11)
            ax.set_yscale("log")
            # plain numbers, the minor ticks labelled at 2 and 5 only: a row can span less than a decade
            ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
            labelled = "25" if attribute == "travel" else ""
            ax.yaxis.set_minor_formatter(FuncFormatter(
                lambda v, _, labelled=labelled: f"{v:g}" if f"{v:.0e}"[0] in labelled else ""))
            if scale == "symlog":
                ax.set_xscale("symlog", linthresh=0.1)
                ax.set_xlim(-0.01, xs[-1] * 1.15)
            else:
                ax.set_xlim(xs[0] - 0.1, xs[-1] + 0.1)
            ax.set_xticks(xs)
            ax.set_xticklabels([f"{v:g}" for v in xs])
            ax.set_xlabel(label)
            if row == 0:
                ax.set_title(title, fontsize=10)
            ax.grid(True, which="both", alpha=0.3)
    axes[0][0].set_ylabel("worst true max |e| after 2 s [N]")
    axes[1][0].set_ylabel("worst valve travel TV(Vin) after 2 s [V]")
    handles = [Line2D([], [], color=styles[form][0], marker=styles[form][1], label=form)
               for form in dict.fromkeys(drawn)]
    handles += [Line2D([], [], color="k", ls="-", label="nominal cases (fig3, fig6, uncertain)"),
                Line2D([], [], color="k", ls="--", label="realistic actuator (fig3, fig6; error only)"),
                Line2D([], [], color="none", marker="o", markeredgecolor="red", markersize=9,
                       label="fails, leaves the valve or reaches ±10 V after 2 s")]
    fig.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, 0.955), ncol=3, fontsize=8, frameon=False)
    fig.suptitle(f"With a real sensor at h = {step * 1e3:g} ms: the sampled-data design told its sensor against the "
                 "PI tuned for the same sensor (errors of the true force plant.F)", fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.92))
    fig.savefig(path, dpi=110)
    plt.close(fig)

r"""Robustness of HOSMC, its disturbance-rejecting variants, PI and PIOBC.

Three parts, each on the SSP packages of one directory (the native edition,
``ssp/native/``, is about 50 times faster than the pythonfmu one):

**Monte-Carlo** (:func:`monte_carlo`). ``draws`` samples of the *plant's* :math:`k_s, \beta_e, m, c,
K, A_1, A_2`, each uniform in :math:`[(1 - p)x_0, (1 + p)x_0]` (p = 20 %) around the scenario's value,
from one seeded generator (:func:`ehsfmu.studies.sweep.build_study`); the controllers keep their
nominal models. Every contender runs on the *same* draws, on the sweep's process pool or a dask
scheduler (:func:`ehsfmu.studies.sweep.run_study`). A draw that fails (perturbing :math:`A_1, A_2`
moves the chamber singularity) is a row with its error. Per contender (:func:`summary`): the share
of draws with max |e| after 2 s within the band (2 N) and within 10 N, median, 99th percentile,
worst, failures, failures where the tuned PI ran, the draws it chatters on (where the rows carry the
share of samples at the valve's limit after 2 s: :func:`ehsfmu.studies.metrics.chatters`, the
definition of the tuner), and the median relative to the tuned PI's on the same draws; the histograms
of max |e| (:func:`plot_histograms`). Under a named sensor condition (``sensor``) every draw gets
its settings with a noise seed of its own, and the tuned PI is the one tuned for that sensor.

**Higher-fidelity plant** (:func:`hf_comparison`): every contender on ``EHSForceControlHF*.ssp``
(valve dynamics, orifice flows, supply pressure, leakage, friction, end stops), unchanged, plus
the variants without their output limit.

**Nominal targets** (:func:`nominal_targets`): the scenarios fig3, fig6 and uncertain for HOSMC and
every variant, with and without ``sampling_compensation``; the chattering reference is the total
variation of the continuous law's voltage after 2 s, computed as the inversion of the nominal model
along the reference (:func:`inversion_total_variation`; it equals the continuous-time truth
solver's, 18.46 V on Fig. 3, because that law tracks to 5e-5 N).

The contenders (:func:`contenders`): HOSMC (the paper's law, the scenario as it is), each variant
``disturbance_rejection = k`` with :data:`VARIANT_SETTINGS` (the same in every study: the output
limited to the valve's input range, ±Vmax = ±10 V, as the PI's default is), the PI tuned at the
study's step (:func:`ehsfmu.studies.baselines.tuned_pi`, the reference of the medians), the PI with
its classical-rule gains (the packages' default, untuned), PIOBC tuned at the study's step where it was
(:data:`ehsfmu.studies.baselines.TUNED_PIOBC`) and PIOBC with the paper's gains.

Command line: ``python -m ehsfmu.studies.robustness [options]`` (:func:`main`); writes
``robustness.md`` (the tables), ``robustness_mc.csv`` (one row per run), ``robustness_hf.csv``,
``robustness_nominal.csv`` and ``robustness_hist.png`` into ``--output``.
"""
from __future__ import annotations

import argparse
import inspect
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..cosim.master import exit_process
from .baselines import TUNED_PIOBC, tuned_pi, tuned_piobc
from .piobc_sets import paper_piobc
from .sweep import METRIC_COLUMNS, Study, build_study, run_one, run_study, write_rows

__all__ = ["PERTURBED", "VARIANT_SETTINGS", "VARIANT_NAMES", "Contender", "contenders", "monte_carlo", "summary",
           "hf_comparison", "nominal_targets", "inversion_total_variation", "plot_histograms", "report",
           "build_parser", "run", "main"]

#: The plant parameters the Monte-Carlo perturbs.
PERTURBED = ("ks", "beta_e", "m", "c", "K", "A1", "A2")
#: The configuration of every disturbance-rejecting variant in every study (not retuned per plant).
VARIANT_SETTINGS = {"controller.saturate_output": True}
#: The names of the variants in the tables.
VARIANT_NAMES = {1: "HOSMC integral", 2: "HOSMC ESO"}
#: The package of each kind of controller, as a suffix of the HOSMC package's stem.
SUFFIX = {"HOSMC": "", "PI": "_PI", "PIOBC": "_PIOBC"}


@dataclass(frozen=True)
class Contender:
    """One controller of the study: its name, its kind's package and the overrides that configure it."""

    name: str
    kind: str
    overrides: dict = field(default_factory=dict)
    #: The overrides on the realistic actuator's package, where they differ (None: ``overrides``).
    hf_overrides: dict | None = None

    def on_hf(self) -> dict:
        """The overrides of a run on the realistic actuator's package."""
        return dict(self.overrides if self.hf_overrides is None else self.hf_overrides)

    def package(self, ssp_dir: Path, hf: bool = False) -> Path:
        return Path(ssp_dir) / f"EHSForceControl{'HF' if hf else ''}{SUFFIX[self.kind]}.ssp"


def contenders(variants=(1, 2), baselines: bool = True, step: float = 1e-4, sensor: str | None = None
               ) -> list[Contender]:
    """HOSMC (the paper's law), the variants ``variants`` with :data:`VARIANT_SETTINGS`; with ``baselines``
    the PI tuned at ``step`` for ``sensor`` (default the perfect one; a ValueError if it was not tuned there),
    the classical-rule PI, PIOBC tuned at ``step`` (if it was tuned there) and PIOBC with the paper's gains."""
    out = [Contender("HOSMC", "HOSMC")]
    out += [Contender(VARIANT_NAMES[k], "HOSMC", {"controller.disturbance_rejection": k, **VARIANT_SETTINGS})
            for k in variants]
    if baselines:
        out += [Contender("PI tuned", "PI", tuned_pi(step, sensor or "ideal")), Contender("PI (classical rule)", "PI")]
        out += [Contender("PIOBC tuned", "PIOBC", tuned_piobc(step)) for h in TUNED_PIOBC
                if abs(step - h) <= 1e-9 * h]
        # the packages bind the tuned set: the paper's is set explicitly, its output unlimited on the paper's
        # plant as in the paper, limited on the realistic actuator as that package limits every controller
        out += [Contender("PIOBC (paper's gains)", "PIOBC", paper_piobc(), paper_piobc(limited=True))]
    return out


def _run_study(study: Study, workers: int, scheduler, on_row, progress_stream):
    options = {"workers": workers, "scheduler": scheduler, "on_row": on_row}
    if "progress_stream" in inspect.signature(run_study).parameters:
        options["progress_stream"] = progress_stream
    return run_study(study, **options)


def monte_carlo(ssp_dir, draws: int = 1000, seed: int = 0, fraction: float = 0.2, names=PERTURBED,
                scenario: str = "fig3", step: float | None = 1e-4, stop: float | None = None, workers: int = 1,
                scheduler=None, entrants=None, progress_stream=None, log=None, sensor: str | None = None) -> list[dict]:
    """Every contender of ``entrants`` (default :func:`contenders`) on the same ``draws`` perturbed plants.

    Returns one row per run: ``controller``, ``draw``, the perturbed values (``plant.<name>``),
    the metrics of :data:`ehsfmu.studies.sweep.METRIC_COLUMNS`, ``status`` and ``error``. ``sensor``: a
    named sensor condition in every run, draw i with the noise seed
    :func:`ehsfmu.studies.tuning.noise_seed` (i, ``seed``).
    """
    from .sensors import sensor_condition
    from .tuning import noise_seed

    entrants = list(entrants or contenders(step=step or 1e-4, sensor=sensor))
    condition = sensor_condition(sensor) if sensor is not None else None
    ssp_dir = Path(ssp_dir)
    perturbations = [(f"plant.{name}", fraction) for name in names]
    base = build_study(Contender("HOSMC", "HOSMC").package(ssp_dir), scenario, monte_carlo=draws,
                       perturbations=perturbations, seed=seed, step=step, stop=stop)
    rows = []
    for kind in SUFFIX:
        group = [c for c in entrants if c.kind == kind]
        if not group:
            continue
        runs, labels = [], []
        for contender in group:
            for index, draw in enumerate(base.runs):
                # HOSMC's controllers have the told sensor_noise / measurement_delay, PI and PIOBC do not
                settings = {} if condition is None else condition.settings(noise_seed(index, seed), kind == "HOSMC")
                runs.append({**settings, **draw, **contender.overrides})
                labels.append((contender.name, index))
        study = Study(group[0].package(ssp_dir), scenario, runs, step, stop, list(base.parameters))
        start = time.monotonic()
        for row in _run_study(study, workers, scheduler, None, progress_stream):
            name, index = labels[row["run"]]
            rows.append({"controller": name, "draw": index, **{k: row[k] for k in base.parameters},
                         **{k: row[k] for k in (*METRIC_COLUMNS, "status", "error")}})
        if log:
            log(f"{', '.join(c.name for c in group)}: {len(runs)} runs in {time.monotonic() - start:.0f} s")
    return rows


def _finite(values):
    values = np.asarray(values, dtype=float)
    return values[np.isfinite(values)]


def summary(rows: list[dict], band: float = 2.0, wide: float = 10.0, reference: str = "PI tuned") -> list[dict]:
    """Per controller: in-band shares, median, 99th percentile, worst, failures (and where the reference,
    by default the PI tuned at the study's step, ran), median over the reference's median on the same
    draws. A failed run counts as out of band."""
    by = {}
    for row in rows:
        by.setdefault(row["controller"], {})[row["draw"]] = row
    ref = by.get(reference, {})
    ref_ok = {d for d, r in ref.items() if r["status"] == "ok"}
    ref_values = _finite([r["max_error"] for r in ref.values()])
    ref_median = float(np.median(ref_values)) if len(ref_values) else math.nan
    out = []
    for name, draws in by.items():
        errors = np.array([r["max_error"] if r["status"] == "ok" else math.inf for r in draws.values()])
        failed = [d for d, r in draws.items() if r["status"] != "ok"]
        shares = [r.get("saturated_share") for r in draws.values() if r["status"] == "ok"]
        chattering = (None if any(share is None for share in shares)
                      else sum(1 for share in shares if share > 0.0))  # metrics.chatters, where the rows carry it
        median = float(np.median(errors)) if len(errors) else math.nan
        out.append({"controller": name, "draws": len(draws), "in_band": float(np.mean(errors <= band)),
                    "within_wide": float(np.mean(errors <= wide)), "median": median,
                    "p99": float(np.percentile(errors, 99, method="higher")), "worst": float(errors.max()),
                    "failed": len(failed),
                    "failed_where_reference_ran": len([d for d in failed if d in ref_ok]), "chatters": chattering,
                    "median_over_reference": median / ref_median if ref_median > 0.0 else math.nan})
    return out


def hf_comparison(ssp_dir, scenario: str = "fig3", step: float | None = 1e-4, stop: float | None = None,
                  entrants=None, unlimited: bool = True) -> list[dict]:
    """Every contender on the higher-fidelity plant (``EHSForceControlHF*.ssp``); with ``unlimited``
    also the variants with the output limit switched off (to show what it is for: the HF packages
    limit the controller's output by default)."""
    entrants = list(entrants or contenders())
    if unlimited:
        entrants += [Contender(f"{c.name} (no output limit)", c.kind,
                               {**c.overrides, **{k: not v for k, v in VARIANT_SETTINGS.items()}})
                     for c in entrants if c.kind == "HOSMC" and c.overrides]
    rows = []
    for contender in entrants:
        outcome = run_one(str(contender.package(ssp_dir, hf=True)), scenario, contender.on_hf(), step, stop)
        rows.append({"controller": contender.name, "scenario": scenario, **outcome})
    return rows


def inversion_total_variation(reference, actuator, window: float = 2.0, stop: float = 10.0,
                              step: float = 1e-4) -> tuple[float, float]:
    """Total variation after ``window`` and peak of the voltage that makes the nominal model (4) track
    the reference exactly (its inversion), on the grid of ``step``: the continuous law's, which tracks to
    5e-5 N. ``reference`` is a :class:`ehsfmu.models.parameters.ReferenceParameters`."""
    from ..models.plant import coupling_gains
    from ..models.reference import reference_signal

    ks_m, c_m = actuator.ks / actuator.m, actuator.c / actuator.m
    voltages = []
    for k in range(int(round(window / step)), int(round(stop / step)) + 1):
        r = reference_signal(k * step, reference)
        g1_, g2_ = coupling_gains(r[0], actuator)
        u = (r[3] + ks_m * (1.0 + g1_) * r[1] + c_m * r[2]) / (ks_m * g2_)
        voltages.append(u / actuator.gamma if r[1] < 0.0 else u)
    voltages = np.array(voltages)
    return float(np.abs(np.diff(voltages)).sum()), float(np.abs(voltages).max())


def nominal_targets(ssp_dir, scenarios=("fig3", "fig6", "uncertain"), step: float | None = 1e-4,
                    stop: float | None = None, variants=(1, 2), compensation=(False, True)) -> list[dict]:
    """HOSMC and every variant (with :data:`VARIANT_SETTINGS` and without) on the nominal plant, per scenario,
    with and without sampling compensation; each row also carries the continuous law's total variation of
    Vin (``reference_tv``)."""
    from .scenarios import scenario_parameters

    package = Contender("HOSMC", "HOSMC").package(ssp_dir)
    rows = []
    for scenario in scenarios:
        parameters = scenario_parameters(package, scenario)
        reference_tv, _ = inversion_total_variation(parameters.reference, parameters.controller.nominal,
                                                    stop=stop or 10.0, step=step or 1e-4)
        entrants = contenders(variants, baselines=False)
        entrants += [Contender(f"{c.name} (no output limit)", c.kind,
                               {k: v for k, v in c.overrides.items() if k not in VARIANT_SETTINGS})
                     for c in entrants if c.overrides]
        for contender in entrants:
            for compensated in compensation:
                overrides = {**contender.overrides, "controller.sampling_compensation": compensated}
                outcome = run_one(str(package), scenario, overrides, step, stop)
                rows.append({"controller": contender.name, "scenario": scenario,
                             "sampling_compensation": compensated, **outcome, "reference_tv": reference_tv})
    return rows


def plot_histograms(rows: list[dict], path, band: float = 2.0) -> None:
    """Histograms of max |e| after 2 s per controller on a logarithmic axis, failures counted in the legend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(dict.fromkeys(r["controller"] for r in rows))
    values = {n: _finite([r["max_error"] for r in rows if r["controller"] == n and r["status"] == "ok"])
              for n in names}
    positive = [v[v > 0] for v in values.values() if len(v[v > 0])]
    everything = np.concatenate(positive) if positive else np.array([1e-3, 1e3])
    bins = np.logspace(math.floor(math.log10(everything.min())), math.ceil(math.log10(everything.max())), 60)
    fig, ax = plt.subplots(figsize=(9, 4.5))
    for name in names:
        failed = sum(1 for r in rows if r["controller"] == name and r["status"] != "ok")
        median = f"median of the finished {np.median(values[name]):.3g} N" if len(values[name]) else "none finished"
        ax.hist(values[name], bins=bins, histtype="step", linewidth=1.5, label=f"{name} ({median}, {failed} failed)")
    ax.axvline(band, color="k", linestyle="--", linewidth=1, label=f"band {band:g} N")
    draws = len({r["draw"] for r in rows})
    ax.set(xscale="log", xlabel="max |e| after 2 s [N]", ylabel="draws",
           title=f"{draws} plants, ±20 % on {', '.join(PERTURBED)}")
    ax.legend(fontsize=8)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _g(value) -> str:
    return "–" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.4g}"


def report(mc_summary, hf_rows, nominal_rows, settings: dict) -> str:
    """The tables as markdown."""
    lines = ["# Robustness of HOSMC, its disturbance-rejecting variants, PI and PIOBC", "",
             ", ".join(f"{k} = {v}" for k, v in settings.items()), ""]
    if mc_summary:
        lines += ["## Monte-Carlo: max |e| after 2 s", "",
                  "| controller | draws | ≤ 2 N | ≤ 10 N | median [N] | p99 [N] | worst [N] | failed "
                  "| failed where the tuned PI ran | chatters | median / tuned PI's |",
                  "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for s in mc_summary:
            chatters = "–" if s.get("chatters") is None else s["chatters"]
            lines.append(f"| {s['controller']} | {s['draws']} | {100 * s['in_band']:.1f} % "
                         f"| {100 * s['within_wide']:.1f} % | {_g(s['median'])} | {_g(s['p99'])} | {_g(s['worst'])} "
                         f"| {s['failed']} | {s['failed_where_reference_ran']} | {chatters} "
                         f"| {_g(s['median_over_reference'])} |")
        lines.append("")
    if hf_rows:
        lines += ["## EHSPlantHF (nominal parameters)", "",
                  "| controller | max \\|e\\| after 2 s [N] | RMS e [N] | peak \\|Vin\\| [V] | TV of Vin after 2 s [V] "
                  "| status |", "|---|---:|---:|---:|---:|---|"]
        for r in hf_rows:
            lines.append(f"| {r['controller']} | {_g(r['max_error'])} | {_g(r['rms_error'])} | {_g(r['peak_vin'])} "
                         f"| {_g(r['total_variation_vin'])} | {r['status']} {r['error']} |")
        lines.append("")
    if nominal_rows:
        lines += ["## Nominal plant", "",
                  "| scenario | controller | sampling compensation | max \\|e\\| after 2 s [N] | peak \\|Vin\\| [V] "
                  "| TV of Vin after 2 s [V] | TV / continuous law's |", "|---|---|---|---:|---:|---:|---:|"]
        for r in nominal_rows:
            ratio = r["total_variation_vin"] / r["reference_tv"] if r["status"] == "ok" else math.nan
            lines.append(f"| {r['scenario']} | {r['controller']} | {'on' if r['sampling_compensation'] else 'off'} "
                         f"| {_g(r['max_error'])} | {_g(r['peak_vin'])} | {_g(r['total_variation_vin'])} "
                         f"| {_g(ratio)} |")
        lines.append("")
    return "\n".join(lines)


def build_parser(parser: argparse.ArgumentParser | None = None) -> argparse.ArgumentParser:
    """The options of the study (``ehsfmu robustness`` can add them to its sub-parser)."""
    parser = parser or argparse.ArgumentParser(prog="python -m ehsfmu.studies.robustness",
                                               description="Monte-Carlo, HF-plant and nominal robustness study of "
                                                           "HOSMC, its variants, PI and PIOBC.")
    parser.add_argument("--ssp-dir", type=Path, default=Path("ssp/native"),
                        help="directory of the packages EHSForceControl[HF][_PI|_PIOBC].ssp (default ssp/native)")
    parser.add_argument("--draws", type=int, default=1000, help="Monte-Carlo draws (default 1000; 0: none)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the draws (default 0)")
    parser.add_argument("--perturb", type=float, default=20.0, help="half-width of the uniform draws in %% "
                                                                    "(default 20)")
    parser.add_argument("--scenario", default="fig3", help="scenario of the Monte-Carlo and HF runs (default fig3)")
    parser.add_argument("--step", type=float, default=1e-4, help="communication step [s] (default 1e-4), one the "
                                                                 "PI was tuned at (ehsfmu.studies.baselines)")
    parser.add_argument("--stop", type=float, default=None, help="stop time [s] (default: the SSD's, 10 s)")
    parser.add_argument("--variants", default="1,2", help="disturbance_rejection values to study (default 1,2)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                        help="local worker processes (default: one per core)")
    parser.add_argument("--scheduler", default=None, help="address of a dask scheduler instead of local workers")
    parser.add_argument("--no-hf", action="store_true", help="skip the higher-fidelity plant")
    parser.add_argument("--no-nominal", action="store_true", help="skip the nominal targets")
    parser.add_argument("--output", type=Path, default=Path("robustness"), help="output directory "
                                                                                "(default robustness/)")
    parser.add_argument("--sensor", metavar="NAME", default=None,
                        help="a named sensor condition (ehsfmu.studies.sensors) in every Monte-Carlo draw, each draw "
                             "with a noise seed of its own, against the PI tuned for that sensor (default: perfect)")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")
    return parser


def run(args: argparse.Namespace) -> str:
    """Run the study of parsed ``args``; returns the markdown report (also written to ``--output``)."""
    variants = tuple(int(v) for v in str(args.variants).split(",") if v.strip())
    for v in variants:
        if v not in VARIANT_NAMES:
            raise ValueError(f"--variants: {v} is invalid: allowed {', '.join(map(str, VARIANT_NAMES))}")
    if args.draws < 0:
        raise ValueError(f"--draws {args.draws}: allowed >= 0")
    missing = [p for p in (Contender("HOSMC", k).package(args.ssp_dir) for k in SUFFIX) if not p.exists()]
    if missing:
        raise ValueError(f"missing package(s): {', '.join(map(str, missing))} (build them: python build_fmu.py)")
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    log = None if args.quiet else (lambda text: print(text, file=sys.stderr, flush=True))
    stream = None if args.quiet else sys.stderr
    sensor = getattr(args, "sensor", None)
    if sensor is not None:
        from .sensors import sensor_condition
        sensor_condition(sensor)  # an unknown name: the known ones, before any run
    entrants = contenders(variants, step=args.step, sensor=sensor)
    mc_rows, mc_summary, hf_rows, nominal_rows = [], [], [], []
    if args.draws:
        mc_rows = monte_carlo(args.ssp_dir, args.draws, args.seed, args.perturb / 100.0, scenario=args.scenario,
                              step=args.step, stop=args.stop, workers=args.workers, scheduler=args.scheduler,
                              entrants=entrants, progress_stream=stream, log=log, sensor=sensor)
        write_rows(mc_rows, out / "robustness_mc.csv")
        mc_summary = summary(mc_rows)
        plot_histograms(mc_rows, out / "robustness_hist.png")
    if not args.no_hf:
        hf_rows = hf_comparison(args.ssp_dir, args.scenario, args.step, args.stop, entrants)
        write_rows(hf_rows, out / "robustness_hf.csv")
    if not args.no_nominal:
        nominal_rows = nominal_targets(args.ssp_dir, step=args.step, stop=args.stop, variants=variants)
        write_rows(nominal_rows, out / "robustness_nominal.csv")
    text = report(mc_summary, hf_rows, nominal_rows,
                  {"packages": str(args.ssp_dir), "scenario": args.scenario, "h": f"{args.step:g} s",
                   "sensor (Monte-Carlo draws)": sensor or "ideal",
                   "draws": args.draws, "seed": args.seed, "perturbation": f"±{args.perturb:g} %",
                   "variants": ", ".join(f"disturbance_rejection = {v} with {VARIANT_SETTINGS}" for v in variants),
                   **{c.name: c.overrides for c in entrants if c.name.endswith("tuned")}})
    (out / "robustness.md").write_text(text)
    return text


def main(argv=None) -> int:
    """Command line entry point: ``python -m ehsfmu.studies.robustness [options]``."""
    args = build_parser().parse_args(argv)
    try:
        print(run(args))
        status = 0
    except (ValueError, OSError) as error:
        print(f"robustness: error: {error}", file=sys.stderr)
        status = 1
    except KeyboardInterrupt:
        print("robustness: interrupted", file=sys.stderr)
        status = 130
    return status


if __name__ == "__main__":  # pragma: no cover - command line
    exit_process(main())  # a normal exit, without the last collection of what is alive (quicker)

"""Figures 2-9 of the paper, with its baselines, and the switching-law comparison.

Every figure shows the co-simulation of the SSP packages (communication step h in the
title) beside the continuous-time solve of the same equations and parameters
(:mod:`ehsfmu.studies.continuous`), so the cost of sampling is visible. Figs. 2-6 compare
HOSMC with the reconstructed PIOBC and the industrial PI, each co-simulated from its
own package (the HOSMC package's siblings ``<stem>_PIOBC.ssp`` and ``<stem>_PI.ssp``):

- Fig. 2: observer error of the force, :math:`|F - \\hat F|` (log scale), HO against PIO,
  r = 1200 + 200 sin 2t;
- Fig. 3 and Fig. 6: responses to r = 1200 + 200 sin 2t and r = 1000 + 300 sin 5t;
- Fig. 4: tracking error :math:`e = r - F` for Fig. 3's reference;
- Fig. 5: valve voltage :math:`V_{in}` for Fig. 3's reference;
- switching: :math:`V_{in}` of the linear switching term (16) against the sign term (15);
- Fig. 7: observer error of F on the uncertain system (31) for several ε (Γ = 1000);
- Figs. 8-9: responses and tracking errors on the uncertain system for several Γ (ε = 0.01);
- saturated valve: Vin limited to ±10 V, the recovery; observer peaking from a wrong initial
  estimate, with and without the limit;
- realistic actuator: every controller on the higher-fidelity plant (``<stem>HF*.ssp``,
  :mod:`ehsfmu.models.plant_hf`) against the paper's plant, fig3 scenario.

The metrics of every run go in ``metrics.md`` (:func:`ehsfmu.studies.metrics.markdown_table`);
``rate.png``/``rate.md`` give every controller form against the step (:mod:`ehsfmu.studies.rate`) and
``sensor.png``/``sensor.md`` the sampled-data design told its sensor against the PI tuned for the same
sensor, at 1 ms (:mod:`ehsfmu.studies.sensor_study`).

The runs are independent: :func:`figure_jobs` lists them, :func:`run_jobs` runs them on
local worker processes (:mod:`ehsfmu.studies.pool`), then the figures are drawn. The
packages default to the native edition (``ssp/native/``), proven equal to the pythonfmu
edition; any edition's packages give the same table.
"""
from __future__ import annotations

import functools
import re
import threading
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..cosim.master import CoSimulationError
from ..cosim.results import ColumnSink
from .continuous_compiled import solve_closed_loop
from .metrics import markdown_table, tracking_metrics
from .pool import Failed, default_workers, prepared, run_tasks
from .baselines import tuned_pi
from .piobc_sets import paper_piobc
from .scenarios import scenario_parameters

__all__ = ["write_figures", "write_rate", "fair_packages", "RATE_DRAWS", "figure_jobs", "run_jobs", "Job", "baseline_packages", "hf_packages", "BASELINES",
           "SIGN_SWITCHING", "METRICS_WINDOW", "EPS_SWEEP", "GAMMA_SWEEP", "COMPENSATED", "CONTINUOUS_MAX_STEP", "HF_VARIANTS",
           "BASELINE_SETTINGS", "HF_BASELINE_SETTINGS",
           "write_sensor", "SENSOR_STEP", "SENSOR_SEEDS", "SENSOR_DRAWS"]

#: Start of the steady window of metrics.md and of the panels "after 2 s" [s].
METRICS_WINDOW = 2.0
#: The values of eps of Fig. 7 and of Gamma of Figs. 8-9 (the paper does not give them).
EPS_SWEEP = (0.05, 0.02, 0.01, 0.005)
GAMMA_SWEEP = (10.0, 100.0, 1000.0)
#: The sampling compensation of the controller.
COMPENSATED = {"controller.sampling_compensation": True}
#: The plant at rest on a preloaded spring (F = 603 N, Fh = F): the observer, starting at 0, peaks.
PRELOAD = {"plant.L0": 0.005, "plant.P1_0": 1.206e5 * 0.005 / 2.463e-3}

#: The baseline controllers of Figs. 2-6 (the package of each is ``<HOSMC stem>_<name>.ssp``).
BASELINES = ("PIOBC", "PI")
#: What each baseline's runs set on its package: PIOBC the paper's gains (its packages bind a set tuned to run
#: under Jacobi, :mod:`ehsfmu.studies.piobc_sets`), on the realistic actuator with the output limited; the PI its
#: package's classical-rule gains.
BASELINE_SETTINGS = {"PIOBC": paper_piobc(), "PI": {}}
HF_BASELINE_SETTINGS = {"PIOBC": paper_piobc(limited=True), "PI": {}}
#: The disturbance-rejecting variants of HOSMC on the higher-fidelity plant, as a user selects them: the HF
#: packages already limit the controller's output to the valve's ±10 V, which the variants need.
HF_VARIANTS = {"HOSMC integral (1)": {"controller.disturbance_rejection": 1},
               "HOSMC ESO (2)": {"controller.disturbance_rejection": 2}}

#: Settings of the sign switching law compared in the switching figure.
SIGN_SWITCHING = {"controller.switching": 1, "controller.switching_gain": 5e6}
#: Largest step of the continuous-time solver [s]: its error control (rtol 1e-8) sets the step; the
#: output is still sampled every communication step (dense output).
CONTINUOUS_MAX_STEP = 1e-3


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


#: Resolution of the PNGs [dots per inch]; the figures are laid out at it (see :func:`_place_axes`).
DPI = 120
#: Space around the axes' extents [inches]: tight_layout's default pad, 1.08 font sizes of 10 pt.
_PAD = 1.08 * 10 / 72


@dataclass(frozen=True)
class _Margins:
    """The part of a figure's layout that depends on the font sizes only [inches].

    ``right``: right of the axes (the pad, and the last x tick label where it overhangs); ``bottom``:
    below the bottom row (x tick labels, x label); ``top``: above the top row (its titles, a suptitle);
    ``row_gap``: between rows. They are what tight_layout gives these figures (at every step and stop
    tried); the space left of the axes depends on the data (the widths of the y tick labels) and is
    measured per figure.
    """

    right: float
    bottom: float = 0.583
    top: float = 0.360
    row_gap: float = 0.0


def _place_axes(fig, margins: _Margins) -> None:
    """Place the axes as ``fig.tight_layout()`` does, for a fraction of its cost.

    tight_layout measures every artist of every axes (ticks, titles, legends at their best place)
    and the drawing measures them all again: it was a third of a figure's time. Here the space
    around the axes is fixed (:class:`_Margins`) but left of each column of axes, which is what its
    y axis takes (tick labels, label, offset text) plus the pad, measured with the renderer the PNG
    is drawn with, so the drawing reuses these text extents. A y offset text (``1e6``) beside a
    title raises the title (matplotlib's rule): the space above that row grows by its height; every
    other title is pinned where matplotlib puts it.
    """
    fig.set_dpi(DPI)
    width, height = fig.get_size_inches()
    rows, columns = fig.axes[0].get_subplotspec().get_gridspec().get_geometry()

    def vertical(top, row_gap):
        axes_height = (height - margins.bottom - top - (rows - 1) * row_gap) / rows
        fig.subplots_adjust(bottom=margins.bottom / height, top=1 - top / height, hspace=row_gap / axes_height)

    # first the heights: they set the y ticks, hence the widths of their labels
    vertical(margins.top, margins.row_gap)
    renderer = fig.canvas.get_renderer()
    beside = [0.0] * columns  # what the y axes take left of each column [inches]
    raised = [0.0] * rows  # how much a y offset text raises a title of each row [inches]
    for ax in fig.axes:
        spec = ax.get_subplotspec()
        box = ax.yaxis.get_tightbbox(renderer)
        if box is not None:
            beside[spec.colspan.start] = max(beside[spec.colspan.start], (ax.bbox.x0 - box.x0) / fig.dpi)
        offset = ax.yaxis.offsetText
        if not ax.get_title():
            continue
        if offset.get_visible() and offset.get_text():
            raised[spec.rowspan.start] = max(raised[spec.rowspan.start],
                                             offset.get_window_extent(renderer).height / fig.dpi)
        else:
            # where matplotlib would place it (nothing above the axes), fixed: else the drawing measures
            # the y axis once more for every title, to find it has no offset text (the titles here have
            # the default properties, which set_title applies again)
            ax.set_title(ax.get_title(), y=1.0)
    if any(raised):
        vertical(margins.top + raised[0], margins.row_gap + max(raised[1:], default=0.0))
    left = beside[0] + _PAD
    gap = max((b + _PAD for b in beside[1:]), default=0.0)
    axes_width = (width - left - margins.right - (columns - 1) * gap) / columns
    fig.subplots_adjust(left=left / width, right=1 - margins.right / width, wspace=gap / axes_width)


_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")
_MATHTEXT_POWER = re.compile(r"\$\\mathdefault\{(-?)(?:(\d+(?:\.\d+)?)\\times)?(\d+)\^\{(-?\d+)\}\}\$")
_MATHTEXT_NUMBER = re.compile(r"\$\\mathdefault\{(-?\d+(?:\.\d+)?)\}\$")


def _plain_label(label: str) -> str:
    """A log axis's mathtext tick label as plain text: 10⁻⁵, −10², 2×10⁻¹, 0; any other label unchanged."""
    if power := _MATHTEXT_POWER.fullmatch(label):
        sign, coefficient, base, exponent = power.groups()
        return (("\N{MINUS SIGN}" if sign else "") + (f"{coefficient}×" if coefficient else "") + base
                + exponent.translate(_SUPERSCRIPT))
    if number := _MATHTEXT_NUMBER.fullmatch(label):
        return number.group(1).replace("-", "\N{MINUS SIGN}")
    return label


@functools.cache
def _plain_log_formatter():
    """matplotlib's formatter of log and symlog axes, its labels through :func:`_plain_label`.

    matplotlib writes them as mathtext (``$\\mathdefault{10^{-5}}$``), whose parser costs about 10 ms
    a label: most of the text time of the log figures. The same ticks are labelled, in the same places.
    """
    from matplotlib.ticker import LogFormatterSciNotation

    class PlainLogFormatter(LogFormatterSciNotation):
        def __call__(self, x, pos=None):
            return _plain_label(super().__call__(x, pos))

    return PlainLogFormatter


def _plain_log_labels(ax) -> None:
    """Plain-text tick labels on ``ax``'s log or symlog y axis (:func:`_plain_log_formatter`)."""
    formatter = _plain_log_formatter()
    ax.yaxis.set_major_formatter(formatter())
    if ax.get_yscale() == "log":  # as the log scale sets them; a symlog axis has no minor labels
        ax.yaxis.set_minor_formatter(formatter())


#: The signals the figures draw, by their name in a run, and the package's column of each
#: (a controller without such an output gives NaN).
SIGNALS = {"time": "time", "r": "reference.F_ref", "F": "plant.F", "Fhat": "controller.xhat1",
           "Vin": "controller.Vin", "dF": "plant.dF", "dFhat": "controller.xhat2", "s": "controller.s"}


def _cosim(ssp, scenario, step, stop, parameters=None):
    """A co-simulation's signals; a failing run gives its rows up to the failure and the error.

    The run is on this process's prepared system of the package (:func:`~ehsfmu.studies.pool.prepared`:
    opened once per worker) and keeps only the columns of :data:`SIGNALS`, whole.
    """
    system = prepared(ssp, scenario)
    grid = system.grid(step, stop)
    names = [column for column in SIGNALS.values() if column == "time" or column in system.columns]
    signals = ColumnSink(names, grid.recorded)
    failure = {}
    try:  # the master's own result: its first and last rows only
        system.run(parameters=parameters, step=step, stop=stop, output_interval=grid.n * grid.h, sinks=[signals])
    except CoSimulationError as error:
        failure = {"failure": str(error), "failure_time": error.time}
    values = dict(zip(names, signals.values))
    rows = len(values["time"])
    return {key: values[column] if column in values else np.full(rows, np.nan)
            for key, column in SIGNALS.items()} | failure


def _continuous(ssp, scenario, stop, step, parameters=None):
    plant, controller, reference, disturbance = scenario_parameters(ssp, scenario, parameters)
    sol = solve_closed_loop(plant, controller, reference, disturbance, stop_time=stop, output_step=step,
                            max_step=max(step, CONTINUOUS_MAX_STEP))
    return {"time": sol.time, "r": sol.reference[:, 0], "F": sol.x[:, 0], "Fhat": sol.xhat[:, 0],
            "Vin": sol.v_in, "dF": sol.x[:, 1], "dFhat": sol.xhat[:, 1]}


@dataclass(frozen=True)
class Job:
    """One run of the figures: a co-simulation or a continuous solve of a package's scenario."""

    kind: str           # "co-simulation" or "continuous"
    package: Path
    scenario: str
    step: float
    stop: float
    parameters: dict = field(default_factory=dict)
    in_table: bool = True  # a row of metrics.md (else only drawn)

    def run(self) -> dict:
        if self.kind == "continuous":
            return _continuous(self.package, self.scenario, self.stop, min(self.step, 1e-3), self.parameters or None)
        return _cosim(self.package, self.scenario, self.step, self.stop, self.parameters or None)


def figure_jobs(ssp, step: float, stop: float) -> dict[str, Job]:
    """Every run of the figures by name, the rows of the metrics table in its order."""
    ssp = Path(ssp)
    baselines = baseline_packages(ssp)
    jobs: dict[str, Job] = {}

    def both(name, package, scenario, parameters=None, in_table=True):
        for kind in ("co-simulation", "continuous"):
            jobs[f"{scenario} {kind}{name}"] = Job(kind, package, scenario, step, stop, dict(parameters or {}),
                                                   in_table)

    fair = fair_packages(ssp, step)
    for scenario in ("fig3", "fig6"):
        both("", ssp, scenario)
        for name, package in baselines.items():
            both(f", {name}", package, scenario, BASELINE_SETTINGS[name])
        for name, (package, parameters) in fair.items():
            jobs[f"{scenario} co-simulation, {name}"] = Job("co-simulation", package, scenario, step, stop, parameters)
    jobs["fig3 co-simulation, sign switching"] = Job("co-simulation", ssp, "fig3", step, stop, SIGN_SWITCHING)
    both("", ssp, "uncertain")
    for gamma in GAMMA_SWEEP[:-1]:
        both(f", Γ = {gamma:g}", ssp, "uncertain", {"controller.Gamma": gamma})
    jobs["fig3 co-simulation, compensated"] = Job("co-simulation", ssp, "fig3", step, stop, COMPENSATED)
    jobs["uncertain co-simulation, compensated"] = Job("co-simulation", ssp, "uncertain", step, stop, COMPENSATED)
    jobs["saturated co-simulation (±10 V)"] = Job("co-simulation", ssp, "saturated", step, stop)
    for name, package in hf_packages(ssp).items():
        jobs[f"fig3 co-simulation, HF plant, {name}"] = Job("co-simulation", package, "fig3", step, stop,
                                                            HF_BASELINE_SETTINGS.get(name, {}))
        if name == "HOSMC":
            for variant, parameters in HF_VARIANTS.items():
                jobs[f"fig3 co-simulation, HF plant, {variant}"] = Job("co-simulation", package, "fig3", step, stop,
                                                                       parameters)
    for name, (package, parameters) in fair.items():
        hf = package.with_name(package.name.replace("EHSForceControl", "EHSForceControlHF", 1))
        if hf.is_file():
            jobs[f"fig3 co-simulation, HF plant, {name}"] = Job("co-simulation", hf, "fig3", step, stop, parameters)
    for eps in EPS_SWEEP:
        if eps != 0.01:
            both(f", ε = {eps:g}", ssp, "uncertain", {"controller.eps": eps}, in_table=False)
    short = min(stop, 1.0)
    jobs["fig3 co-simulation, first second"] = Job("co-simulation", ssp, "fig3", step, short, in_table=False)
    jobs["peaking, ±10 V limit"] = Job("co-simulation", ssp, "saturated", step, short, PRELOAD, False)
    jobs["peaking, no limit"] = Job("co-simulation", ssp, "fig3", step, short, PRELOAD, False)
    return jobs


def _run_job(job: Job) -> dict:
    return job.run()


def run_jobs(jobs: dict[str, Job], workers: int | None = None, log=print, on_done=None) -> dict[str, dict]:
    """Run ``jobs`` on ``workers`` local processes (default: one per core); the signals by name.

    ``on_done(index, outcome)`` is called in this process as each run ends (see :func:`~ehsfmu.studies.pool.run_tasks`).

    Raises
    ------
    RuntimeError
        Naming the first job that failed other than by an FMU failure (those are kept as runs).
    """
    # the continuous solves take longest: first, so that the workers finish together
    names = sorted(jobs, key=lambda name: (jobs[name].kind != "continuous", -jobs[name].stop))
    log(f"{len(names)} runs on {workers or 'all'} worker(s) ...")
    outcomes = run_tasks([(_run_job, (jobs[n],)) for n in names], workers, on_done=on_done, description="figure runs")
    failed = [(n, o) for n, o in zip(names, outcomes) if isinstance(o, Failed)]
    if failed:
        name, outcome = failed[0]
        raise RuntimeError(f"figure run {name!r} failed: {outcome.error}")
    runs = dict(zip(names, outcomes))
    return {name: runs[name] for name in jobs}


def _metrics(run):
    if "failure" in run:  # its rows end at the failure: say why, not only where they end
        raise ValueError(f"the run failed at t = {run['failure_time']:g} s: {run['failure']}")
    return tracking_metrics(run["time"], run["r"], run["F"], run["Vin"])


def fair_packages(ssp, step: float) -> dict[str, tuple[Path, dict]]:
    """The rows that compare fairly at ``step``: the PI tuned at that step, and the sampled-data design.

    By name, ``(package, parameters)``; the tuned PI only where :data:`ehsfmu.studies.baselines.TUNED_PI`
    has the step, the sampled-data design where its package stands beside ``ssp``.
    """
    ssp = Path(ssp)
    rows = {}
    try:
        rows["tuned PI (ehsfmu tune at this h)"] = (ssp.with_name(f"{ssp.stem}_PI.ssp"), tuned_pi(step))
    except ValueError:
        pass
    sampled = ssp.with_name(f"{ssp.stem}_Sampled.ssp")
    if sampled.is_file():
        rows["sampled-data HOSMC (design 1)"] = (sampled, {})
    return rows


def baseline_packages(ssp) -> dict[str, Path]:
    """The baseline packages beside the HOSMC package ``ssp``, by controller name."""
    ssp = Path(ssp)
    packages = {name: ssp.with_name(f"{ssp.stem}_{name}.ssp") for name in BASELINES}
    missing = [str(p) for p in packages.values() if not p.is_file()]
    if missing:
        raise FileNotFoundError(f"baseline package(s) {', '.join(missing)} not found (build them with: "
                                "python build_fmu.py)")
    return packages


@dataclass(frozen=True)
class _Drawing:
    """What every figure is drawn from: the runs by name, the output folder and the run settings."""

    runs: dict
    outdir: Path
    step: float
    stop: float
    baselines: tuple[str, ...]

    @property
    def label_h(self) -> str:
        return f"co-simulation, h = {self.step:g} s"

    def save(self, fig, name: str, margins: _Margins) -> Path:
        plt = _pyplot()
        path = self.outdir / name
        _place_axes(fig, margins)
        # zlib level 1 rather than 6: PNGs about 12 % larger, written in half the time
        fig.savefig(path, dpi=DPI, pil_kwargs={"compress_level": 1})
        plt.close(fig)
        return path

    def controllers(self, scenario, kind):
        """(label, run, colour) of every controller for ``kind`` = co-simulation or continuous."""
        yield "HOSMC", self.runs[f"{scenario} {kind}"], "C0"
        for index, name in enumerate(self.baselines, start=1):
            yield name, self.runs[f"{scenario} {kind}, {name}"], f"C{index}"


#: The floor of Fig. 2's log axis [N]: an error below it is drawn on it (dotted).
FIG2_FLOOR = 1e-13


def _fig2(d: _Drawing) -> Path:
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(12, 4), sharey=True)
    for ax, kind, title in ((axes[0], "co-simulation", d.label_h), (axes[1], "continuous", "continuous")):
        below = []
        for label, run, colour in d.controllers("fig3", kind):
            if np.all(np.isnan(run["Fhat"])):
                continue
            observer = {"HOSMC": "HO", "PIOBC": "PIO"}[label]
            error = np.abs(run["F"] - run["Fhat"])
            ax.semilogy(run["time"], np.maximum(error, FIG2_FLOOR), color=colour, label=f"{observer} ({label})")
            if np.nanmax(error) <= FIG2_FLOOR:
                peak = np.nanmax(error)
                below.append(f"{observer}'s |F - F̂| is " + ("exactly 0" if peak == 0 else f"at most {peak:.2g} N"))
        ax.axhline(FIG2_FLOOR, color="k", ls=":", lw=0.8)
        if below:  # a flat line at the floor is not a measured error: say so
            ax.text(0.5, 0.45, f"on the plot's floor ({FIG2_FLOOR:g} N) throughout:\n" + "\n".join(below),
                    transform=ax.transAxes, ha="center", fontsize=9)
        _plain_log_labels(ax)
        ax.set(xlabel="t [s]", title=title)
        ax.legend()
    axes[0].set_ylabel("|F - F̂| [N]")
    fig.suptitle("Fig. 2: estimation error of F, HO vs PIO, r = 1200 + 200 sin 2t")
    return d.save(fig, "fig2_estimation_error.png", _Margins(right=0.150, top=0.677))


def _responses(d: _Drawing, scenario: str, name: str, title: str) -> Path:
    plt = _pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(12, 7), gridspec_kw={"width_ratios": [2, 1]})
    for row, kind, label_kind in ((0, "co-simulation", d.label_h), (1, "continuous", "continuous")):
        for ax in axes[row]:
            ax.plot(d.runs[f"{scenario} {kind}"]["time"], d.runs[f"{scenario} {kind}"]["r"], "k--", lw=1,
                    label="reference r")
            for label, run, colour in d.controllers(scenario, kind):
                ax.plot(run["time"], run["F"], color=colour, lw=1, label=label)
            ax.set(ylabel="F [N]")
        axes[row][1].set_xlim(0, 1.0)
        axes[row][1].set_title("first second")
        axes[row][0].set_title(f"Fig. {scenario[-1]}: responses, {title}, {label_kind}")
    axes[0][0].legend(loc="lower right", fontsize=8)
    for ax in axes[1]:
        ax.set_xlabel("t [s]")
    return d.save(fig, name, _Margins(right=0.262, row_gap=0.596))


def _fig3(d: _Drawing) -> Path:
    return _responses(d, "fig3", "fig3_response.png", "r = 1200 + 200 sin 2t")


def _fig6(d: _Drawing) -> Path:
    return _responses(d, "fig6", "fig6_response.png", "r = 1000 + 300 sin 5t")


def _fig4(d: _Drawing) -> Path:
    plt = _pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(9, 9))
    for label, run, colour in d.controllers("fig3", "co-simulation"):
        axes[0].plot(run["time"], run["r"] - run["F"], color=colour, lw=1, label=label)
        mask = run["time"] >= 2.0
        axes[1].plot(run["time"][mask], (run["r"] - run["F"])[mask], color=colour, lw=1, label=label)
    for label, run, colour in d.controllers("fig3", "continuous"):
        mask = run["time"] >= 2.0
        axes[2].plot(run["time"][mask], (run["r"] - run["F"])[mask], color=colour, lw=1, label=label)
    axes[0].set(ylabel="e = r - F [N]", title=f"Fig. 4: tracking error, r = 1200 + 200 sin 2t, {d.label_h}")
    axes[0].set_xlim(0, 2.0)
    axes[1].set(ylabel="e [N]", title=f"after 2 s, {d.label_h}")
    axes[1].set_yscale("symlog", linthresh=1.0)
    _plain_log_labels(axes[1])
    _sparse_symlog_ticks(axes[1], 1.0)
    axes[2].set(ylabel="e [N]", title="after 2 s, continuous", xlabel="t [s]")
    axes[2].set_yscale("symlog", linthresh=1e-6)
    _plain_log_labels(axes[2])
    _sparse_symlog_ticks(axes[2], 1e-6)
    axes[0].legend(fontsize=8)
    return d.save(fig, "fig4_tracking_error.png", _Margins(right=0.308, row_gap=0.596))


def _sparse_symlog_ticks(ax, linthresh: float, most: int = 4) -> None:
    """At most ``most`` labelled decades either side of 0 on a symlog axis (every decade is too crowded)."""
    from matplotlib.ticker import FixedLocator

    top = max(abs(limit) for limit in ax.get_ylim())
    first, last = round(np.log10(linthresh)), int(np.ceil(np.log10(max(top, linthresh))))
    stride = max(1, int(np.ceil((last - first + 1) / most)))
    decades = [10.0 ** k for k in range(last, first - 1, -stride)]
    ax.yaxis.set_major_locator(FixedLocator(sorted([-v for v in decades] + [0.0] + decades)))
    ax.yaxis.set_minor_locator(FixedLocator([]))


def _fig5(d: _Drawing) -> Path:
    plt = _pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    for ax, kind, title in ((axes[0], "co-simulation", d.label_h), (axes[1], "continuous", "continuous")):
        for label, run, colour in d.controllers("fig3", kind):
            ax.plot(run["time"], run["Vin"], color=colour, lw=1, label=label)
        ax.set(ylabel="Vin [V]", title=f"Fig. 5: control input, r = 1200 + 200 sin 2t, {title}")
        ax.set_xlim(0, 2.0)
    axes[0].legend(fontsize=8)
    axes[1].set_xlabel("t [s]")
    return d.save(fig, "fig5_control_input.png", _Margins(right=0.308, row_gap=0.409))


def _switching(d: _Drawing) -> Path:
    plt = _pyplot()
    sign, cosim3 = d.runs["fig3 co-simulation, sign switching"], d.runs["fig3 co-simulation"]
    tv_linear = _metrics(cosim3).total_variation_vin
    tv_sign = _metrics(sign).total_variation_vin
    fig, (full, zoom) = plt.subplots(2, 1, figsize=(8, 6))
    for ax in (full, zoom):
        ax.plot(sign["time"], sign["Vin"], lw=0.6,
                label=f"sign, Γsw = {SIGN_SWITCHING['controller.switching_gain']:g} N/s³ (TV {tv_sign:.3g} V)")
        ax.plot(cosim3["time"], cosim3["Vin"], label=f"linear Γs, Γ = 1000 /s (TV {tv_linear:.3g} V)")
        ax.set(xlabel="t [s]", ylabel="Vin [V]")
    full.set_title(f"Switching term: linear (16) vs sign (15), {d.label_h}; TV after 2 s")
    zoom_start = round(max(2.0, 0.6 * d.stop), 2)
    zoom.set_xlim(zoom_start, zoom_start + 0.05)
    window = (sign["time"] >= zoom_start) & (sign["time"] <= zoom_start + 0.05)
    lo, hi = sign["Vin"][window].min(), sign["Vin"][window].max()
    zoom.set_ylim(lo - 0.1 * (hi - lo + 1e-9), hi + 0.1 * (hi - lo + 1e-9))
    zoom.set_title(f"zoom on {zoom_start:.2f}-{zoom_start + 0.05:.2f} s")
    full.legend(loc="upper right")
    return d.save(fig, "switching_linear_vs_sign.png", _Margins(right=0.308, row_gap=0.793))


#: Every figure by its drawing function, in the order of the files written.
FIGURES = ("_fig2", "_fig3", "_fig6", "_fig4", "_fig5", "_switching", "_fig7", "_fig8", "_fig9",
           "_saturated", "_peaking", "_realistic_actuator")
#: The same, the longest to draw first (as measured by ``benchmarks/bench_figures.py``, 0.9 s down to
#: 0.25 s): handed out in this order, the workers finish within a short figure of each other.
_LONGEST_FIRST = ("_realistic_actuator", "_fig9", "_fig8", "_fig2", "_fig4", "_fig6", "_fig7", "_fig3",
                  "_saturated", "_peaking", "_fig5", "_switching")


class _Shared:
    """The drawing the plotting workers inherit when they are forked (no copy of the runs is sent)."""

    drawing: _Drawing | None = None


def _draw(name: str) -> Path:
    return globals()[name](_Shared.drawing)


def draw_figures(drawing: _Drawing, workers: int | None = None, failures: list | None = None) -> list[Path]:
    """Draw every figure of :data:`FIGURES` on ``workers`` forked processes (they share ``drawing``).

    A figure that fails raises RuntimeError; with a ``failures`` list, it is appended there as
    ``(name, error)`` instead and the others are still drawn.
    """
    _pyplot()  # imported once, before the workers are forked
    _Shared.drawing = drawing
    order = sorted(FIGURES, key=_LONGEST_FIRST.index)
    try:
        outcomes = dict(zip(order, run_tasks([(_draw, (name,)) for name in order], workers, description="figures")))
    finally:
        _Shared.drawing = None
    failed = [(n, outcomes[n]) for n in FIGURES if isinstance(outcomes[n], Failed)]
    if failed and failures is None:
        name, outcome = failed[0]
        raise RuntimeError(f"figure {name.lstrip('_')!r} failed: {outcome.error}")
    failures = [] if failures is None else failures
    failures += [(name.lstrip("_"), outcome.error) for name, outcome in failed]
    return [outcomes[name] for name in FIGURES if not isinstance(outcomes[name], Failed)]


def write_figures(outdir, ssp, step: float = 1e-4, stop: float = 10.0, log=print,
                  workers: int | None = None, failures: list | None = None) -> list[Path]:
    """Run the paper's scenarios on ``workers`` processes and write every figure and ``metrics.md``.

    The figures are drawn on the same number of processes, forked once the runs are done. A figure,
    table or rate study that cannot be made raises RuntimeError; with a ``failures`` list it is
    appended there as ``(name, error)`` and the rest are still written.
    """
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    baselines = baseline_packages(ssp)
    jobs = figure_jobs(ssp, step, stop)
    importer = threading.Thread(target=_pyplot, daemon=True)

    def import_pyplot_meanwhile(index, outcome):
        # once a run has ended every run worker is forked (a fork pool starts them all at once), so this
        # process, idle while they run, imports matplotlib for the drawing then (about 1 s without bytecode)
        if importer.ident is None and (workers or default_workers()) > 1:  # one worker: the runs are in this process
            importer.start()

    runs = run_jobs(jobs, workers, log, on_done=import_pyplot_meanwhile)
    if importer.ident is not None:
        importer.join()  # before the drawing workers are forked: no import half done in them
    for name in ("HOSMC", *HF_VARIANTS, *BASELINES):
        run = runs[f"fig3 co-simulation, HF plant, {name}"]
        if "failure" in run:
            log(f"  {name} failed on the higher-fidelity plant: {run['failure']}")
    written = draw_figures(_Drawing(runs, outdir, step, stop, tuple(baselines)), workers, failures)
    if failures is None:
        return _write_tables(written, outdir, ssp, step, stop, runs, jobs, workers, log)
    for name, write in (("metrics.md", lambda: _write_table(outdir, step, stop, runs, jobs)),
                        ("rate", lambda: write_rate(outdir, ssp, workers, log, stop)),
                        ("sensor", lambda: write_sensor(outdir, ssp, workers, log, stop))):
        try:
            written += write()
        except (ValueError, RuntimeError) as error:
            failures.append((name, f"{type(error).__name__}: {' '.join(str(error).split())}"))
    missing = _failed_rows(runs, jobs)
    if missing and (outdir / "metrics.md") in written:
        first = next(iter(missing))
        failures.append((f"{len(missing)} row{'s' if len(missing) > 1 else ''} of metrics.md ({', '.join(missing)})",
                         f"{first}: {missing[first]}"))
    return written


def _write_tables(written, outdir, ssp, step, stop, runs, jobs, workers, log) -> list[Path]:
    written += _write_table(outdir, step, stop, runs, jobs)
    written += write_rate(outdir, ssp, workers, log, stop)
    written += write_sensor(outdir, ssp, workers, log, stop)
    return written


def _failed_rows(runs, jobs) -> dict[str, str]:
    """The rows of metrics.md whose run failed, and where (``failed at t = 1.702 s: ...``), by name.

    The realistic actuator's rows are expected to fail for some controllers (the figure says so): not these.
    """
    return {name: f"failed at t = {runs[name]['failure_time']:g} s: {' '.join(runs[name]['failure'].split())}"
            for name, job in jobs.items() if job.in_table and "failure" in runs[name] and "HF plant" not in name}


def _write_table(outdir, step, stop, runs, jobs) -> list[Path]:
    table = outdir / "metrics.md"
    header = (f"Metrics (co-simulation h = {step:g} s, Gauss-Seidel, {stop:g} s; continuous solve "
              "rtol 1e-8, largest step 1 ms, sampled every communication step). Rows name their controller "
              "when it is not HOSMC (PIOBC: the reconstruction of the paper's baseline with the paper's gains, set "
              "explicitly: its packages bind gains tuned at 1e-4 s, which run under Jacobi stepping as well; "
              "PI: the industrial loop, ±10 V, with its classical-rule gains Kp 0.136 V/N, Ki 0.671 V/(N s), "
              "untuned; tuned PI: its gains tuned by ehsfmu tune at this step over the default cases, the fair "
              "baseline; sampled-data HOSMC: design 1); rows marked compensated use HOSMC's "
              "sampling_compensation.\n\n")
    left_out = [f"- {name}: {reason}" for name, reason in _failed_rows(runs, jobs).items()]
    note = ("\nNot in the table, their runs failed at this step:\n\n" + "\n".join(left_out) + "\n") if left_out else ""
    table.write_text(header + markdown_table({name: _metrics(runs[name]) for name, job in jobs.items()
                                              if job.in_table and "failure" not in runs[name]}) + note)
    return [table]


#: Perturbed plants per form and step in the figures' rate study (benchmarks/bench_sampled.py: 100).
RATE_DRAWS = 4


def write_rate(outdir, ssp, workers: int | None = None, log=print, stop: float = 10.0) -> list[Path]:
    """``rate.png`` and ``rate.md`` (:mod:`ehsfmu.studies.rate`) on the native packages beside ``ssp``, runs of ``stop`` s.

    The pythonfmu packages give the same numbers (the editions are bit-identical) in about 50 times the
    time: a pythonfmu folder's rate study runs on its ``native`` folder; without one it is left out, said.
    """
    from .rate import plot_rate, rate_study, rate_table

    folder = _native_folder(ssp)
    if not (folder / "EHSForceControl_Sampled.ssp").is_file():
        log(f"  rate.png not written: no native packages in {folder}")
        return []
    log(f"rate study: {RATE_DRAWS} draws, 6 forms x 5 steps on {folder} ...")
    points = rate_study(folder, draws=RATE_DRAWS, stop=stop, workers=workers or default_workers())
    outdir = Path(outdir)
    (outdir / "rate.md").write_text(rate_table(points, RATE_DRAWS))
    plot_rate(points, outdir / "rate.png")
    return [outdir / "rate.png", outdir / "rate.md"]


def _native_folder(ssp) -> Path:
    """The folder of compiled packages for the studies beside ``ssp``: its own, or its ``native`` folder."""
    folder = Path(ssp).parent
    if not (folder / "EHSForceControl_Sampled.ssp").is_file() or folder.name not in ("native", "fmi3"):
        folder = folder / "native"
    return folder


#: The sensor study of the figures: its step [s], noise realisations per case and ±20 % draws
#: (benchmarks/bench_sensor.py runs more of each, at every step).
SENSOR_STEP = 1e-3
SENSOR_SEEDS = 1
SENSOR_DRAWS = 4


def write_sensor(outdir, ssp, workers: int | None = None, log=print, stop: float = 10.0) -> list[Path]:
    """``sensor.png`` and ``sensor.md`` (:mod:`ehsfmu.studies.sensor_study`): the sampled-data design told its
    sensor against the PI tuned for it, under each of
    :data:`~ehsfmu.studies.sensor_study.FIGURE_CONDITIONS` at :data:`SENSOR_STEP`, on the native packages beside
    ``ssp`` (as :func:`write_rate`), runs of ``stop`` s."""
    from .sensor_study import FIGURE_CONDITIONS, plot_sensor, sensor_study, sensor_table

    folder = _native_folder(ssp)
    if not (folder / "EHSForceControl_Sampled.ssp").is_file():
        log(f"  sensor.png not written: no native packages in {folder}")
        return []
    log(f"sensor study: {len(FIGURE_CONDITIONS)} sensor conditions, the design and the PI at "
        f"h = {SENSOR_STEP:g} s, {SENSOR_DRAWS} draw{'' if SENSOR_DRAWS == 1 else 's'} on {folder} ...")
    points = sensor_study(folder, FIGURE_CONDITIONS, steps=(SENSOR_STEP,), seeds=SENSOR_SEEDS, draws=SENSOR_DRAWS,
                          stop=stop, workers=workers or default_workers())
    outdir = Path(outdir)
    (outdir / "sensor.md").write_text(sensor_table(points, SENSOR_DRAWS, SENSOR_SEEDS))
    plot_sensor(points, outdir / "sensor.png", step=SENSOR_STEP)
    return [outdir / "sensor.png", outdir / "sensor.md"]


def hf_packages(ssp) -> dict[str, Path]:
    """The packages of every controller on the higher-fidelity plant, beside ``ssp``: ``<stem>HF*.ssp``."""
    ssp = Path(ssp)
    packages = {"HOSMC": ssp.with_name(f"{ssp.stem}HF.ssp")}
    packages.update({name: ssp.with_name(f"{ssp.stem}HF_{name}.ssp") for name in BASELINES})
    missing = [str(p) for p in packages.values() if not p.is_file()]
    if missing:
        raise FileNotFoundError(f"higher-fidelity package(s) {', '.join(missing)} not found (build them with: "
                                "python build_fmu.py)")
    return packages


def _realistic_actuator(d: _Drawing) -> Path:
    """Every controller on the higher-fidelity plant (fig3), against the paper's plant.

    The paper's law, its disturbance-rejecting variants (:data:`HF_VARIANTS`) and the baselines, all with
    the packages' output limit of ±10 V. A controller that fails on it is drawn up to its failure and left
    out of the metrics table.
    """
    plt = _pyplot()
    names = ("HOSMC", *HF_VARIANTS, *BASELINES)
    drawn = {}
    for name in names:
        run = d.runs[f"fig3 co-simulation, HF plant, {name}"]
        drawn[name] = (run, f"{name}, HF plant: failed at t = {run['failure_time']:.3g} s" if "failure" in run
                       else f"{name}, HF plant")
    fig, axes = plt.subplots(4, 1, figsize=(11, 11), sharex=True, gridspec_kw={"height_ratios": [3, 3, 3, 1.4]})
    for index, name in enumerate(names):
        hf, label = drawn[name]
        colour = f"C{index}"
        axes[0].plot(hf["time"], hf["F"], color=colour, lw=1, label=label)
        axes[1].plot(hf["time"], hf["r"] - hf["F"], color=colour, lw=1, label=label)
        if name not in HF_VARIANTS:  # the variants' errors on the paper's plant are below 0.01 N
            paper = d.runs["fig3 co-simulation" + ("" if name == "HOSMC" else f", {name}")]
            axes[1].plot(paper["time"], paper["r"] - paper["F"], color=colour, lw=0.8, ls=":",
                         label=f"{name}, paper's plant")
        # the reconstructed PIOBC switches between the limits: a band that would hide the others, so its own panel
        axes[3 if name == "PIOBC" else 2].plot(hf["time"], hf["Vin"], color=colour, lw=0.6 if name == "PIOBC" else 1,
                                               label=name)
    reference = drawn["HOSMC"][0]
    axes[0].plot(reference["time"], reference["r"], "k--", lw=1, label="reference")
    axes[0].set(ylabel="F [N]", title=f"fig3 scenario on the higher-fidelity plant (EHSPlantHF), {d.label_h}",
                ylim=(0.0, 1.25 * float(np.max(reference["r"]))))
    axes[1].set(ylabel="e = r - F [N]", ylim=(-150, 150))
    axes[2].set(ylabel="Vin [V]", ylim=(-12, 12))
    axes[2].set_title("valve voltage; the limit ±10 V dotted", fontsize=9)
    axes[3].set(ylabel="Vin [V]", xlabel="t [s]", ylim=(-12, 12))
    axes[3].set_title("PIOBC's valve voltage (its own panel: it switches between the limits)", fontsize=9)
    for ax in axes[2:]:
        for level in (-10.0, 10.0):
            ax.axhline(level, color="k", ls=":", lw=0.8)
    for ax in axes:  # beside the axes, not on the curves
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    return d.save(fig, "realistic_actuator.png", _Margins(right=2.05, row_gap=0.45))


def _pair(d: _Drawing, suffix: str):
    """(co-simulation, continuous) of the uncertain system (Sec. V-B) with the variation ``suffix``."""
    return d.runs[f"uncertain co-simulation{suffix}"], d.runs[f"uncertain continuous{suffix}"]


def _gamma_runs(d: _Drawing) -> dict:
    return {gamma: _pair(d, "" if gamma == 1000.0 else f", Γ = {gamma:g}") for gamma in GAMMA_SWEEP}


def _fig7(d: _Drawing) -> Path:
    """Fig. 7: the observer error on the uncertain system for every eps."""
    plt, label_h = _pyplot(), d.label_h
    eps_runs = {eps: _pair(d, "" if eps == 0.01 else f", ε = {eps:g}") for eps in EPS_SWEEP}
    fig, axes = plt.subplots(1, 2, figsize=(12, 4), sharey=True)
    for eps, (cosim, cont) in eps_runs.items():
        for ax, run in zip(axes, (cont, cosim)):
            ax.semilogy(run["time"], np.maximum(np.abs(run["F"] - run["Fhat"]), 1e-16), label=f"ε = {eps:g} s")
    for ax in axes:
        _plain_log_labels(ax)
    axes[0].set(title="continuous", xlabel="t [s]", ylabel="|F - F̂| [N]")
    axes[1].set(title=label_h, xlabel="t [s]")
    axes[0].legend()
    fig.suptitle("Fig. 7: observer error of F, uncertain system (d1 = 10 cos t, d2 = 100 cos t), Γ = 1000 /s")
    return d.save(fig, "fig7_estimation_error_eps.png", _Margins(right=0.150, top=0.677))


def _fig8(d: _Drawing) -> Path:
    """Fig. 8: responses on the uncertain system for every Gamma."""
    plt, label_h, gamma_runs = _pyplot(), d.label_h, _gamma_runs(d)
    fig, axes = plt.subplots(2, 2, figsize=(12, 7), gridspec_kw={"width_ratios": [2, 1]})
    for row, index, label in ((0, 1, "continuous"), (1, 0, label_h)):
        for gamma, pair in gamma_runs.items():
            run = pair[index]
            for ax in axes[row]:
                ax.plot(run["time"], run["F"], label=f"Γ = {gamma:g} /s")
        for ax in axes[row]:
            ax.plot(pair[index]["time"], pair[index]["r"], "k--", lw=1, label="reference")
            ax.set(ylabel="F [N]")
        axes[row][0].set_title(f"Fig. 8: responses, uncertain system, ε = 0.01 s, {label}")
        axes[row][1].set_xlim(0, 1.0)
        axes[row][1].set_title("first second")
    axes[0][0].legend(loc="lower right")
    axes[1][0].set_xlabel("t [s]")
    axes[1][1].set_xlabel("t [s]")
    return d.save(fig, "fig8_responses_gamma.png", _Margins(right=0.262, row_gap=0.596))


def _fig9(d: _Drawing) -> Path:
    """Fig. 9: tracking errors on the uncertain system for every Gamma."""
    plt, label_h, gamma_runs = _pyplot(), d.label_h, _gamma_runs(d)
    fig, axes = plt.subplots(2, 2, figsize=(12, 7))
    for row, index, label in ((0, 1, "continuous"), (1, 0, label_h)):
        for gamma, pair in gamma_runs.items():
            run = pair[index]
            axes[row][0].plot(run["time"], run["r"] - run["F"], label=f"Γ = {gamma:g} /s")
            mask = run["time"] >= 2.0
            axes[row][1].plot(run["time"][mask], (run["r"] - run["F"])[mask], label=f"Γ = {gamma:g} /s")
        axes[row][0].set(ylabel="e = r - F [N]", title=f"Fig. 9: tracking error, {label}")
        axes[row][0].set_xlim(0, 1.5)
        axes[row][1].set(title="after 2 s")
    axes[0][0].legend()
    axes[1][0].set_xlabel("t [s]")
    axes[1][1].set_xlabel("t [s]")
    return d.save(fig, "fig9_tracking_error_gamma.png", _Margins(right=0.150, row_gap=0.596))


def _saturated(d: _Drawing) -> Path:
    """The saturated valve: Vin limited to +-10 V, the recovery and the observer's peaking."""
    plt, label_h = _pyplot(), d.label_h
    saturated = d.runs["saturated co-simulation (±10 V)"]
    nominal = d.runs["fig3 co-simulation, first second"]
    early = saturated["time"] <= 1.0
    fig, axes = plt.subplots(4, 1, figsize=(8, 10), sharex=True)
    axes[0].plot(nominal["time"], nominal["Vin"], ":", label="no limit")
    axes[0].plot(saturated["time"][early], saturated["Vin"][early], label="±10 V limit")
    axes[0].axhline(10.0, color="k", lw=0.5)
    axes[0].set(ylabel="Vin [V]", title=f"Saturated valve (fig3 scenario, Vmax = 10 V), {label_h}")
    axes[1].plot(saturated["time"][early], saturated["r"][early], "k--", lw=1, label="reference")
    axes[1].plot(nominal["time"], nominal["F"], ":", label="F, no limit")
    axes[1].plot(saturated["time"][early], saturated["F"][early], label="F, ±10 V")
    axes[1].set(ylabel="F [N]")
    axes[2].plot(saturated["time"][early], saturated["dF"][early], label="dF/dt (plant)")
    axes[2].plot(saturated["time"][early], saturated["dFhat"][early], "--", label="estimate x̂2")
    axes[2].set(ylabel="dF/dt [N/s]", title="observer peaking: x̂2 against the true dF/dt")
    axes[3].plot(saturated["time"][early], saturated["s"][early])
    axes[3].set(ylabel="ŝ [N/s²]", xlabel="t [s]")
    for ax in axes[:3]:
        ax.legend(loc="upper right", fontsize=8)
    return d.save(fig, "saturated_valve.png", _Margins(right=0.150, row_gap=0.415))


def _peaking(d: _Drawing) -> Path:
    """Observer peaking from a wrong initial estimate, with and without the valve limit."""
    plt, label_h = _pyplot(), d.label_h
    peaking = {label: d.runs[f"peaking, {label}"] for label in ("±10 V limit", "no limit")}
    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for label, run in peaking.items():
        axes[0].plot(run["time"], run["dFhat"], label=f"x̂2, {label}")
        axes[1].plot(run["time"], run["Vin"], label=label)
        axes[2].plot(run["time"], run["F"], label=f"F, {label}")
    axes[0].plot(peaking["±10 V limit"]["time"], peaking["±10 V limit"]["dF"], "k:", lw=1, label="dF/dt, ±10 V limit")
    axes[2].plot(peaking["no limit"]["time"], peaking["no limit"]["r"], "k--", lw=1, label="reference")
    axes[0].set(ylabel="dF/dt [N/s]", title=f"Observer peaking: plant preloaded to 603 N, estimate starts at 0; "
                                             f"{label_h}")
    axes[1].set(ylabel="Vin [V]")
    axes[2].set(ylabel="F [N]", xlabel="t [s]")
    for ax in axes:
        ax.legend(loc="upper right", fontsize=8)
    axes[0].set_xlim(0, 0.3)
    return d.save(fig, "observer_peaking.png", _Margins(right=0.308, row_gap=0.234))

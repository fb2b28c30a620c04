r"""Parameter studies: grids and Monte-Carlo perturbations, run on a process pool or a dask cluster.

A study is a list of runs, each a set of overrides ``{"component.param": value}`` applied
to one SSP package and scenario through the same master as ``ehsfmu simulate``:

- a grid is the Cartesian product of the values given per parameter;
- a Monte-Carlo study draws, for each grid point, ``N`` samples of the perturbed
  parameters, each uniform in :math:`[(1 - p)\,x_0, (1 + p)\,x_0]` around its nominal value
  :math:`x_0` (the scenario's value, else the FMU's start value), from one
  ``numpy.random.Generator`` seeded with ``seed``, drawn in the parent before any run, so
  the same seed gives the same table whatever executes it.

Values take the FMI type of their variable from the model description (Real, Integer, Boolean,
Enumeration): ``--grid controller.disturbance_rejection=0,1,2`` gives whole numbers,
``--grid controller.saturate_output=false,true`` booleans. Every name and value, and the fixed
parameters of ``--set``, are checked against the package before any run: a study never starts
with a parameter no FMU has.

Each run gives one row: its parameters, the metrics of :mod:`ehsfmu.studies.metrics` (max |e| and
RMS e after 2 s, time into ±1 %, peak |Vin|, total variation of Vin) and a status
(``ok``, or ``failed`` with the error). A failed or diverged run is a row, never the end
of the study.

Executors. Every process prepares the package once (:func:`ehsfmu.studies.pool.prepared`: read,
extracted, instantiated) and resets the instances between its runs. pythonfmu FMUs live per
process, so runs go to worker processes: a local pool
(``fork`` start method; the pool ends its workers)
or the workers of a dask.distributed scheduler, to which the package travels as bytes
with each task. Dask workers must run one task at a time (``--nthreads 1``): the FMUs
of one process are not thread-safe.
"""
from __future__ import annotations

import csv
import itertools
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .pool import Failed, run_tasks
from .progress import progress_bar

__all__ = ["Study", "parse_grid", "parse_perturbation", "build_study", "run_one", "run_study", "plot_study",
           "write_rows", "METRIC_COLUMNS"]

METRIC_COLUMNS = ("max_error", "rms_error", "time_into_1pct", "peak_vin", "total_variation_vin", "steady_peak_vin",
                  "saturated_share")


@dataclass
class Study:
    """The runs of a study: package, scenario, step, stop and one override dict per run.

    ``fixed`` holds the parameters every run shares (``--set``), applied before each run's own.
    """

    ssp: Path
    scenario: str | None
    runs: list[dict]
    step: float | None = None
    stop: float | None = None
    parameters: list[str] = field(default_factory=list)
    fixed: dict = field(default_factory=dict)
    window: float = 2.0


def _number(text: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{what}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise ValueError(f"{what}: {text!r} is not finite")
    return value


def _grid_value(text: str, what: str):
    """A number where the text is one, else the text itself (``true``, an enumeration's number ...)."""
    try:
        value = float(text)
    except ValueError:
        return text
    if not math.isfinite(value):
        raise ValueError(f"{what}: {text!r} is not finite")
    return value


def parse_grid(text: str) -> tuple[str, list]:
    """``component.param=v1,v2,...`` → name and values (numbers, or text such as ``true``).

    The values get their variable's FMI type in :func:`build_study`.
    """
    name, sep, values = text.partition("=")
    name = name.strip()
    if not sep or "." not in name or not values.strip():
        raise ValueError(f"--grid {text!r}: expected component.param=value1,value2,...")
    return name, [_grid_value(v.strip(), f"--grid {name}") for v in values.split(",") if v.strip()]


def parse_perturbation(text: str) -> tuple[str, float]:
    """``component.param=20%`` (or ``=0.2``) → name and relative half-width."""
    name, sep, value = text.partition("=")
    name, value = name.strip(), value.strip()
    if not sep or "." not in name or not value:
        raise ValueError(f"--perturb {text!r}: expected component.param=20%")
    fraction = _number(value[:-1], f"--perturb {name}") / 100.0 if value.endswith("%") else \
        _number(value, f"--perturb {name}")
    if not value.endswith("%") and 1.0 <= fraction < 100.0:
        raise ValueError(f"--perturb {name}={value}: no %, so read as a fraction of the nominal value "
                         f"(allowed 0 < p < 1); write {name}={value}% for {value} %")
    if not 0.0 < fraction < 1.0:
        raise ValueError(f"--perturb {name}={value}: allowed range 0 < p < 100 %")
    return name, fraction


def _typed(system, option: str, name: str, values: list) -> list:
    """``values`` of ``name`` as its variable's FMI type; ParameterError naming the option otherwise."""
    from ..cosim.master import ParameterError

    try:
        return [system.check({name: value})[name] for value in values]
    except ParameterError as error:
        raise ParameterError(f"{option} {error}") from None


def _nominal_values(system, names) -> dict[str, float]:
    """The scenario's value (else the start value) of each perturbed parameter; Real ones only."""
    from ..cosim.master import ParameterError

    tunables = {t.key: t for t in system.tunables}
    values = {}
    for name in names:
        _typed(system, "--perturb", name, [tunables[name].value if name in tunables else 0.0])
        tunable = tunables[name]
        if tunable.type != "Real":
            raise ParameterError(f"--perturb {name}: an {tunable.type} parameter; only Real ones can be perturbed "
                                 "(give its values with --grid)")
        values[name] = float(tunable.value)
    return values


def build_study(ssp, scenario=None, grid=(), monte_carlo: int = 0, perturbations=(), seed: int = 0,
                step=None, stop=None, fixed: dict | None = None, window: float = 2.0) -> Study:
    """The runs of a grid (``[(name, values)]``) times ``monte_carlo`` perturbed samples.

    Every name and value (grid, perturbed, ``fixed``) is checked against the package first, and the
    values take their variable's FMI type: ParameterError (one line) before any run otherwise.
    """
    from .pool import prepared

    grid = list(grid)
    perturbations = list(perturbations)
    if perturbations and monte_carlo < 1:
        raise ValueError("--perturb needs --monte-carlo N with N >= 1")
    system = prepared(ssp, scenario)
    fixed = {name: _typed(system, "--set", name, [value])[0] for name, value in dict(fixed or {}).items()}
    grid = [(name, _typed(system, "--grid", name, list(values))) for name, values in grid]
    names = [name for name, _ in grid]
    points = [dict(zip(names, combination)) for combination in itertools.product(*(v for _, v in grid))] or [{}]
    runs = []
    if monte_carlo:
        nominal = _nominal_values(system, [name for name, _ in perturbations])
        generator = np.random.default_rng(seed)
        for point in points:
            for _ in range(monte_carlo):
                run = dict(point)
                for name, fraction in perturbations:
                    run[name] = float(nominal[name] * generator.uniform(1.0 - fraction, 1.0 + fraction))
                runs.append(run)
    else:
        runs = points
    shown = [name for name in fixed if name not in names] + names + [name for name, _ in perturbations]
    return Study(Path(ssp), scenario, runs, step, stop, shown, fixed, window)


def _valve_limit(system, overrides: dict) -> float | None:
    """The valve's input range [V] of a run: the plant's ``valve_input_range`` (realistic actuator), else its
    ``Vmax``; None for a plant with neither (the share at the limit is then NaN)."""
    values = {tunable.key: tunable.value for tunable in system.tunables}
    values.update(overrides)
    for key in ("plant.valve_input_range", "plant.Vmax"):
        if key in values:
            return float(values[key])
    return None


def run_one(ssp: str, scenario, overrides: dict, step, stop, package: bytes | None = None,
            window: float = 2.0) -> dict:
    """Co-simulate one run on this process's prepared package; its metrics and status (never raises for a failed run)."""
    from ..cosim.master import CoSimulationError, ParameterError
    from ..cosim.results import ColumnSink
    from ..cosim.ssp import SspError
    from .metrics import tracking_metrics
    from .pool import prepared

    try:
        system = prepared(ssp, scenario, package)
        grid = system.grid(step, stop)
        signals = ColumnSink(("time", "reference.F_ref", "plant.F", "controller.Vin"), grid.recorded)
        # the run records its first and last rows only; the four signals of the metrics come whole from the sink
        system.run(parameters=dict(overrides), step=step, stop=stop, output_interval=grid.n * grid.h, sinks=[signals])
        metrics = tracking_metrics(*signals.values, window=window, limit=_valve_limit(system, overrides))
        if not math.isfinite(metrics.max_error):
            return {**{c: math.nan for c in METRIC_COLUMNS}, "status": "failed", "error": "non-finite force"}
        return {**{c: getattr(metrics, c) for c in METRIC_COLUMNS}, "status": "ok", "error": ""}
    except (CoSimulationError, ParameterError, SspError, ValueError, ArithmeticError) as error:
        return {**{c: math.nan for c in METRIC_COLUMNS}, "status": "failed", "error": " ".join(str(error).split())}


def _row(index: int, overrides: dict, outcome: dict, names) -> dict:
    return {"run": index, **{n: overrides.get(n, "") for n in names}, **outcome}


def _parameters_of(study: Study, index: int) -> dict:
    return {**study.fixed, **study.runs[index]}


def run_study(study: Study, workers: int = 1, scheduler: str | None = None, on_row=None,
              progress_stream=None) -> list[dict]:
    """Run every run of ``study``; rows in run order. ``on_row(row)`` is called as each finishes.

    Local runs go to a fork pool of ``workers`` processes (:mod:`ehsfmu.studies.pool`); with
    ``scheduler`` to a dask.distributed cluster. A progress bar goes to ``progress_stream``
    (default stderr) when it is a terminal. On KeyboardInterrupt the pending runs are
    cancelled, the workers stopped, and the exception propagates after the finished rows
    were reported through ``on_row``.
    """
    names = study.parameters
    rows: dict[int, dict] = {}

    def finish(index, outcome):
        if isinstance(outcome, Failed):
            outcome = {**{c: math.nan for c in METRIC_COLUMNS}, "status": "failed", "error": outcome.error}
        row = _row(index, _parameters_of(study, index), outcome, names)
        rows[index] = row
        if on_row:
            on_row(row)

    if scheduler:
        with progress_bar(len(study.runs), "sweep", unit="run", stream=progress_stream) as bar:
            _run_on_dask(study, scheduler, lambda index, outcome: (finish(index, outcome), bar.update(1)))
    else:
        run_tasks([(run_one, (str(study.ssp), study.scenario, _parameters_of(study, i), study.step, study.stop,
                              None, study.window))
                   for i in range(len(study.runs))], workers, on_done=finish, description="sweep",
                  stream=progress_stream)
    return [rows[i] for i in sorted(rows)]


def _run_on_dask(study: Study, scheduler, finish) -> None:
    from distributed import Client, as_completed

    package = study.ssp.read_bytes()
    client = scheduler if isinstance(scheduler, Client) else Client(scheduler)
    try:
        shared = client.scatter(package, broadcast=True)
        futures = {client.submit(run_one, study.ssp.name, study.scenario, _parameters_of(study, i), study.step,
                                 study.stop, shared, study.window, pure=False, key=f"ehsfmu-run-{i}-{os.getpid()}"): i
                   for i in range(len(study.runs))}
        try:
            for future in as_completed(futures):
                try:
                    outcome = future.result()
                except Exception as error:
                    outcome = Failed(f"worker failed: {type(error).__name__}: {error}")
                finish(futures[future], outcome)
        except KeyboardInterrupt:
            client.cancel(list(futures))
            raise
    finally:
        if not isinstance(scheduler, Client):
            client.close()


def write_rows(rows: list[dict], path: Path) -> None:
    """Write rows as CSV, or as Parquet when ``path`` ends in ``.parquet`` (needs pyarrow)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".parquet":
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            raise ValueError(f"{path}: writing Parquet needs pyarrow (pip install pyarrow), or use .csv") from None
        pq.write_table(pa.Table.from_pylist(rows), path)
        return
    if not rows:
        path.write_text("")
        return
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def plot_study(rows: list[dict], study: Study, path: Path, grid_names=(), monte_carlo: int = 0) -> None:
    """A heat map of max |e| for a 2-D grid; histograms of the metrics for a Monte-Carlo study."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in rows if r["status"] == "ok"]
    if monte_carlo:
        fig, axes = plt.subplots(1, 3, figsize=(12, 3.5))
        for ax, column, label in zip(axes, ("max_error", "time_into_1pct", "peak_vin"),
                                     (f"max |e| after {study.window:g} s [N]", "time into ±1 % [s]",
                                      "peak |Vin| [V]")):
            values = [r[column] for r in ok if math.isfinite(r[column])]
            ax.hist(values, bins=max(5, int(math.sqrt(max(len(values), 1)))))
            ax.set(xlabel=label, ylabel="runs")
            if len(values) < len(ok):  # a run that never gets within ±1 % has no time into it: say how many
                never = "never within ±1 %" if column == "time_into_1pct" else "not finite"
                ax.set_title(f"{len(ok) - len(values)} of {len(ok)} runs left out: {never}", fontsize=9)
        fig.suptitle(f"{study.ssp.name}, {len(rows)} runs, {len(rows) - len(ok)} failed")
    elif len(grid_names) == 2:
        xs = sorted({r[grid_names[0]] for r in rows})
        ys = sorted({r[grid_names[1]] for r in rows})
        table = np.full((len(ys), len(xs)), np.nan)
        for r in ok:
            table[ys.index(r[grid_names[1]]), xs.index(r[grid_names[0]])] = r["max_error"]
        fig, ax = plt.subplots(figsize=(6, 4.5))
        image = ax.imshow(np.log10(table), origin="lower", aspect="auto", cmap="viridis")
        ax.set_xticks(range(len(xs)), [f"{x:g}" for x in xs])
        ax.set_yticks(range(len(ys)), [f"{y:g}" for y in ys])
        ax.set(xlabel=grid_names[0], ylabel=grid_names[1], title=f"{study.ssp.name}: log10 max |e| after 2 s [N]")
        for (j, i), value in np.ndenumerate(table):
            ax.text(i, j, "failed" if np.isnan(value) else f"{value:.3g}", ha="center", va="center", color="w",
                    fontsize=8)
        fig.colorbar(image, ax=ax)
    else:
        fig, ax = plt.subplots(figsize=(7, 4))
        ax.plot([r["run"] for r in ok], [r["max_error"] for r in ok], "o")
        ax.set(xlabel="run", ylabel="max |e| after 2 s [N]", yscale="log", title=study.ssp.name)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)

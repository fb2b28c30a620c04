r"""Tuning for the worst case: any parameters of any package, over a set of closed loops (``ehsfmu tune``).

**Cases** (:class:`Case`, :func:`default_cases`). A case is a package, a scenario and the case's own
values. By default: the scenarios fig3, fig6 and uncertain on the package; fig3 and fig6 on its
realistic-actuator twin (:func:`hf_package`: ``EHSForceControl[_X].ssp`` →
``EHSForceControlHF[_X].ssp`` beside it); and :data:`DEFAULT_DRAWS` perturbed plants on fig3: the
seven plant parameters of :data:`ehsfmu.studies.robustness.PERTURBED`, each uniform within ±20 % of
its nominal value, drawn by :func:`ehsfmu.studies.sweep.build_study` exactly as ``ehsfmu
robustness`` draws them (the same seed gives the same plants). Every case runs at every step asked
for (default: the package's step).

**Objective.** The worst max :math:`|e|` after the window (2 s) over every case at every step.

**Constraints**, per case and step (:attr:`CaseResult.violations`):

- the run does not fail (an FMU error, a non-finite signal);
- no chatter (:func:`ehsfmu.studies.metrics.chatters`): no sample of :math:`V_{in}` after the window
  at or beyond the valve's limit; it holds with a noisy reading, where a test on the valve's travel
  trips for every controller (the metrics module says why);
- :math:`\max|V_{in}|` over the run is within the valve's input range (:func:`valve_limit`: the
  plant's ``valve_input_range`` on the realistic actuator, its ``Vmax`` on the paper's; 10 V in the
  project's packages).

Beside them each case run reports the valve's travel :math:`TV(V_{in})` after the window and the
*reference's need* (:func:`reference_need`): the total variation after the window of the voltage
that makes the nominal model (4) track the case's reference exactly (its inversion,
:func:`ehsfmu.studies.robustness.inversion_total_variation`), sampled on the run's own grid, with
the case's actuator parameters: the scenario's plant, a draw's perturbed plant, the realistic
actuator's own :math:`\beta_e, K, A_1, A_2, V_{01}, V_{02}, m, c, k_s`. It is what any controller
that tracks the reference must spend with a perfect sensor (18.5 V on fig3, 171 V on fig6 over
2-10 s), the scale to read a travel against.

**A named sensor** (``sensor``, :mod:`ehsfmu.studies.sensors`): every case gets the condition's
settings of the package's ``sensor`` component (and the sampled-data design's told σ and d where the
controller has them), each case with a noise seed of its own (:func:`noise_seed`), so that a
tuning does not fit one realisation of the noise.

**Hold-out** (:func:`holdout_cases`, ``tune(..., holdout=...)``): perturbed plants the search never
sees, by default the :data:`DEFAULT_HOLDOUT` robustness draws that follow the tuning ones (the same
seed), with noise seeds of their own. The best point is run on them; if it breaks a constraint
there it is not returned: the next best point of the search (up to :data:`HOLDOUT_CANDIDATES`) that
meets every constraint on the tuning cases and the hold-out is; if none does, the result says so
(``feasible`` False).

**Optimizer.** :func:`scipy.optimize.differential_evolution` on the box of the ``--param`` ranges:
scipy is already a dependency; it is derivative-free and needs no smoothness (a worst case over
cases is a maximum of non-smooth functions, a chattering or failing region a cliff); a bounded
box is what it searches; it is seeded (``rng``), so the same seed gives the same trials; and it
evaluates a whole generation at once (``vectorized``, ``updating="deferred"``), whose runs are
spread over the workers. A parameter whose range has ``LOW > 0`` and ``HIGH / LOW >=``
:data:`LOG_RATIO` (100) is searched on :math:`\log_{10}` (:class:`Bound`). ``trials`` bounds the
number of points evaluated: the population (:data:`POPULATION_PER_PARAMETER` per parameter, fewer
if the budget is small, at least 5) times the generations. No local polish (it would need
gradients of a non-smooth function).

**Constraint handling** by a penalty that ranks every infeasible point worse than every feasible
one (:attr:`Evaluation.energy`): a feasible point scores its worst max :math:`|e|` (capped below
:data:`INFEASIBLE`, 1e9 N, far above any force of the actuator), an infeasible one
:data:`INFEASIBLE` plus its violation (each failed run :data:`FAILURE_VIOLATION`, each chattering or
saturating run the logarithm of its excess over the limit), so that the search still moves
towards feasibility where nothing is feasible yet.

**Screening.** With deferred updating the trial of member i replaces member i only if its energy is
at most member i's. A trial is first run on the few cases that bind the best point so far (its two
largest max :math:`|e|`, its two total variations nearest their limit); if it is already worse than
its target there, it cannot enter the population and is not run on the other cases (its energy on
the binding cases, a lower bound, is what the optimizer sees). Every point that enters the
population is run on every case: the search, and the result, are those of running every case for
every trial (tested), in about 0.6 of the runs.

**Early stop.** A trial that passed the screening runs on the other cases, the cases where the best
point so far is worst first; its runs still to come are cancelled as soon as the energy of the runs
done (a lower bound of its whole energy: a maximum, and a sum of violations) exceeds its target,
since it then cannot enter the population. The target is the energy of the member it would replace,
never less than the best so far: a lower bar would drop trials the search without early stop keeps.
The search and the result are the same (tested), in fewer runs.

**Reported point.** The best values rounded to :data:`DIGITS` (6) significant digits, and run
again at those digits (more digits if the rounding made the point infeasible), so that the printed
worst case is what ``--set`` with the printed values gives, bit for bit.

**Executors** (:class:`Runner`): this process (one worker), local worker processes forked once
for the whole tuning (:func:`ehsfmu.studies.pool.fork_pool`), or a dask.distributed scheduler, to
whose workers each package travels as bytes once. Every process prepares each package once
(:func:`ehsfmu.studies.pool.prepared`: one :class:`~ehsfmu.cosim.prepared.PreparedSystem` per
package, its scenarios sharing the instances), resets the instances between runs and keeps only
the metrics (:class:`~ehsfmu.studies.metrics.MetricsSink`, the run recording its first and last
rows only).
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from .pool import fork_pool, prepared, quietly

__all__ = ["DEFAULT_DRAWS", "DEFAULT_HOLDOUT", "DEFAULT_TRIALS", "SCENARIOS", "HF_SCENARIOS", "DRAW_SCENARIO",
           "HOLDOUT_CANDIDATES", "TuningError", "Case", "Bound", "CaseRun", "CaseResult", "Evaluation",
           "TuningResult", "Runner", "parse_bound", "hf_package", "default_cases", "draw_cases", "holdout_cases",
           "with_sensor", "noise_seed", "reference_need", "valve_limit", "plan_runs", "run_case", "evaluate", "tune",
           "results_table", "parameter_set_text", "write_parameter_set"]

#: The scenarios of the default cases on the package, and on its realistic-actuator twin.
SCENARIOS = ("fig3", "fig6", "uncertain")
HF_SCENARIOS = ("fig3", "fig6")
#: The scenario of the perturbed plants and the half-width of their uniform draws (``ehsfmu robustness``'s).
DRAW_SCENARIO = "fig3"
DRAW_FRACTION = 0.2
#: Default number of perturbed plants: with the five scenario cases, 37 cases. Gains tuned on 8 draws chattered
#: on some of 100 draws they were not tuned on; tuned on 32, on none (docs/tuning.md).
DEFAULT_DRAWS = 32
#: Default bound on the points the optimizer evaluates.
DEFAULT_TRIALS = 300
#: Default number of hold-out draws (:func:`holdout_cases`), and how many of the search's best points are tried on
#: them before the tuning reports that none holds.
DEFAULT_HOLDOUT = 16
HOLDOUT_CANDIDATES = 5
#: Noise seeds of the cases under a sensor (:func:`noise_seed`): so many per optimizer seed, the hold-out's after
#: the tuning cases'.
NOISE_SEEDS_PER_SEED = 100_000
HOLDOUT_NOISE_OFFSET = 50_000
DEFAULT_WINDOW = 2.0
#: A parameter whose range spans at least this ratio (and starts above 0) is searched on log10.
LOG_RATIO = 100.0
#: Significant digits of the reported values.
DIGITS = 6
#: The energy of an infeasible point, before its violation is added; feasible energies stay below it.
INFEASIBLE = 1e9
#: The violation counted for a failed run.
FAILURE_VIOLATION = 100.0
#: Members of the optimizer's population per tuned parameter (scipy's ``popsize``).
POPULATION_PER_PARAMETER = 6
#: The optimizer's strategy, mutation (dithered between the two) and crossover probability.
STRATEGY, MUTATION, RECOMBINATION = "best1bin", (0.5, 1.0), 0.7
#: Relative tolerance of the search's convergence test (:func:`converged`; scipy's default).
CONVERGENCE_TOLERANCE = 0.01
_METRICS = ("max_error", "total_variation_vin", "peak_vin", "steady_peak_vin", "saturated_share")


class TuningError(ValueError):
    """A tuning that cannot start: a bad range, a missing realistic-actuator package, a bad budget."""


def _text(value) -> str:
    """A value as ``--set`` and an SSV take it, reading back to the same number."""
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value) if isinstance(value, float) else str(value)


# ---- cases -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Case:
    """One closed loop the tuned values must hold on: a package, a scenario and the case's own values.

    ``overrides`` are the case's own parameters (a perturbed plant's values), ``{"component.name": value}``.
    """

    name: str
    ssp: Path
    scenario: str
    overrides: dict = field(default_factory=dict, hash=False)

    def parameters(self, fixed: dict | None = None, tuned: dict | None = None) -> dict:
        """The parameters of a run: ``fixed`` (``--set``), then the case's own values, then ``tuned``."""
        return {**(fixed or {}), **self.overrides, **(tuned or {})}

    def simulate_arguments(self, fixed: dict | None = None, tuned: dict | None = None) -> list[str]:
        """The ``ehsfmu simulate`` arguments that run this case with ``fixed`` and ``tuned`` (step and stop aside)."""
        sets = [("--set", f"{key}={_text(value)}") for key, value in self.parameters(fixed, tuned).items()]
        return ["simulate", str(self.ssp), "--scenario", self.scenario, *(item for pair in sets for item in pair)]


def hf_package(ssp) -> Path | None:
    """The realistic-actuator twin of a project package: ``EHSForceControl[_X].ssp`` → ``EHSForceControlHF[_X].ssp``.

    The twin's path beside ``ssp`` (whether it exists or not); None for a package of another name, or
    one that already is a realistic-actuator package (``EHSForceControlHF...``).
    """
    ssp = Path(ssp)
    stem, base = ssp.stem, "EHSForceControl"
    if not stem.startswith(base) or stem.startswith(base + "HF"):
        return None
    return ssp.with_name(f"{base}HF{stem[len(base):]}{ssp.suffix}")


def _realistic_package(ssp: Path, hf) -> Path | None:
    """The package of the realistic-actuator cases: ``hf`` True → the twin (it must exist), False → none, a path."""
    if hf is False or hf is None:
        return None
    if hf is not True:
        if not Path(hf).is_file():
            raise TuningError(f"--hf {hf}: no such SSP file")
        return Path(hf)
    twin = hf_package(ssp)
    if twin is None:
        if Path(ssp).stem.startswith("EHSForceControlHF"):
            return None  # the package is the realistic actuator: its own cases are
        raise TuningError(f"{Path(ssp).name}: no realistic-actuator package is known for this name; name one "
                          "with --hf SSP, or tune without those cases with --no-hf")
    if not twin.is_file():
        raise TuningError(f"{Path(ssp).name}: its realistic-actuator package {twin} does not exist; build it "
                          "(python build_fmu.py), name another with --hf SSP, or tune without it with --no-hf")
    return twin


def _draws(ssp, count: int, seed: int, fraction: float, skip: int = 0) -> list[dict]:
    """The perturbed plants ``skip`` … ``skip + count - 1`` of ``ehsfmu robustness``'s draws with ``seed``."""
    from .robustness import PERTURBED
    from .sweep import build_study

    if not count:
        return []
    study = build_study(ssp, DRAW_SCENARIO, monte_carlo=skip + count, seed=seed,
                        perturbations=[(f"plant.{name}", fraction) for name in PERTURBED])
    return study.runs[skip:]


def draw_cases(ssp, draws: int = DEFAULT_DRAWS, seed: int = 0, fraction: float = DRAW_FRACTION) -> list[Case]:
    """``draws`` perturbed plants on :data:`DRAW_SCENARIO`: the draws of ``ehsfmu robustness`` with the same seed."""
    if draws < 0:
        raise TuningError(f"--draws {draws}: allowed range >= 0")
    return [Case(f"draw {index}", Path(ssp), DRAW_SCENARIO, run)
            for index, run in enumerate(_draws(ssp, draws, seed, fraction))]


def noise_seed(index: int, seed: int = 0, holdout: bool = False) -> int:
    """The sensor's noise seed of case ``index`` under the optimizer's ``seed``: distinct for every case, the
    hold-out's (``holdout``) distinct from the tuning cases', within the sensor's range 0 … 2**31 - 1."""
    value = 1 + index + (HOLDOUT_NOISE_OFFSET if holdout else 0) + NOISE_SEEDS_PER_SEED * seed
    return value % (2 ** 31 - 1)


def with_sensor(cases, sensor: str | None, seed: int = 0, holdout: bool = False) -> list[Case]:
    """``cases`` with the named sensor condition's settings, each case its own noise seed (:func:`noise_seed`).

    The settings come before a case's own values. The design's told σ and delay
    (``controller.sensor_noise``, ``controller.measurement_delay``) are set where the controller has
    them. None: the cases unchanged. A :class:`TuningError` for an unknown name or a package without
    a ``sensor`` component.
    """
    from .sensors import sensor_condition

    cases = list(cases)
    if sensor is None:
        return cases
    try:
        condition = sensor_condition(sensor)
    except ValueError as error:
        raise TuningError(f"--sensor {sensor}: {error}") from None
    out = []
    for index, case in enumerate(cases):
        keys = {tunable.key for tunable in prepared(case.ssp, None).tunables}
        if "sensor.noise_std" not in keys:
            raise TuningError(f"--sensor {sensor}: {case.ssp.name} has no sensor component (build the packages "
                              "with the load cell between the plant and the controller)")
        settings = condition.settings(noise_seed(index, seed, holdout),
                                      tell_controller="controller.sensor_noise" in keys)
        out.append(Case(case.name, case.ssp, case.scenario, {**settings, **case.overrides}))
    return out


def default_cases(ssp, draws: int = DEFAULT_DRAWS, seed: int = 0, hf=True, sensor: str | None = None) -> list[Case]:
    """The default cases of ``ehsfmu tune`` (module docstring).

    Parameters
    ----------
    ssp : path
        The package to tune.
    draws, seed : int
        The number of perturbed plants and the seed of their draws (and of the sensor's noise seeds).
    hf : bool or path
        True: the realistic-actuator cases on :func:`hf_package` (:class:`TuningError` if it is
        missing); False: none; a path: that package.
    sensor : str, optional
        A named sensor condition (:data:`ehsfmu.studies.sensors.SENSOR_CONDITIONS`) in every case
        (:func:`with_sensor`); None: the packages' own sensor settings.
    """
    ssp = Path(ssp)
    cases = [Case(scenario, ssp, scenario) for scenario in SCENARIOS]
    twin = _realistic_package(ssp, hf)
    if twin is not None:
        cases += [Case(f"HF {scenario}", twin, scenario) for scenario in HF_SCENARIOS]
    return with_sensor(cases + draw_cases(ssp, draws, seed), sensor, seed)


def holdout_cases(ssp, count: int = DEFAULT_HOLDOUT, seed: int = 0, after: int = DEFAULT_DRAWS,
                  sensor: str | None = None, fraction: float = DRAW_FRACTION) -> list[Case]:
    """The hold-out: ``count`` perturbed plants on :data:`DRAW_SCENARIO` that the tuning never sees.

    The robustness draws ``after`` … ``after + count - 1`` of ``seed`` (``after``: the tuning's
    ``--draws``), so the tuning's draws and these never coincide; under a ``sensor``, noise seeds
    apart from the tuning cases' (:func:`noise_seed`).
    """
    if count < 0:
        raise TuningError(f"--holdout {count}: allowed range >= 0")
    if after < 0:
        raise TuningError(f"--draws {after}: allowed range >= 0")
    cases = [Case(f"hold-out {index}", Path(ssp), DRAW_SCENARIO, run)
             for index, run in enumerate(_draws(ssp, count, seed, fraction, skip=after))]
    return with_sensor(cases, sensor, seed, holdout=True)


# ---- what a case allows -------------------------------------------------------------------------


def _case_values(case: Case, fixed: dict | None) -> dict:
    """Every parameter of the case's components as its runs use them (before any tuned value), by ``component.name``."""
    system = prepared(case.ssp, case.scenario)
    values = {tunable.key: tunable.value for tunable in system.tunables}
    values.update(system.check(case.parameters(fixed)))
    return values


def _component(values: dict, component: str, case: Case) -> dict:
    found = {key.split(".", 1)[1]: value for key, value in values.items() if key.split(".", 1)[0] == component}
    if not found:
        raise TuningError(f"{case.ssp.name}: no component {component!r}, which the reference's need is computed from")
    return found


@functools.lru_cache(maxsize=256)
def _inversion_variation(reference, actuator, window: float, stop: float, step: float) -> float:
    from .robustness import inversion_total_variation

    return inversion_total_variation(reference, actuator, window=window, stop=stop, step=step)[0]


def reference_need(case: Case, step: float | None = None, stop: float | None = None,
                   window: float = DEFAULT_WINDOW, fixed: dict | None = None) -> float:
    """The reference's need on ``case``: the total variation after ``window`` of the voltage inverting the model.

    The voltage that makes the model (4) with the case's actuator parameters (its scenario, ``fixed``,
    its own values: a perturbed plant's, or the realistic actuator's) track the case's reference
    exactly, sampled on the grid of the case's runs (``step`` and ``stop``, default the package's): the
    scale to read the valve's travel against (with a perfect sensor).
    """
    from ..models.parameters import ActuatorParameters, ReferenceParameters
    from .scenarios import dataclass_with

    values = _case_values(case, fixed)
    reference = dataclass_with(ReferenceParameters, _component(values, "reference", case))
    actuator = dataclass_with(ActuatorParameters, _component(values, "plant", case))
    grid = prepared(case.ssp, case.scenario).grid(step, stop)
    return _inversion_variation(reference, actuator, float(window), grid.stop, grid.h)


def valve_limit(case: Case, fixed: dict | None = None) -> float:
    """The valve's input range [V] on ``case``: ``plant.valve_input_range`` (realistic actuator), else ``Vmax``."""
    values = _case_values(case, fixed)
    for key in ("plant.valve_input_range", "plant.Vmax"):
        if key in values:
            return float(values[key])
    raise TuningError(f"{case.ssp.name}: the plant has neither valve_input_range nor Vmax, the valve's input range")


@dataclass(frozen=True)
class CaseRun:
    """A case at one communication step, with the limits its runs are held to."""

    case: Case
    step: float
    stop: float
    need: float
    valve_limit: float


def plan_runs(cases, steps=(None,), stop: float | None = None, window: float = DEFAULT_WINDOW,
              fixed: dict | None = None) -> list[CaseRun]:
    """Every case at every step (None: the package's), with its limits; the step-major order of the tables."""
    runs = []
    for step in steps:
        for case in cases:
            grid = prepared(case.ssp, case.scenario).grid(step, stop)
            if grid.stop <= window:
                raise TuningError(f"--stop {grid.stop:g}: the run must end after the window starts at {window:g} s")
            runs.append(CaseRun(case, grid.h, grid.stop, reference_need(case, grid.h, grid.stop, window, fixed),
                                valve_limit(case, fixed)))
    return runs


# ---- one run, and the metrics of a point --------------------------------------------------------


class _FiniteCheck:
    """A sink that notes whether the force and the voltage stayed finite (max and sums would hide a NaN)."""

    def __init__(self, names=("plant.F", "controller.Vin")):
        self.names, self.finite = names, True

    def open(self, columns) -> None:
        self._index = [list(columns).index(name) for name in self.names]

    def consume(self, steps, rows) -> None:
        if self.finite and len(rows):
            self.finite = bool(np.isfinite(rows[:, self._index]).all())

    def close(self) -> None:
        pass


def _failed(error: str) -> dict:
    return {**{name: math.nan for name in _METRICS}, "status": "failed", "error": " ".join(error.split())}


def run_case(ssp, scenario: str, parameters: dict, step: float, stop: float, window: float = DEFAULT_WINDOW,
             limit: float | None = None, package: bytes | None = None) -> dict:
    """One run on this process's prepared package: max |e| and TV(Vin) after ``window``, peak |Vin| over the run
    and after the window, the share of samples after it at the valve's ``limit`` [V], status.

    Never raises for a run that fails: its status is ``failed`` with the error. ``package``: the
    package's bytes (a dask worker, which may not see the file).
    """
    from ..cosim.master import CoSimulationError, ParameterError
    from ..cosim.ssp import SspError
    from .metrics import MetricsSink

    try:
        system = prepared(ssp, scenario, package)
        grid = system.grid(step, stop)
        metrics, finite = MetricsSink(window=window, limit=limit), _FiniteCheck()
        system.run(parameters=dict(parameters), step=step, stop=stop, output_interval=grid.n * grid.h,
                   sinks=[metrics, finite])
        if not finite.finite:
            return _failed("non-finite force or voltage")
        result = metrics.metrics
    except (CoSimulationError, ParameterError, SspError, ValueError, ArithmeticError) as error:
        return _failed(str(error))
    return {**{name: getattr(result, name) for name in _METRICS}, "status": "ok", "error": ""}


def _guarded_run(args) -> dict:
    try:
        return quietly(run_case, *args)
    except Exception as error:  # an outcome, not the end of the tuning
        return _failed(f"{type(error).__name__}: {error}")


def _over(value: float, limit: float) -> bool:
    """``value`` above ``limit`` by more than rounding (a voltage clipped at the limit is within it)."""
    return value > limit * (1.0 + 1e-12)


@dataclass(frozen=True)
class CaseResult:
    """The metrics of one case at one step, and whether they meet the constraints."""

    run: CaseRun
    max_error: float
    total_variation_vin: float
    peak_vin: float
    steady_peak_vin: float
    saturated_share: float
    status: str
    error: str = ""

    @property
    def chatters(self) -> bool:
        """:func:`ehsfmu.studies.metrics.chatters`: some sample after the window at the valve's limit."""
        return self.status == "ok" and self.saturated_share > 0.0

    @property
    def violations(self) -> list[str]:
        """Why the run does not meet the constraints (empty if it does), one phrase each."""
        if self.status != "ok":
            return [f"fails ({self.error})"]
        found = []
        if self.chatters:
            found.append(f"chatters ({100.0 * self.saturated_share:.3g} % of the samples after the window at "
                         f"±{self.run.valve_limit:g} V; TV(Vin) {self.total_variation_vin:.4g} V)")
        if _over(self.peak_vin, self.run.valve_limit):
            found.append(f"exceeds the valve (peak |Vin| {self.peak_vin:.4g} V > {self.run.valve_limit:g} V)")
        return found

    @property
    def feasible(self) -> bool:
        return not self.violations

    @property
    def violation(self) -> float:
        """0 when feasible; :data:`FAILURE_VIOLATION` for a failure; else the share of samples at the limit after
        the window (0-1) and the log of each excess of a peak over the valve's limit (before and after it)."""
        if self.status != "ok":
            return FAILURE_VIOLATION
        limit = self.run.valve_limit
        excess = sum(math.log(value / limit) for value in (self.peak_vin, self.steady_peak_vin) if _over(value, limit))
        return (self.saturated_share if self.chatters else 0.0) + excess


@dataclass(frozen=True)
class Evaluation:
    """One point (its parameters) on every case run: the results, the worst max |e|, feasibility."""

    parameters: dict
    results: tuple
    planned: int | None = None  # the case runs planned; fewer results: an early-stopped partial evaluation

    @property
    def complete(self) -> bool:
        return self.planned is None or len(self.results) == self.planned

    @property
    def feasible(self) -> bool:
        return all(result.feasible for result in self.results)

    @property
    def worst_result(self) -> CaseResult:
        """The case run with the largest max |e| (a failed one, whose max |e| is unknown, first)."""
        return max(self.results, key=lambda r: math.inf if r.status != "ok" else r.max_error)

    @property
    def worst(self) -> float:
        """The worst max |e| after the window over the case runs [N]; inf if a run failed."""
        result = self.worst_result
        return math.inf if result.status != "ok" else result.max_error

    @property
    def violation(self) -> float:
        return sum(result.violation for result in self.results)

    @property
    def energy(self) -> float:
        """What the optimizer minimizes: the worst max |e| if feasible, else above every feasible point's."""
        if self.feasible:
            return min(self.worst, 0.5 * INFEASIBLE)
        return INFEASIBLE + self.violation


# ---- where the runs go ------------------------------------------------------------------------


class Runner:
    """Where the runs go: this process (``workers`` 1), local worker processes, or a dask scheduler.

    The local workers are forked at the first batch and kept until :meth:`close`, so each prepares
    each package once and resets its instances between runs. ``scheduler``: the address of a
    dask.distributed scheduler (or a ``Client``); its workers must run one task at a time
    (``--nthreads 1``). ``bar``: a progress bar, advanced by one per finished run.
    """

    def __init__(self, workers: int = 1, scheduler=None, bar=None):
        self.workers, self.scheduler, self.bar = int(workers), scheduler, bar
        self._pool = self._client = None
        self._packages: dict = {}
        self.runs = 0  # runs done (a cancelled one not counted)

    def __enter__(self) -> "Runner":
        return self

    def __exit__(self, kind, error, traceback) -> None:
        self.close(interrupted=kind is not None and issubclass(kind, KeyboardInterrupt))

    def run(self, tasks: list[tuple], groups=None, give_up=None) -> list[dict | None]:
        """The outcomes of ``tasks`` (the arguments of :func:`run_case` without ``package``), in task order.

        Early stop: ``groups[i]`` is the group of task i (a point's runs); after each outcome of a
        group, ``give_up(group, outcomes)`` gets the group's ``{task index: outcome}`` so far, and
        True cancels the group's tasks not yet started (their outcome None; one already running
        finishes and is kept).
        """
        stopper = _Stopper(groups, give_up)
        if self.scheduler is not None:
            outcomes = self._run_on_dask(tasks, stopper)
        elif self.workers <= 1:
            outcomes = {}
            for index, task in enumerate(tasks):
                if not stopper.stopped(index):
                    outcomes[index] = self._done(_guarded_run(task))
                    stopper.note(index, outcomes[index])
        else:
            outcomes = self._run_on_pool(tasks, stopper)
        return [outcomes.get(index) for index in range(len(tasks))]

    def _done(self, outcome):
        self.runs += 1
        if self.bar is not None:
            self.bar.update(1)
        return outcome

    def _collect(self, futures: dict, as_completed, stopper) -> dict:
        """The outcomes of ``futures`` (``{future: task index}``) as they finish; a group given up, cancelled."""
        by_index = {index: future for future, index in futures.items()}
        outcomes = {}
        for future in as_completed(futures):
            if future.cancelled():
                continue
            try:
                outcome = future.result()
            except Exception as error:  # a worker that died, or a task the scheduler lost
                outcome = _failed(f"worker failed: {type(error).__name__}: {error}")
            index = futures[future]
            outcomes[index] = self._done(outcome)
            for other in stopper.note(index, outcome):
                by_index[other].cancel()
        return outcomes

    def _run_on_pool(self, tasks, stopper) -> dict:
        from concurrent.futures import as_completed

        if self._pool is None:
            self._pool = fork_pool(self.workers)
        futures = {self._pool.submit(_guarded_run, task): index for index, task in enumerate(tasks)}
        return self._collect(futures, as_completed, stopper)

    def _run_on_dask(self, tasks, stopper) -> dict:
        from distributed import Client, as_completed

        if self._client is None:
            self._client = self.scheduler if isinstance(self.scheduler, Client) else Client(self.scheduler)
        futures = {}
        for index, (ssp, *rest) in enumerate(tasks):
            if ssp not in self._packages:
                self._packages[ssp] = self._client.scatter(Path(ssp).read_bytes(), broadcast=True)
            futures[self._client.submit(run_case, Path(ssp).name, *rest, self._packages[ssp], pure=False)] = index
        return self._collect(futures, as_completed, stopper)

    def close(self, interrupted: bool = False) -> None:
        """Stop the local workers (at once if ``interrupted``) and the dask client this runner opened."""
        if self._pool is not None:
            if interrupted:
                processes = list((getattr(self._pool, "_processes", None) or {}).values())
                self._pool.shutdown(wait=False, cancel_futures=True)
                for process in processes:
                    process.terminate()
            else:
                self._pool.shutdown(wait=True)
            self._pool = None
        if self._client is not None and self._client is not self.scheduler:
            self._client.close()
        self._client = None


class _Stopper:
    """The early stop of :meth:`Runner.run`: which tasks' groups were given up."""

    def __init__(self, groups, give_up):
        self.groups, self.give_up = groups, give_up
        self.given_up: set = set()
        self.outcomes: dict = {}

    def stopped(self, index: int) -> bool:
        return self.give_up is not None and self.groups[index] in self.given_up

    def note(self, index: int, outcome) -> list[int]:
        """Note the outcome of task ``index``; the tasks to cancel if its group is given up now."""
        if self.give_up is None:
            return []
        group = self.groups[index]
        done = self.outcomes.setdefault(group, {})
        done[index] = outcome
        if group in self.given_up or not self.give_up(group, done):
            return []
        self.given_up.add(group)
        return [other for other, g in enumerate(self.groups) if g == group and other not in done]


def _case_result(run: CaseRun, outcome: dict) -> CaseResult:
    return CaseResult(run, *(outcome[name] for name in _METRICS), outcome["status"], outcome["error"])


def _point_results(runs: list[CaseRun], points: list[dict], runner: Runner, fixed: dict | None, window: float,
                   targets=None, prior=None) -> list[dict]:
    """``{position in runs: CaseResult}`` of each point of ``points`` on ``runs``, all runs in one batch on ``runner``.

    Early stop: with ``targets`` (one energy per point), a point's runs not yet started are cancelled
    once the energy of its results (with its ``prior`` results, a tuple per point) exceeds its target;
    it then lacks those positions.
    """
    tasks = [(str(run.case.ssp), run.case.scenario, run.case.parameters(fixed, point), run.step, run.stop, window,
              run.valve_limit) for point in points for run in runs]
    groups = [index for index in range(len(points)) for _ in runs]
    prior = prior or [()] * len(points)
    give_up = None
    if targets is not None and not all(math.isinf(target) for target in targets):
        def give_up(group, done):
            results = tuple(_case_result(runs[i - group * len(runs)], outcome) for i, outcome in done.items())
            return Evaluation(points[group], (*prior[group], *results)).energy > targets[group]
    outcomes = runner.run(tasks, groups, give_up)
    return [{position: _case_result(run, outcome)
             for position, (run, outcome) in enumerate(zip(runs, outcomes[index * len(runs):(index + 1) * len(runs)]))
             if outcome is not None} for index in range(len(points))]


def _evaluate_points(runs: list[CaseRun], points: list[dict], runner: Runner, fixed: dict | None,
                     window: float) -> list[Evaluation]:
    """Every point of ``points`` (tuned values) on every case run, all runs in one batch on ``runner``."""
    return [Evaluation(dict(point), tuple(results[i] for i in range(len(runs))), len(runs))
            for point, results in zip(points, _point_results(runs, points, runner, fixed, window))]


def evaluate(cases, overrides: dict | None = None, steps=(None,), stop: float | None = None,
             window: float = DEFAULT_WINDOW, fixed: dict | None = None, workers: int = 1, scheduler=None,
             draws: int = DEFAULT_DRAWS, seed: int = 0, hf=True, sensor: str | None = None) -> Evaluation:
    """``overrides`` on every case at every step: the metrics per case run, the worst max |e|, feasibility.

    Parameters
    ----------
    cases : path or list of Case
        The cases; a package's path stands for its :func:`default_cases` (``draws``, ``seed``, ``hf``,
        ``sensor``).
    overrides : dict
        The values under test, ``{"component.name": value}``, applied over each case's own.
    steps : sequence of float or None
        Communication steps (None: the package's).
    fixed : dict
        Values applied before each case's own (``--set``); they also set the cases' limits.
    """
    if isinstance(cases, (str, Path)):
        cases = default_cases(cases, draws, seed, hf, sensor)
    runs = plan_runs(cases, steps, stop, window, fixed)
    with Runner(workers, scheduler) as runner:
        return _evaluate_points(runs, [dict(overrides or {})], runner, fixed, window)[0]


# ---- the search -------------------------------------------------------------------------------


@dataclass(frozen=True)
class Bound:
    """The range of one tuned (Real) parameter; searched on log10 when ``low > 0`` and ``high / low >= 100``."""

    name: str
    low: float
    high: float

    @property
    def log(self) -> bool:
        return self.low > 0.0 and self.high / self.low >= LOG_RATIO

    @property
    def search_range(self) -> tuple[float, float]:
        """The range in the optimizer's coordinate."""
        return (math.log10(self.low), math.log10(self.high)) if self.log else (self.low, self.high)

    def value(self, coordinate: float) -> float:
        """The parameter's value at the optimizer's ``coordinate``, within [low, high]."""
        value = 10.0 ** float(coordinate) if self.log else float(coordinate)
        return min(max(value, self.low), self.high)


def parse_bound(text: str) -> Bound:
    """``COMPONENT.NAME=LOW:HIGH`` → a :class:`Bound`; :class:`TuningError` (one line) for any other form."""
    name, sep, span = text.partition("=")
    name = name.strip()
    low_text, colon, high_text = span.partition(":")
    component, dot, variable = name.partition(".")
    expected = f"--param {text!r}: expected COMPONENT.NAME=LOW:HIGH"
    if not (sep and colon and dot and component and variable):
        raise TuningError(expected)
    try:
        low, high = float(low_text), float(high_text)
    except ValueError:
        raise TuningError(f"{expected} with LOW and HIGH numbers") from None
    if not (math.isfinite(low) and math.isfinite(high) and low < high):
        raise TuningError(f"{expected} with finite LOW < HIGH (got {low_text.strip()}:{high_text.strip()})")
    return Bound(name, low, high)


def _check_bounds(bounds, cases, fixed: dict | None) -> None:
    """Every tuned name is a Real parameter of every case's package, both ends allowed; names not repeated."""
    from ..cosim.master import ParameterError

    names = [bound.name for bound in bounds]
    if not bounds:
        raise TuningError("nothing to tune: give at least one --param COMPONENT.NAME=LOW:HIGH")
    if len(set(names)) != len(names):
        raise TuningError(f"--param: a parameter is given twice ({', '.join(names)})")
    for ssp in dict.fromkeys(case.ssp for case in cases):
        system = prepared(ssp, None)
        kinds = {tunable.key: tunable.type for tunable in system.tunables}
        try:
            system.check(dict(fixed or {}))
        except ParameterError as error:
            raise TuningError(f"--set ({ssp.name}) {error}") from None
        for bound in bounds:
            kind = kinds.get(bound.name, "Real")  # an unknown name: the check below names it
            if kind != "Real":
                article = "an" if kind[0] in "AEIOU" else "a"
                raise TuningError(f"--param {bound.name}: {article} {kind} parameter; only Real ones are tuned")
            try:
                system.check({bound.name: bound.low})
                system.check({bound.name: bound.high})
            except ParameterError as error:
                raise TuningError(f"--param ({ssp.name}) {error}") from None


def _population(trials: int, parameters: int) -> tuple[int, int]:
    """scipy's ``popsize`` and ``maxiter`` for at most ``trials`` points: popsize × parameters × (maxiter + 1)."""
    popsize = max(1, min(POPULATION_PER_PARAMETER, trials // parameters))
    members = max(5, popsize * parameters)
    if trials < members:
        raise TuningError(f"--trials {trials}: allowed >= {members} (one population of {parameters} parameter"
                          f"{'s' if parameters > 1 else ''})")
    return popsize, trials // members - 1


def converged(energies: np.ndarray, tol: float = CONVERGENCE_TOLERANCE) -> bool:
    """scipy's convergence test, :math:`\\sigma(E) \\le tol\\,|\\bar E|`, where every member is feasible.

    A population with an infeasible member has not converged: the search spends its budget of trials
    looking for feasible points. scipy's test on the energies themselves would stop a population
    that differs only in its violations at once (their spread is tiny beside :data:`INFEASIBLE`),
    after one generation.
    """
    if not (energies < INFEASIBLE).all():
        return False
    return bool(np.std(energies) <= tol * abs(np.mean(energies)))


class _Search:
    """The optimizer's objective: a generation's points evaluated at once, every full evaluation kept.

    Screening (``screen``): with ``updating="deferred"`` the trial of member i replaces member i only
    if its energy is at most member i's (the targets, from scipy's callback; for the first generation
    the initial population's largest). A trial is first run on the few case runs that bind the best
    point so far (:meth:`binding`); if it is already worse than its target there, it is rejected
    whatever the other cases give, and its energy on those runs (a lower bound of the whole one) is
    what the optimizer sees. Every point that enters the population is run on every case, so the
    search is the one without screening, at a fraction of the runs.
    """

    def __init__(self, runs, bounds, fixed, window, runner, screen: bool = True, bar=None, early_stop: bool = True):
        self.runs, self.bounds, self.fixed, self.window, self.runner = runs, bounds, fixed, window, runner
        self.screen, self.bar, self.targets, self.best = screen, bar, None, None
        self.early_stop = early_stop
        self.evaluations: dict = {}
        self.trials = 0

    def point(self, coordinates) -> dict:
        return {bound.name: bound.value(c) for bound, c in zip(self.bounds, coordinates)}

    def observe(self, intermediate_result) -> bool:
        """scipy's callback after each generation: the population's energies, the next trials' targets.

        Returns whether the search has converged (:func:`converged`), which scipy's own test cannot
        tell where every member is infeasible.
        """
        self.targets = np.array(intermediate_result.population_energies, dtype=float)
        return converged(self.targets)

    def energies(self, population: np.ndarray) -> np.ndarray:
        """scipy's vectorized objective: ``population`` of shape (parameters, members)."""
        points = [self.point(column) for column in np.atleast_2d(population).T]
        self.trials += len(points)
        targets = self.targets if self.screen and self.targets is not None and len(self.targets) == len(points) \
            else [math.inf] * len(points)
        energies = np.array([evaluation.energy for evaluation in self.evaluate(points, targets)])
        if self.targets is None:  # the initial population: the first trials face members at most this high
            self.targets = np.full(len(points), energies.max())
        if self.bar is not None:
            self.bar.update(len(points))
        return energies

    def evaluate(self, points: list[dict], targets=None) -> list[Evaluation]:
        """The evaluations of ``points``: on every case run, or on the binding ones if worse than its target there."""
        targets = [math.inf] * len(points) if targets is None else targets
        pending: dict = {}
        for point, target in zip(points, targets):
            if _key(point) not in self.evaluations:
                pending[_key(point)] = (point, max(target, pending.get(_key(point), (None, -math.inf))[1]))
        rejected, kept = self._screened([point for point, _ in pending.values()], [t for _, t in pending.values()])
        rejected.update(self._run_fully([(point, target) for key, (point, target) in pending.items()
                                         if key not in rejected], kept))
        return [self.evaluations.get(_key(point)) or rejected[_key(point)] for point in points]

    def binding(self) -> list[int]:
        """The case runs that bind the best point so far: its two largest max |e|, its two steady peaks of |Vin|
        nearest the valve's limit."""
        if self.best is None or not self.screen:
            return []
        results = self.best.results

        def error(i):
            return math.inf if results[i].status != "ok" else results[i].max_error

        def margin(i):
            result = results[i]
            return math.inf if result.status != "ok" else result.steady_peak_vin / result.run.valve_limit

        indices = range(len(results))
        chosen = sorted(dict.fromkeys(sorted(indices, key=error, reverse=True)[:2] +
                                      sorted(indices, key=margin, reverse=True)[:2]))
        return chosen if len(chosen) < len(results) else []

    def _results(self, points, indices, targets=None, prior=None) -> list[dict]:
        """``{run index: CaseResult}`` of each point on the case runs ``indices``, in one batch; with ``targets``,
        early-stopped (:func:`_point_results`)."""
        if not points or not indices:
            return [{} for _ in points]
        subset = [self.runs[i] for i in indices]
        return [{indices[position]: result for position, result in results.items()}
                for results in _point_results(subset, points, self.runner, self.fixed, self.window, targets, prior)]

    def _worst_first(self, indices) -> list[int]:
        """``indices`` ordered by the best point's max |e| on them, largest (or failed) first: the runs most
        likely to show a trial worse than its target come first, for the early stop."""
        if self.best is None:
            return list(indices)
        results = self.best.results
        return sorted(indices, key=lambda i: -math.inf if results[i].status != "ok" else -results[i].max_error)

    def _screened(self, points, targets) -> tuple[dict, dict]:
        """The points worse than their target on the binding case runs (``{key: partial Evaluation}``), and the
        binding runs' results of the others (``{key: {run index: CaseResult}}``)."""
        indices = self.binding()
        if not indices or all(math.isinf(target) for target in targets):
            return {}, {}
        rejected, kept = {}, {}
        for point, target, results in zip(points, targets, self._results(points, indices)):
            partial = Evaluation(dict(point), tuple(results[i] for i in indices))
            if partial.energy > target:
                rejected[_key(point)] = partial
            else:
                kept[_key(point)] = results
        return rejected, kept

    def _run_fully(self, pending, kept: dict) -> dict:
        """Run the points of ``pending`` (``(point, target)`` pairs) on every case run they have no result of
        (``kept``); keep the evaluations of those that ran on every case. With the early stop, a point whose
        runs so far exceed its target stops there: ``{key: partial Evaluation}`` of those."""
        every = range(len(self.runs))
        points = [point for point, _ in pending]
        stop_at = {_key(point): target for point, target in pending} if self.early_stop else {}
        screened = [point for point in points if _key(point) in kept]
        fresh = [point for point in points if _key(point) not in kept]
        rest = self._worst_first([i for i in every if i not in next(iter(kept.values()), {})])
        found = {}
        for group, indices in ((screened, rest), (fresh, self._worst_first(every))):
            targets = [stop_at.get(_key(point), math.inf) for point in group] if stop_at else None
            prior = [tuple(kept.get(_key(point), {}).values()) for point in group]
            for point, results in zip(group, self._results(group, list(indices), targets, prior)):
                found[_key(point)] = {**kept.get(_key(point), {}), **results}
        stopped = {}
        for point in points:
            results = found[_key(point)]
            if len(results) < len(self.runs):
                stopped[_key(point)] = Evaluation(dict(point), tuple(results[i] for i in every if i in results),
                                                  len(self.runs))
                continue
            evaluation = Evaluation(dict(point), tuple(results[i] for i in every))
            self.evaluations[_key(point)] = evaluation
            if self.best is None or evaluation.energy < self.best.energy:
                self.best = evaluation
        return stopped


def _key(point: dict) -> tuple:
    return tuple(point.items())


def _rounded(value: float, digits: int, bound: Bound) -> float:
    return min(max(float(f"{value:.{digits}g}"), bound.low), bound.high)


def _reported(search: _Search, best: dict) -> Evaluation:
    """The best point at :data:`DIGITS` significant digits, more if the rounding made it infeasible; evaluated."""
    exact = search.evaluate([best])[0]
    for digits in (DIGITS, 9, 12, 17):
        point = {bound.name: _rounded(best[bound.name], digits, bound) for bound in search.bounds}
        evaluation = search.evaluate([point])[0]
        if evaluation.feasible or not exact.feasible:
            return evaluation
    return exact


def _candidates(search: _Search, first: dict, count: int) -> list[dict]:
    """The optimizer's point ``first``, then the search's next best points that meet the constraints, by energy."""
    ranked = sorted((e for e in search.evaluations.values() if e.feasible), key=lambda e: e.energy)
    out = [dict(first)]
    for evaluation in ranked:
        if len(out) >= count:
            break
        if _key(evaluation.parameters) not in {_key(point) for point in out}:
            out.append(dict(evaluation.parameters))
    return out


def _held_out(search: _Search, solution: dict, holdout_runs, count: int):
    """The reported point and its hold-out evaluation: the first of :func:`_candidates` that meets the constraints
    on the tuning cases and the hold-out; if none does, the first candidate's (hold-out None where it breaks the
    constraints on the tuning cases already)."""
    fallback = None
    for candidate in _candidates(search, solution, count):
        evaluation, held = _reported(search, candidate), None
        if evaluation.feasible:
            held = _evaluate_points(holdout_runs, [evaluation.parameters], search.runner, search.fixed,
                                    search.window)[0]
            if held.feasible:
                return evaluation, held
        if fallback is None:
            fallback = (evaluation, held)
    return fallback


@dataclass(frozen=True)
class TuningResult:
    """What :func:`tune` found: the reported point on every case run, and how it was searched.

    ``holdout``: the reported point on the hold-out's case runs (None without a hold-out); ``runs``:
    the runs done (cancelled ones not counted).
    """

    evaluation: Evaluation
    fixed: dict
    cases: tuple
    steps: tuple
    bounds: tuple
    trials: int
    seed: int
    holdout: Evaluation | None = None
    runs: int = 0

    @property
    def best(self) -> dict:
        """The tuned values as reported (rounded), ``{"component.name": value}``."""
        return dict(self.evaluation.parameters)

    @property
    def settings(self) -> dict:
        """``--set`` values and the tuned ones: what the pasteable line and the SSV carry."""
        return {**self.fixed, **self.best}

    @property
    def feasible(self) -> bool:
        """The reported point meets every constraint on the tuning cases, and on the hold-out if there is one."""
        return self.evaluation.feasible and (self.holdout is None or self.holdout.feasible)

    def arguments(self) -> str:
        return " ".join(f"--set {key}={_text(value)}" for key, value in self.settings.items())

    def scope(self) -> str:
        steps = ", ".join(f"{step:g}" for step in self.steps)
        return f"over {len(self.cases)} cases at h = {steps} s"

    def holdout_summary(self) -> str:
        """``hold-out: N cases, worst max |e| X N, every constraint met`` (or how many case runs break them)."""
        if self.holdout is None:
            return ""
        broken = [r for r in self.holdout.results if not r.feasible]
        verdict = "every constraint met" if not broken else f"{len(broken)} case runs break the constraints"
        cases = len({r.run.case.name for r in self.holdout.results})
        return f"hold-out: {cases} cases, worst max |e| {self.holdout.worst:.6g} N, {verdict}"

    def line(self) -> str:
        """``best: --set ... (worst max |e| X N over K cases at h = H s[; hold-out: ...])``: the pasteable last line."""
        held = f"; {self.holdout_summary()}" if self.holdout is not None else ""
        return f"best: {self.arguments()} (worst max |e| {self.evaluation.worst:.6g} N {self.scope()}{held})"

    def infeasible_message(self, shown: int = 3) -> str:
        """One line: no feasible point, and where the least infeasible one breaks the constraints (on the
        tuning cases, or else on the hold-out)."""
        on_holdout = self.evaluation.feasible and self.holdout is not None
        broken = [r for r in (self.holdout if on_holdout else self.evaluation).results if not r.feasible]
        where = "; ".join(f"{r.run.case.name} at h = {r.run.step:g} s {' and '.join(r.violations)}"
                          for r in broken[:shown])
        more = f"; and {len(broken) - shown} more" if len(broken) > shown else ""
        if on_holdout:
            return (f"infeasible on the hold-out: none of the best points of {self.trials} trials {self.scope()} "
                    f"meets the constraints on the {len(self.holdout.results)} hold-out case runs; the best, "
                    f"{self.arguments()}, breaks them on {len(broken)}: {where}{more}")
        return (f"infeasible: no point of {self.trials} trials meets the constraints {self.scope()}; the least "
                f"infeasible, {self.arguments()}, breaks them on {len(broken)} case runs: {where}{more}")


def tune(cases, bounds, steps=(None,), fixed: dict | None = None, seed: int = 0, trials: int = DEFAULT_TRIALS,
         stop: float | None = None, window: float = DEFAULT_WINDOW, workers: int = 1, scheduler=None,
         progress_stream=None, screen: bool = True, holdout=None, early_stop: bool = True,
         holdout_candidates: int = HOLDOUT_CANDIDATES) -> TuningResult:
    """Minimize the worst max |e| over every case at every step, under the constraints (module docstring).

    Parameters
    ----------
    cases : list of Case
        The cases (:func:`default_cases`).
    bounds : list of Bound
        The tuned parameters and their ranges (:func:`parse_bound`).
    steps : sequence of float or None
        Communication steps; every case runs at each (None: the package's).
    fixed : dict
        ``--set`` values, applied before each case's own and the tuned ones.
    seed : int
        The optimizer's seed: the same seed, cases and budget give the same result.
    trials : int
        At most this many points are evaluated by the optimizer (the reported one is run once more
        at its printed digits).
    workers, scheduler
        Local worker processes, or a dask.distributed scheduler's address (:class:`Runner`).
    progress_stream
        Where the progress bar goes when it is a terminal (default stderr).
    screen : bool
        Run a trial on the binding cases first and skip the others when it is already rejected
        (:class:`_Search`); the same result either way, in fewer runs.
    holdout : list of Case, optional
        Cases never tuned on (:func:`holdout_cases`), run at every step for the best point: one that
        breaks a constraint there is not returned; the next best (up to ``holdout_candidates``
        points of the search) that holds is, or the result is infeasible.
    early_stop : bool
        Cancel a trial's remaining runs once it is worse than its target (module docstring); the
        same result either way, in fewer runs.

    Returns
    -------
    TuningResult
        Its ``evaluation`` is the reported point's; check ``feasible``.
    """
    from scipy.optimize import differential_evolution

    from .progress import progress_bar

    cases, bounds, holdout = list(cases), list(bounds), list(holdout or [])
    _check_bounds(bounds, cases + holdout, fixed)
    runs = plan_runs(cases, steps, stop, window, fixed)
    holdout_runs = plan_runs(holdout, steps, stop, window, fixed)
    popsize, generations = _population(trials, len(bounds))
    total = (generations + 1) * max(5, popsize * len(bounds))
    with progress_bar(total, "tune", unit="trial", stream=progress_stream) as bar, \
            Runner(workers, scheduler) as runner:
        search = _Search(runs, bounds, dict(fixed or {}), window, runner, screen, bar, early_stop)
        solution = differential_evolution(
            search.energies, [bound.search_range for bound in bounds], rng=seed, callback=search.observe,
            popsize=popsize, maxiter=generations, strategy=STRATEGY, mutation=MUTATION, recombination=RECOMBINATION,
            polish=False, vectorized=True, updating="deferred", init="latinhypercube",
            tol=0.0)  # the test is converged(), in the callback: scipy's own stops an infeasible search at once
        if holdout_runs:
            evaluation, held = _held_out(search, search.point(solution.x), holdout_runs, holdout_candidates)
        else:
            evaluation, held = _reported(search, search.point(solution.x)), None
    return TuningResult(evaluation, dict(fixed or {}), tuple(cases), tuple(dict.fromkeys(run.step for run in runs)),
                        tuple(bounds), search.trials, seed, held, runner.runs)


# ---- reporting ----------------------------------------------------------------------------------


def results_table(evaluation: Evaluation, window: float = DEFAULT_WINDOW) -> str:
    """The case runs of ``evaluation`` as a markdown table: metrics, limits and verdict."""
    lines = [f"| case | package | h [s] | max \\|e\\| after {window:g} s [N] | TV(Vin) after {window:g} s [V] "
             f"| reference's need [V] | peak \\|Vin\\| after {window:g} s [V] | at the limit after {window:g} s "
             "| peak \\|Vin\\| [V] | verdict |", "|---|---|---:|---:|---:|---:|---:|---:|---:|---|"]
    for r in evaluation.results:
        verdict = "ok" if r.feasible else "; ".join(r.violations)
        share = "–" if r.status != "ok" else f"{100.0 * r.saturated_share:.3g} %"
        lines.append(f"| {r.run.case.name} | {r.run.case.ssp.name} | {r.run.step:g} | {r.max_error:.6g} "
                     f"| {r.total_variation_vin:.4g} | {r.run.need:.4g} | {r.steady_peak_vin:.4g} | {share} "
                     f"| {r.peak_vin:.4g} | {verdict} |")
    return "\n".join(lines) + "\n"


def parameter_set_text(values: dict, types: dict, name: str = "tuned", description: str = "") -> str:
    """An SSP 1.0 parameter set of ``values`` named ``component.variable``, typed by ``types`` (FMI 2.0 names).

    One file for any number of components: read back by :func:`ehsfmu.cosim.ssp.read_parameter_file`
    (``--parameters``). Reals are written with :func:`repr`, which reads back to the same double.
    """
    kinds = {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer", "Boolean": "Boolean", "String": "String"}
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             '<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"',
             f'                  version="1.0" name={quoteattr(name)} description={quoteattr(description)}>',
             "  <ssv:Parameters>"]
    for key, value in values.items():
        kind = kinds.get(types.get(key, "Real"), "Real")
        lines.append(f"    <ssv:Parameter name={quoteattr(key)}><ssv:{kind} value={quoteattr(_text(value))}/>"
                     "</ssv:Parameter>")
    return "\n".join(lines + ["  </ssv:Parameters>", "</ssv:ParameterSet>", ""])


def write_parameter_set(path, result: TuningResult) -> Path:
    """Write the reported ``--set`` and tuned values of ``result`` as one SSV (:func:`parameter_set_text`)."""
    system = prepared(result.cases[0].ssp, None)
    types = {tunable.key: tunable.type for tunable in system.tunables}
    values = {key: system.check({key: value})[key] for key, value in result.settings.items()}
    description = (f"ehsfmu tune of {result.cases[0].ssp.name}: worst max |e| {result.evaluation.worst:.6g} N "
                   f"{result.scope()}, seed {result.seed}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(parameter_set_text(values, types, description=description))
    return path

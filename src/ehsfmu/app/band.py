r"""The Monte-Carlo band of the tuning page: the envelope of the tracking error over perturbed plants.

Draw :math:`j = 1..N` sets every chosen parameter :math:`p` to
:math:`p_j = p_0\,(1 + P\,u_{j,p})`, :math:`u_{j,p} \sim U(-1, 1)`, around its value
:math:`p_0` on the page, from one ``numpy.random.Generator`` seeded with ``seed``
(drawn before any run, so a seed gives the same draws whatever runs them). Each draw is
co-simulated with the page's other values on the project's worker pool
(:mod:`ehsfmu.studies.pool`), and gives, for :math:`B` buckets of consecutive
communication points, the least and the greatest :math:`e = F_{ref} - F` of the bucket,
and its metrics (:class:`ehsfmu.studies.metrics.MetricsSink`, as ``ehsfmu simulate``
prints them). The band is, per bucket, the least and greatest over the draws that ran;
the share within a bound is the number of draws whose max :math:`|e|` after 2 s is at most
the bound, over :math:`N` (a failed draw is not within). A draw that fails is counted and
named with its values and message.

The forked workers inherit the page's loaded system (its lock is held while the pool
starts, so no other run is half-way through it), so no draw re-reads the package.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..studies.metrics import MetricsSink
from ..studies.pool import Failed, default_workers, run_tasks

__all__ = ["BandResult", "draw_parameters", "run_band", "ErrorEnvelope", "BAND_BUCKETS"]

#: Buckets of the band's envelope.
BAND_BUCKETS = 1000


def draw_parameters(nominal: dict[str, float], fraction: float, draws: int, seed: int = 0) -> list[dict]:
    """``draws`` parameter sets, each value uniform in :math:`p_0 (1 \\pm P)` (module docstring)."""
    if not 0.0 < fraction < 1.0:
        raise ValueError(f"perturbation {fraction * 100:g} %: allowed range 0 < P < 100 %")
    if draws < 1:
        raise ValueError(f"draws = {draws}: allowed range >= 1")
    generator = np.random.default_rng(seed)
    names = list(nominal)
    uniforms = generator.uniform(-1.0, 1.0, size=(draws, len(names)))
    return [{name: nominal[name] * (1.0 + fraction * u) for name, u in zip(names, row)} for row in uniforms]


class ErrorEnvelope:
    """A sink: per bucket of communication points, the least and greatest tracking error."""

    def __init__(self, steps: int, buckets: int = BAND_BUCKETS, reference="reference.F_ref", force="plant.F"):
        self.points, self.buckets, self.names = steps + 1, min(buckets, steps + 1), (reference, force)
        self.low = np.full(self.buckets, np.nan)
        self.high = np.full(self.buckets, np.nan)

    def open(self, columns) -> None:
        self._index = [list(columns).index(n) for n in self.names]

    def consume(self, steps, rows) -> None:
        if not len(rows):
            return
        error = rows[:, self._index[0]] - rows[:, self._index[1]]
        bucket = steps * self.buckets // self.points
        starts = np.flatnonzero(np.r_[True, bucket[1:] != bucket[:-1]])
        where = bucket[starts]
        self.low[where] = np.fmin(self.low[where], np.minimum.reduceat(error, starts))
        self.high[where] = np.fmax(self.high[where], np.maximum.reduceat(error, starts))

    def close(self) -> None:
        pass


#: The system the forked workers run on (set by :func:`run_band` in the parent before the pool starts).
_band_system = None


def _run_draw(parameters: dict, step: float, stop: float, t0: float) -> dict:
    steps = int(round((stop - t0) / step))
    envelope, metrics = ErrorEnvelope(steps), MetricsSink()
    from ..cosim.master import CoSimulationError

    try:
        _band_system.run(parameters=parameters, step=step, stop=stop, output_interval=stop - t0,
                         sinks=(envelope, metrics))
    except CoSimulationError as error:
        return {"low": envelope.low, "high": envelope.high, "failure": str(error)}
    return {"low": envelope.low, "high": envelope.high, "max_error": metrics.metrics.max_error}


@dataclass
class BandResult:
    """The band of ``draws`` runs: bucket times, envelope of e, share within ``bound``, failures."""

    time: np.ndarray
    low: np.ndarray
    high: np.ndarray
    draws: int
    within: int
    bound: float
    failures: list[str] = field(default_factory=list)
    max_errors: list[float] = field(default_factory=list)

    @property
    def share(self) -> float:
        return self.within / self.draws


def run_band(system, lock, base: dict, nominal: dict[str, float], fraction: float, draws: int, step: float,
             stop: float, seed: int = 0, bound: float = 2.0, workers: int | None = None, t0: float = 0.0,
             on_done=None) -> BandResult:
    """Run the band on ``system`` (module docstring); ``on_done(finished)`` after each draw.

    ``base`` holds the page's other values, ``nominal`` the chosen parameters' values.
    """
    global _band_system
    sets = draw_parameters(nominal, fraction, draws, seed)
    tasks = [(_run_draw, ({**base, **values}, step, stop, t0)) for values in sets]
    finished = [0]

    def done(index, outcome):
        finished[0] += 1
        if on_done is not None:
            on_done(finished[0])

    with lock:
        _band_system = system
        try:
            outcomes = run_tasks(tasks, workers=workers or default_workers(), on_done=done,
                                 description="band draws")
        finally:
            _band_system = None
    low = np.full(BAND_BUCKETS, np.nan)
    high = np.full(BAND_BUCKETS, np.nan)
    failures, max_errors, within = [], [], 0
    for index, (outcome, values) in enumerate(zip(outcomes, sets)):
        drawn = ", ".join(f"{k} = {v:.6g}" for k, v in values.items())
        if isinstance(outcome, Failed):
            failures.append(f"draw {index + 1} ({drawn}): {outcome.error}")
            continue
        size = len(outcome["low"])
        low[:size] = np.fmin(low[:size], outcome["low"])
        high[:size] = np.fmax(high[:size], outcome["high"])
        if "failure" in outcome:
            failures.append(f"draw {index + 1} ({drawn}): {outcome['failure']}")
            continue
        max_errors.append(outcome["max_error"])
        within += outcome["max_error"] <= bound
    steps = int(round((stop - t0) / step))
    buckets = min(BAND_BUCKETS, steps + 1)
    centres = (np.arange(buckets) + 0.5) * (steps + 1) / buckets
    time = t0 + np.minimum(centres, steps) * step
    return BandResult(time, low[:buckets], high[:buckets], draws, int(within), bound, failures, max_errors)


def nominal_values(controls, keys) -> dict[str, float]:
    """The page's values of the chosen parameters; ``ValueError`` for one that cannot be perturbed."""
    by_key = {c.key: c for c in controls}
    nominal = {}
    for key in keys:
        control = by_key.get(key)
        if control is None or control.type != "Real":
            raise ValueError(f"{key}: only Real parameters can be perturbed")
        value = float(control.value)
        if not math.isfinite(value) or value == 0.0:
            raise ValueError(f"{key} = {value:g}: a relative perturbation needs a finite non-zero value")
        nominal[key] = value
    return nominal

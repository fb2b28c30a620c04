r"""Tracking metrics of a force-control run.

For a tracking error :math:`e = y_d - F` sampled at :math:`t_k`, over the window
:math:`t_k \ge t_w` (the paper's transient is over by :math:`t_w = 2` s):

.. math::

    \max|e|,\qquad \mathrm{RMS}\,e = \sqrt{\tfrac1n\textstyle\sum e_k^2},\qquad
    \mathrm{TV}(V_{in}) = \textstyle\sum_k |V_{in,k+1} - V_{in,k}|,

the peak voltage :math:`\max|V_{in}|` over the whole run, and the time into a
relative band: the first :math:`t` after which :math:`|e| \le b\,|y_d|` holds to the end.

**The valve** after the window: its travel :math:`\mathrm{TV}(V_{in})` (above), its peak
:math:`\max_{t_k \ge t_w}|V_{in,k}|`, and, given the valve's input limit :math:`V_{max}`, the share
of samples at it, :math:`\#\{k: t_k \ge t_w,\ |V_{in,k}| \ge V_{max}(1 - 10^{-12})\} / n`.

**Chatter** (:func:`chatters`, the one definition the tuner, the rate study and the robustness
study use): *some sample after the window at or beyond the valve's limit*, i.e. a saturated share
above 0. Why this and not the valve travel against a fixed allowance: with a noisy reading every
controller's travel grows as its noise gain times σ times the number of samples (the tuned PI at
1 ms travels 367 V on fig3 at σ = 0.1 N, twenty times what the reference itself needs), so a
travel test trips for every controller at any noise and ranks none. A loop that really chatters
(a discontinuous law sampled too slowly, a loop unstable at the oil column's mode) grows until the
valve's limit stops it, and a valve at its limit after the transient is what a rig must avoid in
any case: there the loop is open. The travel stays a metric to compare controllers under the
same sensor (the lower the better), not a pass/fail test.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

__all__ = ["TrackingMetrics", "tracking_metrics", "MetricsSink", "total_variation", "time_into_band", "at_limit",
           "chatters", "markdown_table", "LIMIT_TOLERANCE"]

#: A sample within this relative distance of the valve's limit is at it (a voltage clipped to the limit is).
LIMIT_TOLERANCE = 1e-12


def total_variation(signal) -> float:
    """:math:`\\sum_k |x_{k+1} - x_k|` of a sampled signal."""
    signal = np.asarray(signal, dtype=float)
    return float(np.abs(np.diff(signal)).sum())


def time_into_band(time, error, reference, band: float = 0.01) -> float:
    """First time after which :math:`|e| \\le` ``band``·|reference| holds; ``nan`` if it never does."""
    time, error, reference = (np.asarray(a, dtype=float) for a in (time, error, reference))
    outside = np.flatnonzero(np.abs(error) > band * np.abs(reference))
    if outside.size == 0:
        return float(time[0])
    if outside[-1] == len(time) - 1:
        return float("nan")
    return float(time[outside[-1] + 1])


def at_limit(v_in, limit: float) -> np.ndarray:
    """Which samples of ``v_in`` are at or beyond the valve's limit ``limit`` [V] (within :data:`LIMIT_TOLERANCE`)."""
    return np.abs(np.asarray(v_in, dtype=float)) >= limit * (1.0 - LIMIT_TOLERANCE)


@dataclass(frozen=True)
class TrackingMetrics:
    """Metrics of one run; ``window`` is the start of the steady window [s].

    ``steady_peak_vin`` is max |Vin| after the window; ``saturated_share`` the share of the samples after
    the window at the valve's limit (``limit``; NaN when no limit was given).
    """

    max_error: float
    rms_error: float
    time_into_1pct: float
    peak_vin: float
    total_variation_vin: float
    window: float
    steady_peak_vin: float = math.nan
    saturated_share: float = math.nan
    limit: float = math.nan

    def as_dict(self) -> dict:
        return asdict(self)


def chatters(metrics: TrackingMetrics) -> bool:
    """Chatter as the module docstring defines it: some sample after the window at the valve's limit.

    A ``ValueError`` if the metrics were taken without the limit (``limit`` of :func:`tracking_metrics`).
    """
    if math.isnan(metrics.saturated_share):
        raise ValueError("chatter needs the valve's limit: take the metrics with limit=Vmax")
    return metrics.saturated_share > 0.0


def tracking_metrics(time, reference, force, v_in, window: float = 2.0, limit: float | None = None) -> TrackingMetrics:
    """Metrics of a run sampled at ``time`` (see module docstring); ``limit``: the valve's input limit [V]."""
    time = np.asarray(time, dtype=float)
    error = np.asarray(reference, dtype=float) - np.asarray(force, dtype=float)
    v_in = np.asarray(v_in, dtype=float)
    steady = time >= window - 1e-12
    if not steady.any():
        raise ValueError(f"the run ends at {time[-1]:g} s, before the metrics window starts at {window:g} s")
    return TrackingMetrics(
        max_error=float(np.abs(error[steady]).max()),
        rms_error=float(np.sqrt(np.mean(error[steady] ** 2))),
        time_into_1pct=time_into_band(time, error, reference, 0.01),
        peak_vin=float(np.abs(v_in).max()),
        total_variation_vin=total_variation(v_in[steady]),
        window=window,
        steady_peak_vin=float(np.abs(v_in[steady]).max()),
        saturated_share=math.nan if limit is None else float(np.mean(at_limit(v_in[steady], limit))),
        limit=math.nan if limit is None else float(limit),
    )


class MetricsSink:
    """The metrics of :func:`tracking_metrics`, accumulated over a run's rows as the master streams them.

    A sink of :mod:`ehsfmu.cosim.results`: it sees every communication step, whatever
    is recorded, and keeps a few numbers only. Same definitions as :func:`tracking_metrics`;
    the RMS sums block by block, so it can differ from the array form in the last digits.

    Parameters
    ----------
    reference, force, voltage : str
        Columns of the desired force, the plant's (true) force and the valve voltage.
    limit : float, optional
        The valve's input limit [V], for the share of samples at it (:func:`chatters`).
    """

    def __init__(self, reference="reference.F_ref", force="plant.F", voltage="controller.Vin",
                 window: float = 2.0, band: float = 0.01, limit: float | None = None):
        self.names, self.window, self.band, self.limit = (reference, force, voltage), window, band, limit

    def applies(self, columns) -> bool:
        """Whether a system with ``columns`` has the three signals."""
        return set(self.names) <= set(columns)

    def open(self, columns) -> None:
        self._index = [list(columns).index(n) for n in ("time", *self.names)]
        self._max = self._squares = self._peak = self._variation = self._steady_peak = 0.0
        self._count = self._saturated = 0
        self._previous = None       # last steady voltage, for the total variation across blocks
        self._first_time = None
        self._last_time = None
        self._into_band = None      # time after the last sample outside the band
        self._pending = False       # the last sample seen was outside the band

    def consume(self, steps, rows) -> None:
        if not len(rows):
            return
        time, reference, force, v_in = (rows[:, j] for j in self._index)
        if self._first_time is None:
            self._first_time = float(time[0])
        self._last_time = float(time[-1])
        error = reference - force
        self._peak = max(self._peak, float(np.abs(v_in).max()))
        outside = np.flatnonzero(np.abs(error) > self.band * np.abs(reference))
        if outside.size:
            last = outside[-1]
            self._pending = last == len(time) - 1
            self._into_band = None if self._pending else float(time[last + 1])
        elif self._pending:
            self._pending, self._into_band = False, float(time[0])
        steady = time >= self.window - 1e-12
        if steady.any():
            e, v = error[steady], v_in[steady]
            self._max = max(self._max, float(np.abs(e).max()))
            self._squares += float(np.sum(e * e))
            self._count += int(e.size)
            self._steady_peak = max(self._steady_peak, float(np.abs(v).max()))
            if self.limit is not None:
                self._saturated += int(np.count_nonzero(at_limit(v, self.limit)))
            if self._previous is not None:
                self._variation += abs(float(v[0]) - self._previous)
            self._variation += float(np.abs(np.diff(v)).sum())
            self._previous = float(v[-1])

    def close(self) -> None:
        pass

    @property
    def metrics(self) -> TrackingMetrics:
        """The metrics of the rows seen; ``ValueError`` if the run ended before the window."""
        if not self._count:
            raise ValueError(f"the run ends at {self._last_time:g} s, before the metrics window starts at "
                             f"{self.window:g} s")
        if self._pending:
            into = float("nan")
        else:
            into = self._into_band if self._into_band is not None else self._first_time
        return TrackingMetrics(max_error=self._max, rms_error=float(np.sqrt(self._squares / self._count)),
                               time_into_1pct=into, peak_vin=self._peak, total_variation_vin=self._variation,
                               window=self.window, steady_peak_vin=self._steady_peak,
                               saturated_share=math.nan if self.limit is None else self._saturated / self._count,
                               limit=math.nan if self.limit is None else float(self.limit))


def markdown_table(rows: dict[str, TrackingMetrics]) -> str:
    """A markdown table, one row per named run."""
    if not rows:
        return ""
    window = next(iter(rows.values())).window
    lines = [f"| run | max \\|e\\| after {window:g} s [N] | RMS e after {window:g} s [N] | time into ±1 % [s] "
             f"| peak \\|Vin\\| [V] | TV of Vin after {window:g} s [V] |",
             "|---|---:|---:|---:|---:|---:|"]
    for name, m in rows.items():
        lines.append(f"| {name} | {m.max_error:.4g} | {m.rms_error:.4g} | {m.time_into_1pct:.4g} "
                     f"| {m.peak_vin:.4g} | {m.total_variation_vin:.4g} |")
    return "\n".join(lines) + "\n"

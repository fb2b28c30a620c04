r"""Loaded systems, their tunable parameters and the decimation of traces for the tuning page.

A package is read and its FMUs extracted and loaded once per process
(:func:`open_system`); each run then only instantiates, parameterizes and steps.
Systems are shared by every browser tab, runs on one system are serialized by its
lock, and nothing of a tab's parameters stays in the system between runs.

The controls come from the FMUs' model descriptions (:attr:`tunables` of the system);
where a description has no min/max, the allowed range comes from the parameter
dataclasses of :mod:`ehsfmu.models.parameters` through the FMU interface tables of
:mod:`ehsfmu.models.interfaces`, found by the FMU's model identifier. A parameter of an
FMU the project does not know keeps the description's range (or none).

Decimation for the browser, min/max preserving: the samples :math:`x_0 \ldots x_{n-1}` are
cut into :math:`B` buckets of consecutive indices; each bucket gives its minimum and its
maximum, in the order they occur, so every extremum of the trace is drawn and a trace
of :math:`10^5` steps becomes at most :math:`2B` points.
"""
from __future__ import annotations

import math
import os
import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..cosim.prepared import PreparedSystem
from ..cosim.ssp import read_ssp
from ..models.interfaces import INTERFACES

__all__ = ["Control", "open_system", "controls_of", "range_of", "decimate_min_max", "decimate_abs_max",
           "TRACE_BUCKETS"]

#: Buckets of the min/max decimation: a trace sent to the browser has at most twice as many points,
#: about one per pixel of the plot's width (a wider plot shows the same extrema, only drawn thinner).
TRACE_BUCKETS = 600


_systems: dict[tuple, "_Entry"] = {}
_systems_lock = threading.Lock()


@dataclass(frozen=True)
class _Entry:
    system: PreparedSystem

    @property
    def lock(self):
        """The system's own lock: the page's runs and the band wait for any other run of the package."""
        return self.system.lock


def open_system(ssp_path, scenario: str | None = None) -> _Entry:
    """The loaded system of a package and scenario in this process (loaded on first use).

    Returns an entry with ``system`` and the ``lock`` that serializes its runs (the system's
    own). The scenarios of one package share its loaded FMUs and that lock: a scenario is a
    view of the package's :class:`~ehsfmu.cosim.prepared.PreparedSystem`.
    """
    path = str(Path(ssp_path).resolve())
    with _systems_lock:
        base = _systems.get((path, None, os.getpid()))
        if base is None:
            base = _systems[(path, None, os.getpid())] = _Entry(PreparedSystem(Path(path), scenario=None))
        if scenario is None or scenario == base.system.system.scenario:
            return base
        key = (path, scenario, os.getpid())
        if key not in _systems:
            _systems[key] = _Entry(base.system.scenario(scenario))
        return _systems[key]


@dataclass(frozen=True)
class Control:
    """What the page needs to draw and check one parameter's control.

    ``low``/``high`` bound the value (``low_open``: strictly above ``low``); ``choices`` maps
    the allowed integers of an enumeration to their names; ``group`` names the nested parameter
    set the parameter belongs to (``"nominal"``: the controller's model of the actuator), empty
    for a parameter of the component's own set.
    """

    key: str
    component: str
    name: str
    type: str
    unit: str
    description: str
    start: object
    value: object
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    finite: bool = True
    choices: dict | None = None
    group: str = ""

    @property
    def allowed(self) -> str:
        """The allowed values in words."""
        if self.type == "Boolean":
            return "true or false"
        if self.choices:
            return "one of " + ", ".join(f"{k} ({v})" for k, v in self.choices.items())
        parts = []
        if self.low is not None:
            parts.append(f"{'>' if self.low_open else '>='} {self.low:g}")
        if self.high is not None:
            parts.append(f"<= {self.high:g}")
        text = " and ".join(parts) if parts else "any value"
        return f"{text}, finite" if self.finite and self.type == "Real" else text

    def parse(self, value):
        """The value typed or chosen, converted and checked; ``ValueError`` saying the allowed range."""
        shown = repr(value)
        label = f"{self.key} = {shown if len(shown) <= 60 else shown[:59] + '…'}"  # not a megabyte posted back
        if self.type == "Boolean":
            if isinstance(value, bool):
                return value
            text = str(value).strip().lower() if isinstance(value, (str, int, float)) else ""
            if text in ("1", "true"):
                return True
            if text in ("0", "false"):
                return False
            raise ValueError(f"{label}: allowed true or false")
        if isinstance(value, bool) or not isinstance(value, (str, int, float)):  # JSON true, a list, null, ...
            raise ValueError(f"{label} is not a number: allowed {self.allowed}")
        try:
            number = float(str(value).strip()) if not isinstance(value, (int, float)) else float(value)
        except ValueError:
            raise ValueError(f"{label} is not a number: allowed {self.allowed}") from None
        if self.type != "Real":
            if not number.is_integer():
                raise ValueError(f"{label} is not an integer: allowed {self.allowed}")
            number = int(number)
            if not -2 ** 31 <= number < 2 ** 31:  # an FMI Integer is 32 bits
                raise ValueError(f"{label} is out of range: allowed {self.allowed}, a 32-bit integer")
            if self.choices and number not in self.choices:
                raise ValueError(f"{label} is out of range: allowed {self.allowed}")
        bad = math.isnan(number) or (self.finite and math.isinf(number))
        if self.low is not None:
            bad = bad or (number <= self.low if self.low_open else number < self.low)
        if self.high is not None:
            bad = bad or number > self.high
        if bad:
            raise ValueError(f"{label} is out of range: allowed {self.allowed}")
        return number


def range_of(control: Control, text) -> tuple[float, float]:
    """``LOW:HIGH`` typed for ``control``, both ends allowed values, ``LOW < HIGH``; ``ValueError`` otherwise.

    The page's check of a tuning range, and ``ehsfmu tune --param``'s.
    """
    low_text, colon, high_text = str(text or "").partition(":")
    if not colon:
        raise ValueError(f"{control.key} range {text!r}: expected LOW:HIGH")
    low, high = control.parse(low_text), control.parse(high_text)
    if not low < high:
        raise ValueError(f"{control.key} range {text!r}: expected LOW < HIGH")
    return low, high


def _dataclass_fields(ssp_path) -> dict[str, tuple[dict, str]]:
    """``{"component.variable": (field metadata, group)}`` from the parameter dataclasses of the package's FMUs.

    ``group`` is the nested parameter set of the field (``"nominal"``), empty for a top-level field.
    """
    found = {}
    for component in read_ssp(ssp_path).components:
        interface = INTERFACES.get(Path(component.source).stem)
        if interface is None:
            continue
        for variable in interface.variables():
            if variable.causality == "parameter" and variable.meta is not None:
                group = variable.path[0] if len(variable.path) > 1 else ""
                found[f"{component.name}.{variable.name}"] = (variable.meta, group)
    return found


def controls_of(ssp_path, tunables) -> list[Control]:
    """One control per tunable, its range from the model description, else from the dataclasses."""
    known = _dataclass_fields(ssp_path)
    controls = []
    for t in tunables:
        if t.causality != "parameter":  # inputs are driven by their connections
            continue
        meta, group = known.get(t.key, ({}, ""))
        low, high = t.min, t.max
        low_open = False
        if low is None and meta.get("low") is not None:
            low, low_open = float(meta["low"]), bool(meta.get("low_open", True))
        if high is None and meta.get("high") is not None:
            high = float(meta["high"])
        controls.append(Control(t.key, t.component, t.name, t.type, t.unit or "", t.description or "", t.start,
                                t.value, low, high, low_open, bool(meta.get("finite", True)),
                                meta.get("choices") if t.type in ("Integer", "Enumeration") else None, group))
    return controls


def decimate_min_max(time: np.ndarray, values: np.ndarray, buckets: int = TRACE_BUCKETS):
    """``(time, values)`` reduced to each bucket's minimum and maximum in time order (module docstring).

    Buckets hold ``n // buckets`` samples each, the last one also the remainder; a bucket
    whose samples include NaN gives the NaN (a gap in the drawn line).
    """
    time, values = np.asarray(time), np.asarray(values)
    n = len(values)
    if n <= 2 * buckets:
        return time, values
    width = n // buckets
    grid = values[:width * buckets].reshape(buckets, width)
    offsets = np.arange(buckets) * width
    low_index = offsets + np.argmin(grid, axis=1)
    high_index = offsets + np.argmax(grid, axis=1)
    if n > width * buckets:  # the remainder joins the last bucket
        last = np.arange((buckets - 1) * width, n)
        low_index[-1] = last[np.argmin(values[last])]
        high_index[-1] = last[np.argmax(values[last])]
    picked = np.sort(np.stack([low_index, high_index], axis=1), axis=1).ravel()
    return time[picked], values[picked]


def decimate_abs_max(time: np.ndarray, values: np.ndarray, buckets: int = TRACE_BUCKETS):
    """``(time, |values|)`` reduced to each bucket's greatest magnitude, at the time it occurs.

    The upper envelope of :math:`|x|` (one point per bucket, the buckets of
    :func:`decimate_min_max`): what a log axis shows of a signal that changes sign.
    """
    time, magnitude = np.asarray(time), np.abs(np.asarray(values))
    n = len(magnitude)
    if n <= buckets:
        return time, magnitude
    width = n // buckets
    index = np.arange(buckets) * width + np.argmax(magnitude[:width * buckets].reshape(buckets, width), axis=1)
    if n > width * buckets:  # the remainder joins the last bucket
        last = np.arange((buckets - 1) * width, n)
        index[-1] = last[np.argmax(magnitude[last])]
    return time[index], magnitude[index]

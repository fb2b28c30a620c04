"""The tuning page: a Dash app over the loaded systems of :mod:`ehsfmu.app.session`.

Every page load is a session of its own (a random id in the tab's memory store): its
last run (for export and pins), its pins and its band live on the server under that id,
and every run takes the tab's own values from its controls, so two tabs never see each
other's parameters. The loaded systems are shared; runs on one system take its lock.

A change of any control reruns the system and redraws F with F_ref (and F̂), e and Vin,
decimated min/max-preserving (:func:`ehsfmu.app.session.decimate_min_max`), with the
metrics ``ehsfmu simulate`` prints (:class:`ehsfmu.studies.metrics.MetricsSink`). A value
outside its range is refused next to its field and the last good plot stays; an FMU
failure shows its message and time with the rows up to it drawn.

The callbacks take what is posted to them as untrusted: a request the page itself never
makes (an unknown package, scenario or parameter name, a session id or a value of the wrong
kind, posted straight to ``/_dash-update-component``) is answered with a message in the
page's status line, and anything a callback raises all the same is reported there too
(:func:`report_callback_error`): the server answers 200 or 204 and keeps serving. A request
that is not a callback request of this page at all gets 400 and one line.

What the server keeps per session is bounded: :data:`MAX_SESSIONS` sessions (the least
recently used dropped first), :data:`MAX_PINS` pins each, a run of at most :data:`MAX_STEPS`
steps, and of the last run only its decimated traces (export runs it again: a run is
deterministic), so memory stays flat however many tabs come and go.
"""
from __future__ import annotations

import base64
import math
import re
import sys
import threading
import time
import uuid
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .band import BandResult, run_band
from .export import run_bytes, ssv_text, tuned_package
from .session import Control, controls_of, decimate_abs_max, decimate_min_max, open_system

__all__ = ["create_app", "Session"]

#: Sessions kept on the server (the least recently used dropped first).
MAX_SESSIONS = 32
#: Pins kept per session: each holds the decimated traces of a run.
MAX_PINS = 12
#: Steps of one run on the page (the stop time over h): the rows of a longer one would not fit in memory.
MAX_STEPS = 2_000_000
#: Tunings running at once over every session: each forks one worker per core.
MAX_TUNINGS = 2
#: What a session id may look like (the page makes 32 hex digits).
SESSION_ID = re.compile(r"[A-Za-z0-9_-]{1,64}")
#: Signals drawn, by panel: (column, label, line style).
PIN_COLOURS = ("#1f77b4", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf")
BAND_BOUND = 2.0


@dataclass
class Session:
    """What the server keeps of one tab."""

    last: dict | None = None          # key, result, values, traces of the last good run
    pins: list = field(default_factory=list)
    band_progress: tuple[int, int] = (0, 0)
    band: BandResult | None = None
    band_error: str | None = None
    band_running: bool = False
    band_nominal: dict | None = None  # the traces of the run the band perturbed
    continuous: dict = field(default_factory=dict)
    tuning: object = None             # the last Tune (an ehsfmu.app.tuner.TuningJob)


_sessions: "OrderedDict[str, Session]" = OrderedDict()
_sessions_lock = threading.Lock()


class RefusedRequest(ValueError):
    """A request the page itself does not make (posted straight to a callback); its text is shown on the page."""


def session(sid: str) -> Session:
    """The server's state of the session ``sid``, created on first use; :class:`RefusedRequest` for a bad id."""
    if not isinstance(sid, str) or not SESSION_ID.fullmatch(sid):
        raise RefusedRequest(f"session id {_shown(sid)} is not one this page makes: reload the page")
    with _sessions_lock:
        state = _sessions.get(sid)
        if state is None:
            state = _sessions[sid] = Session()
            while len(_sessions) > MAX_SESSIONS:
                dropped = _sessions.popitem(last=False)[1]
                if dropped.tuning is not None:  # a tab long gone: its tuning ends with it
                    dropped.tuning.cancel(wait=False)
        _sessions.move_to_end(sid)
        return state


def _shown(value, limit: int = 60) -> str:
    """A posted value in a message: its repr, cut short (a message must not repeat a megabyte posted)."""
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 1] + "…"


_controls_cache: dict[tuple, list[Control]] = {}
_scenarios_cache: dict[str, tuple[list[str], str | None]] = {}


def package_scenarios(package: str) -> tuple[list[str], str | None]:
    """``(scenarios, default)`` of a package (read once)."""
    if package not in _scenarios_cache:
        from ..cosim.ssp import read_ssp

        described = read_ssp(package)
        _scenarios_cache[package] = (list(described.scenarios), described.scenario)
    return _scenarios_cache[package]


def check_choice(names: dict[str, str], package, scenario) -> None:
    """:class:`RefusedRequest` unless ``package`` is one the page serves and ``scenario`` one of its scenarios."""
    if not isinstance(package, str) or package not in names:
        raise RefusedRequest(f"package {_shown(package)} is not served here: choose one of "
                             f"{', '.join(names.values())}")
    scenarios, default = package_scenarios(package)
    if scenario != default and scenario not in scenarios:
        raise RefusedRequest(f"scenario {_shown(scenario)} is not one of {names[package]}: choose one of "
                             f"{', '.join(scenarios)}")


def with_sensor_condition(controls: list[Control], name) -> list[Control]:
    """The controls with the named sensor condition's values in their fields (:mod:`ehsfmu.studies.sensors`).

    The condition's ``sensor.*`` values and, where the controller has them, its told ``sensor_noise``
    and ``measurement_delay`` become the fields' values: they differ from the scenario's, so a run
    applies them as it applies any changed field (what ``--sensor NAME`` gives on the command line).
    A package without a ``sensor`` component keeps its controls; an unknown name is refused.
    """
    from dataclasses import replace

    from ..studies.sensors import SENSOR_CONDITIONS

    if name not in SENSOR_CONDITIONS:
        raise RefusedRequest(f"sensor {_shown(name)} is not a sensor condition: choose one of "
                             f"{', '.join(SENSOR_CONDITIONS)}")
    values = SENSOR_CONDITIONS[name].settings()
    return [replace(c, value=type(c.value)(values[c.key])) if c.key in values else c for c in controls]


def package_controls(package: str, scenario: str | None) -> list[Control]:
    key = (package, scenario)
    if key not in _controls_cache:
        entry = open_system(package, scenario)
        _controls_cache[key] = controls_of(package, entry.system.tunables)
    return _controls_cache[key]


def _is_log(control: Control) -> bool:
    return control.type == "Real" and isinstance(control.value, float) and control.value > 0 and \
        (control.low is None or control.low >= 0)


def slider_range(control: Control) -> tuple[float, float]:
    """The slider's span: a decade either side (log scale) or ± max(|v|, 1) (linear), within the range."""
    value = float(control.value)
    if _is_log(control):
        low, high = math.log10(value) - 1.0, math.log10(value) + 1.0
        if control.high is not None and control.high > 0:
            high = min(high, math.log10(control.high))
        return low, high
    width = max(abs(value), 1.0)
    low, high = value - width, value + width
    if control.low is not None:
        low = max(low, control.low)
    if control.high is not None:
        high = min(high, control.high)
    return low, high


def slider_of(control: Control, value: float) -> float:
    if _is_log(control):
        return math.log10(value) if value > 0 else slider_range(control)[0]
    return value


def _text(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def parse_values(controls: list[Control], entries: dict) -> tuple[dict, dict]:
    """``(values, errors)``: each control's parsed value (the scenario's when absent) and refusals."""
    values, errors = {}, {}
    for control in controls:
        raw = entries.get(control.key, control.value)
        try:
            values[control.key] = control.parse(raw)
        except ValueError as error:
            errors[control.key] = str(error)
    return values, errors


def parse_grid(step_text, stop_text) -> tuple[float | None, float | None, dict[str, str]]:
    """``(step, stop, refusals)`` of the typed step and stop time: a refused one is None, with its message."""
    from ..cosim.master import MAX_STEPS as CLI_MAX_STEPS
    from ..cosim.master import TimeGrid

    refusals, numbers = {"step": "", "stop": ""}, {}
    for name, text in (("step", step_text), ("stop", stop_text)):
        number = math.nan
        if isinstance(text, (str, int, float)) and not isinstance(text, bool):
            try:
                number = float(str(text).strip())
            except ValueError:
                pass
        if math.isfinite(number) and number > 0:
            numbers[name] = number
        else:
            refusals[name] = f"{name} = {_shown(text)}: allowed a finite number > 0"
    step, stop = numbers.get("step"), numbers.get("stop")
    if step is not None and stop is not None:
        if stop / step > MAX_STEPS:
            refusals["stop"] = (f"stop = {stop:g} s is {stop / step:.3g} steps of {step:g} s: the page runs at most "
                                f"{MAX_STEPS:g} (ehsfmu simulate runs up to {CLI_MAX_STEPS:.0e}, streaming with --output)")
            return step, None, refusals
        try:
            TimeGrid.of(0.0, step, stop)
        except ValueError as error:
            refusals["stop"] = str(error)
    return step, stop, refusals


def overrides(controls: list[Control], values: dict) -> dict:
    """The values that differ from the scenario's: what ``--set`` would say."""
    by_key = {c.key: c for c in controls}
    return {k: v for k, v in values.items() if k in by_key and v != by_key[k].value}


def run_once(package: str, scenario: str | None, parameters: dict, step: float, stop: float) -> dict:
    """One run with its metrics and timings; a failure gives the rows up to it and its message."""
    from ..cosim.master import CoSimulationError, ParameterError
    from ..cosim.results import structured
    from ..studies.metrics import MetricsSink

    entry = open_system(package, scenario)
    metrics = MetricsSink()
    sinks = (metrics,) if metrics.applies(entry.system.columns) else ()
    started = time.perf_counter()
    failure = None
    with entry.lock:
        try:
            result = entry.system.run(parameters=parameters, step=step, stop=stop, sinks=sinks)
        except CoSimulationError as error:  # also a value an FMU refused at initialization
            result, failure = error.result, (str(error), error.time if error.time is not None else 0.0)
        except ParameterError as error:  # refused before any FMU call
            result, failure = None, (str(error), 0.0)
    if result is None:
        result = structured(np.zeros((0, len(entry.system.columns) + 1)), ["time", *entry.system.columns])
    elapsed = time.perf_counter() - started
    summary = None
    if sinks and failure is None:
        try:
            summary = metrics.metrics
        except ValueError:
            summary = None
    return {"result": result, "metrics": summary, "failure": failure, "run_seconds": elapsed}


def run_key(package: str, scenario: str | None, parameters: dict, step: float, stop: float) -> tuple:
    """What makes two runs the same run."""
    return package, scenario, tuple(sorted(parameters.items())), step, stop


#: The worker processes the served page runs its redraws on (:func:`serve` starts them); None: in this process.
_lanes = None


def tab_run(package: str, scenario: str | None, controls: list[Control], values: dict, step: float,
            stop: float) -> dict:
    """A tab's run of its parsed ``values``: :func:`run_once` with the decimated traces and what export, pins,
    band and Tune take from it (the values changed against the scenario as ``parameters``).

    On the lanes of the served page (:class:`ehsfmu.app.lanes.Lanes`) the outcome has no ``result``
    (the rows stay in the lane); in this process it has.
    """
    parameters = overrides(controls, values)
    if _lanes is not None:
        outcome = _lanes.run(package, scenario, parameters, step, stop)
    else:
        outcome = run_once(package, scenario, parameters, step, stop)
        decimated = time.perf_counter()
        outcome["traces"] = traces_of(outcome["result"]) if len(outcome["result"]) else {}
        outcome["decimation_seconds"] = time.perf_counter() - decimated
        outcome["rows"] = len(outcome["result"])
    outcome.update(key=run_key(package, scenario, parameters, step, stop), values=values,
                   parameters=parameters, package=package, scenario=scenario, step=step, stop=stop,
                   controls=controls)
    return outcome


def _shipped(pair):
    """A decimated trace in single precision: half the bytes to the browser, 7 digits are plenty for a plot."""
    with np.errstate(over="ignore"):  # a diverged run's samples beyond float32 are drawn as infinite
        return tuple(np.asarray(a, dtype=np.float32) for a in pair)


def traces_of(result: np.ndarray) -> dict:
    """The decimated signals of a run, by name (float32 arrays)."""
    names = result.dtype.names
    time_ = result["time"]
    traces = {}
    if "reference.F_ref" in names and "plant.F" in names:
        error = result["reference.F_ref"] - result["plant.F"]
        traces["F_ref"] = decimate_min_max(time_, result["reference.F_ref"])
        traces["F"] = decimate_min_max(time_, result["plant.F"])
        traces["e"] = decimate_min_max(time_, error)
        traces["abs_e"] = decimate_abs_max(time_, error)
    if "controller.Vin" in names:
        traces["Vin"] = decimate_min_max(time_, result["controller.Vin"])
    if "controller.xhat1" in names:
        traces["Fhat"] = decimate_min_max(time_, result["controller.xhat1"])
    return {name: _shipped(pair) for name, pair in traces.items()}


def metrics_text(summary) -> str:
    """The metrics as ``ehsfmu simulate`` prints them, and the time into ±1 %."""
    if summary is None:
        return ""
    into = "not reached" if math.isnan(summary.time_into_1pct) else f"{summary.time_into_1pct:.4g} s"
    return (f"max |e| after 2 s = {summary.max_error:.4g} N, RMS e = {summary.rms_error:.4g} N, "
            f"time into ±1 % = {into}, peak |Vin| = {summary.peak_vin:.4g} V, "
            f"TV(Vin) after 2 s = {summary.total_variation_vin:.4g} V")


def continuous_traces(package: str, scenario: str | None, parameters: dict, stop: float) -> dict:
    """The continuous closed loop of the paper's plant with these values (F and e), decimated.

    Solved in compiled code where the loop has a compiled form (the scipy reference otherwise).
    """
    from ..studies.continuous_compiled import solve_closed_loop
    from ..studies.scenarios import scenario_parameters

    plant, controller, reference, disturbance = scenario_parameters(package, scenario, parameters)
    solution = solve_closed_loop(plant, controller, reference, disturbance, stop_time=stop, output_step=1e-3)
    return {"F": decimate_min_max(solution.time, solution.x[:, 0]),
            "e": decimate_min_max(solution.time, solution.error),
            "abs_e": decimate_abs_max(solution.time, solution.error)}


def has_paper_plant(package: str) -> bool:
    from ..cosim.ssp import read_ssp

    try:
        sources = {c.name: Path(c.source).stem for c in read_ssp(package).components}
    except Exception:
        return False
    return sources.get("plant") == "EHSPlant" and {"controller", "reference", "disturbance"} <= set(sources)


#: The four panels: y axis name, vertical domain, title, axis type. |e| is each bucket's greatest on a log
#: axis, readable from the start-up transient down to the steady error.
PANELS = (("y", (0.78, 1.0), "force [N]", "linear"), ("y2", (0.53, 0.74), "e = F_ref − F [N]", "linear"),
          ("y3", (0.27, 0.49), "|e| [N], log", "log"), ("y4", (0.0, 0.23), "Vin [V]", "linear"))
#: The signal of each panel, and its colour (F and e apart: they are told by colour as well as by panel).
SIGNALS = (("y", "F", "#d62728"), ("y2", "e", "#6a3d9a"), ("y3", "abs_e", "#6a3d9a"), ("y4", "Vin", "#ff7f0e"))
#: The names of the signals in the legend.
LEGEND = {"abs_e": "|e|"}


def _line(x, y, name, axis="y", **style) -> dict:
    """A line trace as plain JSON, the samples as base64 typed arrays.

    The figure is built as a dict, not through plotly's validating objects: same JSON, a
    fraction of the server time. SVG, not WebGL: a few thousand points draw as fast, and
    headless browsers have no GPU.
    """
    return {"type": "scatter", "mode": "lines", "x": _typed_array(x), "y": _typed_array(y), "name": name,
            "xaxis": "x", "yaxis": axis, **style}


def _typed_array(values) -> dict:
    data = np.ascontiguousarray(values, dtype=np.float32)
    return {"dtype": "f4", "bdata": base64.b64encode(data.tobytes()).decode("ascii")}


def _pin_lines(pins: list) -> list:
    data = []
    for index, pin in enumerate(pins):
        colour = PIN_COLOURS[index % len(PIN_COLOURS)]
        for axis, name, _ in SIGNALS:
            if name in pin["traces"]:
                data.append(_line(*pin["traces"][name], f"pin {index + 1}: {pin['label']}", axis, opacity=0.35,
                                  line={"color": colour, "width": 1}, legendgroup=f"pin{index}",
                                  showlegend=axis == "y"))
    return data


def _layout_of_figure(failure_time) -> dict:
    layout = {"height": 760, "margin": {"l": 60, "r": 10, "t": 20, "b": 40}, "uirevision": "keep",
              "plot_bgcolor": "white", "legend": {"orientation": "h", "y": 1.05, "x": 0},
              "xaxis": {"anchor": "y4", "title": {"text": "t [s]"}, "gridcolor": "#eee"}}
    for axis, domain, title, kind in PANELS:
        layout["yaxis" + axis[1:]] = {"domain": list(domain), "anchor": "x", "title": {"text": title}, "type": kind,
                                       "gridcolor": "#eee", "zerolinecolor": "#ccc", "exponentformat": "power"}
    if failure_time is not None:
        layout["shapes"] = [{"type": "line", "xref": "x", "yref": "paper", "x0": failure_time, "x1": failure_time,
                             "y0": 0, "y1": 1, "line": {"color": "red", "dash": "dot"}}]
    return layout


def figure(traces: dict, pins: list, show_estimate: bool, continuous: dict | None, failure_time=None) -> dict:
    """The four panels: force (F, F_ref, F̂), e, |e| on a log axis, Vin; pins faded; continuous dashed."""
    data = _pin_lines(pins)
    if "F_ref" in traces:
        data.append(_line(*traces["F_ref"], "F_ref", line={"color": "black", "dash": "dash", "width": 1}))
    for axis, name, colour in SIGNALS:
        if name in traces:
            data.append(_line(*traces[name], LEGEND.get(name, name), axis, line={"color": colour, "width": 1.5}))
    if show_estimate and "Fhat" in traces:
        data.append(_line(*traces["Fhat"], "F̂ (observer)", line={"color": "#1f77b4", "width": 1, "dash": "dot"}))
    if continuous:
        for axis, name in (("y", "F"), ("y2", "e"), ("y3", "abs_e")):
            if name in continuous:
                data.append(_line(*continuous[name], f"{LEGEND.get(name, name)} continuous", axis,
                                  line={"color": "#7f7f7f", "width": 1, "dash": "dashdot"}))
    return {"data": data, "layout": _layout_of_figure(failure_time)}


def band_setting(name: str, text, kind, low, high, open_ends: bool = False):
    """A setting of the band typed on the page, checked; ``ValueError`` with the allowed range."""
    allowed = f"{kind.__name__ == 'int' and 'a whole number' or 'a number'} " + \
        (f"{low:g} < {name} < {high:g}" if open_ends else f"{low:g} … {high:g}")
    try:
        value = kind(str(text).strip())
    except ValueError:
        raise ValueError(f"{name} = {text!r}: allowed {allowed}") from None
    inside = low < value < high if open_ends else low <= value <= high
    if not inside or (kind is float and not math.isfinite(value)):
        raise ValueError(f"{name} = {text!r}: allowed {allowed}")
    return value


def band_figure(band: BandResult, nominal: dict | None):
    import plotly.graph_objects as go

    fig = go.Figure()
    fig.add_trace(go.Scatter(x=band.time, y=band.high, name="e, greatest over the draws",
                             line=dict(color="#1f77b4", width=0.5)))
    fig.add_trace(go.Scatter(x=band.time, y=band.low, name="e, least over the draws", fill="tonexty",
                             fillcolor="rgba(31,119,180,0.3)", line=dict(color="#1f77b4", width=0.5)))
    if nominal is not None and "e" in nominal:
        x, y = nominal["e"]
        fig.add_trace(go.Scatter(x=x, y=y, mode="lines", name="e, nominal", line=dict(color="#6a3d9a", width=1)))
    for bound in (band.bound, -band.bound):
        fig.add_hline(y=bound, line=dict(color="gray", dash="dot"))
    fig.update_layout(height=320, margin=dict(l=60, r=10, t=20, b=40), template="plotly_white",
                      xaxis_title="t [s]", yaxis_title="e [N]", legend=dict(orientation="h", y=1.1, x=0))
    return fig


#: How the page names a nested parameter set of a component: the label's prefix and the group's heading.
GROUPS = {"nominal": ("model: ", "the controller's model of the actuator (nominal values; the plant's own are "
                                 "under plant)")}


def _tuned_values(key: str) -> list[float]:
    """The values ``ehsfmu tune`` found for ``key`` at any step (the tuned PI and PIOBC tables), if any."""
    from ..studies.baselines import TUNED_PI, TUNED_PIOBC

    def found(table) -> list[float]:  # a table by step, or by sensor condition then step
        if isinstance(table.get(key), float):
            return [table[key]]
        return [value for inner in table.values() if isinstance(inner, dict) for value in found(inner)]

    return found({"pi": TUNED_PI, "piobc": TUNED_PIOBC})


def tune_range(control: Control) -> tuple[float, float]:
    """The default range of a tuned parameter: its slider's span, as values, widened to hold the tuned values.

    A parameter ``ehsfmu tune`` has tuned (:data:`~ehsfmu.studies.baselines.TUNED_PI`, ``TUNED_PIOBC``)
    gets a range holding every tuned value with a factor of 2 to spare (within the allowed range): a
    decade around the classical-rule Ki (0.0671-6.71) would pin the search far below the tuned 46-95.
    """
    low, high = slider_range(control)
    low, high = (10.0 ** low, 10.0 ** high) if _is_log(control) else (low, high)
    tuned = _tuned_values(control.key)
    if tuned:
        low, high = min(low, min(tuned) / 2.0), max(high, max(tuned) * 2.0)
        if control.high is not None:
            high = min(high, control.high)
    return low, high


def _real_widgets(control: Control) -> list:
    from dash import dcc, html

    key = control.key
    low, high = slider_range(control)
    tuned_low, tuned_high = tune_range(control)
    return [dcc.Input(id={"type": "real", "key": key}, type="text", value=_text(control.value), debounce=True,
                      className="value", size="10"),
            html.Div(dcc.Slider(id={"type": "slider", "key": key}, min=low, max=high, step=(high - low) / 200,
                                value=slider_of(control, float(control.value)), marks=None, updatemode="mouseup",
                                className="log" if _is_log(control) else "linear"), className="slider"),
            html.Div(dcc.Checklist(id={"type": "tune", "key": key}, options=[{"label": "", "value": "tune"}],
                                   value=[]), className="tune-tick", title=f"tune {key} (Tune, below the plot)"),
            html.Div([html.Span("tune within"),
                      dcc.Input(id={"type": "range", "key": key}, type="text", debounce=True,
                                value=f"{tuned_low:.4g}:{tuned_high:.4g}", placeholder="LOW:HIGH")],
                     className="range", title="the range Tune searches: LOW:HIGH")]


def _other_widgets(control: Control) -> list:
    from dash import dcc

    key = control.key
    if control.type == "Boolean":
        options = [{"label": "true", "value": "true"}, {"label": "false", "value": "false"}]
    elif control.choices:
        options = [{"label": f"{k} ({v})", "value": str(k)} for k, v in control.choices.items()]
    else:
        return [dcc.Input(id={"type": "other", "key": key}, type="text", value=_text(control.value),
                          debounce=True, className="value", size="10")]
    return [dcc.Dropdown(id={"type": "other", "key": key}, options=options, value=_text(control.value),
                         clearable=False, className="choice")]


def _control_row(control: Control):
    from dash import html

    prefix = GROUPS[control.group][0] if control.group in GROUPS else ""
    label = f"{prefix}{control.name}" + (f" [{control.unit}]" if control.unit else "")
    owner = f"{control.component}'s model: " if control.group == "nominal" else ""
    title = f"{owner}{control.description} — allowed {control.allowed}; start {_text(control.start)}"
    widgets = _real_widgets(control) if control.type == "Real" else _other_widgets(control)
    return html.Div([html.Label(label, title=title, className="name"), *widgets,
                     html.Div(id={"type": "refusal", "key": control.key}, className="refusal")], className="control")


def _component_rows(items: list[Control]) -> list:
    """The rows of one component; a nested parameter set of :data:`GROUPS` after the others, under its heading."""
    from dash import html

    rows, heading = [], None
    for control in sorted(items, key=lambda c: c.group in GROUPS):  # stable: each set keeps its order
        if control.group in GROUPS and control.group != heading:
            heading = control.group
            rows.append(html.Div(GROUPS[heading][1], className="group"))
        rows.append(_control_row(control))
    return rows


def controls_layout(controls: list[Control]):
    from dash import html

    groups = OrderedDict()
    for control in controls:
        groups.setdefault(control.component, []).append(control)
    return [html.Details([html.Summary(f"{component} ({len(items)})"), *_component_rows(items)],
                         open=component in ("controller", "plant"))
            for component, items in groups.items()]


CSS = """
body { font-family: sans-serif; margin: 0; }
.top { display: flex; gap: 1em; align-items: end; padding: 0.5em 1em; background: #f4f4f4; flex-wrap: wrap; }
.top label { display: block; font-size: 80%; color: #555; }
.top .dash-input-container { width: 7.5em; }
.main { display: flex; }
.side { width: 32em; height: calc(100vh - 5em); overflow-y: auto; padding: 0 0.5em; font-size: 85%; }
.plots { flex: 1; padding: 0 1em; min-width: 0; }
.control { display: grid; grid-template-columns: 11em 8em 1fr 1.6em; gap: 0.3em; align-items: center;
           margin: 2px 0; }
.control .name { overflow: hidden; text-overflow: ellipsis; white-space: nowrap; }
.control .choice { grid-column: 2 / span 3; }
.control .refusal { grid-column: 1 / span 4; color: #b00; font-size: 90%; }
.control .refusal:empty { display: none; }
.control .range { display: none; grid-column: 2 / span 3; gap: 0.5em; align-items: center; color: #555; }
.control:has(.tune-tick input:checked) .range { display: flex; }
.control .range span { white-space: nowrap; }
.control .range .dash-input-container { width: 13em; }
.group { margin: 0.6em 0 0.2em; padding-top: 0.3em; border-top: 1px dotted #bbb; font-style: italic; color: #444; }
.slider .rc-slider, .slider .dash-slider-container { margin: 0; padding: 0; }
.failure { color: #b00; font-weight: bold; }
.metrics { font-family: monospace; }
.timing { color: #777; font-size: 80%; }
.help { color: #444; font-size: 90%; max-width: 60em; margin-bottom: 0.4em; }
.row { display: flex; flex-wrap: wrap; gap: 1.5em; margin-bottom: 0.3em; }
.row label { display: flex; gap: 0.4em; align-items: center; white-space: nowrap; }
.row .dash-input-container { width: 6.5em; flex: none; }
.section { border-top: 1px solid #ddd; margin-top: 0.5em; padding-top: 0.5em; }
.section button { margin-right: 0.5em; }
.export .dash-input-container { width: 10em; margin-right: 0.5em; }
#tune-line { margin-top: 0.3em; overflow-wrap: anywhere; }
"""


def create_app(packages: list[Path]):
    """The Dash app serving ``packages`` (``.ssp`` files)."""
    from dash import Dash

    from .tune_action import add_tune_callbacks

    packages = app_packages(packages)
    if not packages:
        raise ValueError("no SSP package to serve")
    names = {p: Path(p).name for p in packages}
    app = Dash(__name__, title="ehsfmu tuning", update_title=None, on_error=report_callback_error)
    app.server.register_error_handler(Exception, _answer_bad_request)
    app.index_string = app.index_string.replace("{%css%}", "{%css%}<style>" + CSS + "</style>")
    app.layout = lambda: _layout(packages, names)
    _add_control_callbacks(app, names)
    _add_redraw_callbacks(app, names)
    _add_band_callbacks(app)
    _add_export_callback(app)
    add_tune_callbacks(app)
    return app


def _layout(packages: list[str], names: dict[str, str]):
    """The page: a new session id at every load (Dash calls this per page load)."""
    from dash import dcc, html

    from ..cosim.ssp import read_ssp
    from ..studies.sensors import SENSOR_CONDITIONS
    from .tune_action import tune_section

    first = packages[0]
    described = read_ssp(first)
    return html.Div([
        dcc.Store(id="session", data=uuid.uuid4().hex),
        dcc.Store(id="pins-version", data=0),
        dcc.Download(id="download"),
        html.Div([
            html.Div([html.Label("package"), dcc.Dropdown(
                id="package", options=[{"label": names[p], "value": p} for p in packages], value=first,
                clearable=False, style={"width": "22em"})]),
            html.Div([html.Label("scenario"), dcc.Dropdown(id="scenario", options=described.scenarios,
                                                           value=described.scenario, clearable=False,
                                                           style={"width": "9em"})]),
            html.Div([html.Label("sensor"), dcc.Dropdown(id="sensor", options=list(SENSOR_CONDITIONS), value="ideal",
                                                         clearable=False, style={"width": "9em"})],
                     title="a named sensor condition: its values go into the sensor's fields (and the "
                           "controller's sensor_noise, measurement_delay where it has them)"),
            html.Div([html.Label("step h [s]"), dcc.Input(id="step", type="text", value="0.0001",
                                                          debounce=True, size="8"),
                      html.Div(id="step-refusal", className="refusal")]),
            html.Div([html.Label("stop [s]"), dcc.Input(id="stop", type="text", value="10", debounce=True,
                                                       size="6"),
                      html.Div(id="stop-refusal", className="refusal")]),
            dcc.Checklist(id="show", options=[{"label": "observer F̂", "value": "estimate"},
                                              {"label": "continuous truth", "value": "continuous"}],
                          value=[], inline=True),
            html.Button("Pin run", id="pin"), html.Button("Clear pins", id="clear-pins"),
            html.Span(id="pin-count"),
        ], className="top"),
        html.Div([
            html.Div(id="controls", className="side"),
            html.Div([
                html.Div(id="status"),
                html.Div(id="metrics", className="metrics"),
                html.Div(id="timing", className="timing"),
                dcc.Graph(id="graph", config={"displaylogo": False}),
                tune_section(),
                html.Div([
                    html.H4("Robustness: Monte-Carlo band of e"),
                    html.Div([
                        html.Label(["draws N", dcc.Input(id="band-draws", type="text", value="50", size="5",
                                                         debounce=True)]),
                        html.Label(["± P [%]", dcc.Input(id="band-percent", type="text", value="20", size="5",
                                                         debounce=True)]),
                        html.Label(["seed", dcc.Input(id="band-seed", type="text", value="0", size="5",
                                                      debounce=True)]),
                    ], className="row"),
                    html.Div(["perturbed plant parameters: ",
                              dcc.Checklist(id="band-params", options=[], value=[], inline=True)]),
                    html.Button("Run band", id="band-run"),
                    html.Span(id="band-progress"),
                    html.Div(id="band-summary"),
                    dcc.Interval(id="band-poll", interval=250, disabled=True),
                    dcc.Graph(id="band-graph", style={"display": "none"}),
                ], className="section"),
                html.Div([
                    html.H4("Export"),
                    html.Button("Run as CSV", id="export-csv"),
                    html.Button("Run as Parquet", id="export-parquet"),
                    html.Button("Parameters as SSV", id="export-ssv"),
                    html.Label("scenario name "), dcc.Input(id="export-name", type="text", value="tuned",
                                                             size="12"),
                    html.Button("Package with this set", id="export-ssp"),
                    html.Div(id="export-refusal", className="refusal"),
                ], className="section export"),
            ], className="plots"),
        ], className="main"),
    ])


def perturbable_keys(controls: list[Control]) -> list[str]:
    """The parameters the band may perturb: the plant's Real ones with a value other than zero."""
    return [c.key for c in controls if c.component == "plant" and c.type == "Real"
            and isinstance(c.value, float) and c.value != 0.0]


def _add_control_callbacks(app, names: dict[str, str]) -> None:
    """Package, scenario and the controls; slider and text field kept in step in the browser."""
    from dash import MATCH, Input, Output, State

    @app.callback(Output("scenario", "options"), Output("scenario", "value"), Input("package", "value"),
                  prevent_initial_call=True)
    def choose_package(package):
        scenarios, default = package_scenarios(package) if package in names else ([], None)
        check_choice(names, package, default)
        return scenarios, default

    @app.callback(Output("controls", "children"), Output("band-params", "options"), Output("band-params", "value"),
                  Output("show", "options"), Input("package", "value"), Input("scenario", "value"),
                  Input("sensor", "value"))
    def build_controls(package, scenario, sensor="ideal"):
        check_choice(names, package, scenario)
        controls = with_sensor_condition(package_controls(package, scenario), sensor)
        perturbable = perturbable_keys(controls)
        preferred = [k for k in ("plant.beta_e", "plant.K", "plant.m", "plant.c", "plant.ks") if k in perturbable]
        show = [{"label": "observer F̂", "value": "estimate"},
                {"label": "continuous truth", "value": "continuous", "disabled": not has_paper_plant(package)}]
        return (controls_layout(controls), [{"label": k.split(".", 1)[1], "value": k} for k in perturbable],
                preferred, show)

    # Slider and text field follow each other in the browser (no server round trip before the run):
    # the slider moves log10 of the value for a positive parameter ("log"), the value itself otherwise.
    app.clientside_callback(
        """
        function (text, position, scale, low, high) {
            const triggered = dash_clientside.callback_context.triggered.map(t => t.prop_id).join();
            const nothing = dash_clientside.no_update;
            if (triggered.includes('"slider"')) {
                const value = scale === "log" ? Math.pow(10, position) : position;
                return [String(Number(value.toPrecision(4))), nothing];
            }
            const value = Number(String(text).trim());
            if (!Number.isFinite(value) || (scale === "log" && value <= 0)) { return [nothing, nothing]; }
            const moved = scale === "log" ? Math.log10(value) : value;
            return [nothing, Math.min(Math.max(moved, low), high)];
        }
        """,
        Output({"type": "real", "key": MATCH}, "value"), Output({"type": "slider", "key": MATCH}, "value"),
        Input({"type": "real", "key": MATCH}, "value"), Input({"type": "slider", "key": MATCH}, "value"),
        State({"type": "slider", "key": MATCH}, "className"), State({"type": "slider", "key": MATCH}, "min"),
        State({"type": "slider", "key": MATCH}, "max"), prevent_initial_call=True)


def _session_run(state, package: str, scenario, controls, values: dict, parameters: dict, step: float,
                 stop: float, with_continuous: bool):
    """``(outcome, continuous traces or None, run seconds, decimation seconds)`` of a tab's redraw.

    The session's last outcome again when the values make the same run (no time spent); the
    continuous law's traces when asked for and the package has the paper's plant, kept for that run.
    ``parameters`` are ``overrides(controls, values)``.
    """
    key = run_key(package, scenario, parameters, step, stop)
    if state.last is not None and state.last["key"] == key:
        outcome, run_seconds, decimation_seconds = state.last, 0.0, 0.0
    else:
        outcome = tab_run(package, scenario, controls, values, step, stop)
        state.last = kept_of(outcome)
        run_seconds, decimation_seconds = outcome["run_seconds"], outcome["decimation_seconds"]
    continuous = None
    if with_continuous and has_paper_plant(package):
        if key not in state.continuous:
            state.continuous = {key: continuous_traces(package, scenario, parameters, stop)}
        continuous = state.continuous[key]
    return outcome, continuous, run_seconds, decimation_seconds


def _run_status(outcome: dict, package_name: str, scenario, step: float, stop: float, parameters: dict):
    """The status line of a redraw: the FMU's failure and the rows drawn, or the run and the values changed."""
    from dash import html

    failure = outcome["failure"]
    if failure:
        return html.Div(f"FMU failure at t = {failure[1]:.6g} s: {failure[0]} — the {outcome['rows']} rows up "
                        "to it are drawn", className="failure", id="failure")
    return html.Div(f"{package_name}, scenario {scenario}, {round(stop / step)} steps of {step:g} s"
                    + (f"; changed: {', '.join(f'{k} = {_text(v)}' for k, v in parameters.items())}"
                       if parameters else ""), id="ok")


def _add_redraw_callbacks(app, names: dict[str, str]) -> None:
    """The run and its plot after every change; pins."""
    import dash
    from dash import ALL, Input, Output, State, ctx, html, no_update

    @app.callback(
        Output("graph", "figure"), Output("metrics", "children"), Output("status", "children"),
        Output("timing", "children"), Output({"type": "refusal", "key": ALL}, "children"),
        Output("step-refusal", "children"), Output("stop-refusal", "children"), Output("pin-count", "children"),
        Input({"type": "real", "key": ALL}, "value"), Input({"type": "other", "key": ALL}, "value"),
        Input("step", "value"), Input("stop", "value"), Input("show", "value"), Input("pins-version", "data"),
        State({"type": "refusal", "key": ALL}, "id"), State("package", "value"), State("scenario", "value"),
        State("session", "data"))
    def redraw(reals, others, step_text, stop_text, show, _pins, _refusal_ids, package, scenario, sid):
        started = time.perf_counter()
        # The refusals' outputs as posted: the answer must have one value for each, whatever the state says.
        refusal_outputs = ctx.outputs_list[4] if isinstance(ctx.outputs_list[4], list) else []
        try:
            state = session(sid)
            check_choice(names, package, scenario)
        except RefusedRequest as error:
            return _refused_redraw(str(error), len(refusal_outputs))
        controls = package_controls(package, scenario)
        posted = list(ctx.inputs_list[0]) + list(ctx.inputs_list[1])
        entries = {_posted_key(item): item.get("value") if isinstance(item, dict) else None for item in posted}
        if not entries:  # the controls are not on the page yet
            raise dash.exceptions.PreventUpdate
        known = {c.key for c in controls}
        unknown = [key for key in entries if key not in known]
        if unknown:
            if all(isinstance(key, str) and key in served_keys(names) for key in unknown):
                raise dash.exceptions.PreventUpdate  # the controls of another package are still on the page
            listed = ", ".join(_shown(key) for key in unknown[:5]) + (f" and {len(unknown) - 5} more"
                                                                     if len(unknown) > 5 else "")
            return _refused_redraw(f"not a parameter of {names[package]}: {listed}; nothing was run",
                                   len(refusal_outputs))
        values, errors = parse_values(controls, entries)
        refusals = [errors.get(_posted_key(item), "") for item in refusal_outputs]
        step, stop, grid_refusal = parse_grid(step_text, stop_text)
        pins_text = f"{len(state.pins)} pinned" if state.pins else ""
        if errors or grid_refusal["step"] or grid_refusal["stop"]:
            count = len(errors) + bool(grid_refusal["step"]) + bool(grid_refusal["stop"])
            status = html.Div(f"{count} value(s) refused: the plot shows the last good run", className="failure",
                              id="refused")
            return (no_update, no_update, status, no_update, refusals, grid_refusal["step"], grid_refusal["stop"],
                    pins_text)
        shown = show if isinstance(show, list) else []
        parameters = overrides(controls, values)
        try:
            outcome, continuous, run_seconds, decimation_seconds = _session_run(
                state, package, scenario, controls, values, parameters, step, stop, "continuous" in shown)
        except Exception as error:  # anything but an FMU failure (which run_once reports): said, not raised
            print(f"ehsfmu app: run failed: {type(error).__name__}: {error}", file=sys.stderr, flush=True)
            status = html.Div(f"the run failed: {type(error).__name__}: {_cut(str(error))} — the plot shows the "
                              "last good run", className="failure", id="failure")
            return (no_update, no_update, status, no_update, refusals, "", "", pins_text)
        failure = outcome["failure"]
        built = time.perf_counter()
        fig = figure(outcome["traces"], state.pins, "estimate" in shown, continuous,
                     failure[1] if failure else None)
        figure_seconds = time.perf_counter() - built
        status = _run_status(outcome, names[package], scenario, step, stop, parameters)
        timing = (f"server {1e3 * (time.perf_counter() - started):.0f} ms: run {1e3 * run_seconds:.0f} ms, "
                  f"decimation {1e3 * decimation_seconds:.1f} ms, figure {1e3 * figure_seconds:.1f} ms")
        return (fig, metrics_text(outcome["metrics"]), status, timing, refusals, "", "", pins_text)

    @app.callback(Output("pins-version", "data"), Input("pin", "n_clicks"), Input("clear-pins", "n_clicks"),
                  State("pins-version", "data"), State("session", "data"), prevent_initial_call=True)
    def pin(_pin, _clear, version, sid):
        from dash import set_props

        state = session(sid)
        if ctx.triggered_id == "clear-pins":
            state.pins.clear()
        elif len(state.pins) >= MAX_PINS:
            set_props("pin-count", {"children": f"{len(state.pins)} pinned, the most kept: clear them to pin more"})
            raise dash.exceptions.PreventUpdate
        elif state.last is not None and state.last["traces"]:
            label = ", ".join(f"{k.split('.', 1)[1]}={_text(v)}" for k, v in state.last["parameters"].items())
            state.pins.append({"traces": state.last["traces"], "label": label or "scenario values"})
        return (version if isinstance(version, int) and not isinstance(version, bool) else 0) + 1


def _posted_key(item) -> object:
    """The parameter name of a pattern-matching id as posted (``{"id": {"type": ..., "key": NAME}, ...}``)."""
    identity = item.get("id") if isinstance(item, dict) else None
    key = identity.get("key") if isinstance(identity, dict) else None
    return key if isinstance(key, str) else repr(identity)


def _cut(text: str, limit: int = 400) -> str:
    return text if len(text) <= limit else text[:limit - 1] + "…"


def _refused_redraw(text: str, refusal_count: int) -> tuple:
    """The redraw's answer to a request the page does not make: the message in the status line, nothing else."""
    from dash import html, no_update

    return (no_update, no_update, html.Div(text, className="failure", id="refused"), no_update,
            [no_update] * refusal_count, no_update, no_update, no_update)


def served_keys(names: dict[str, str]) -> set[str]:
    """Every parameter name of every package served (any scenario has the same names)."""
    return {control.key for package in names for control in package_controls(package, None)}


def kept_of(outcome: dict) -> dict:
    """What a session keeps of a run: all but its rows (export runs it again; the traces are drawn from them)."""
    return {name: value for name, value in outcome.items() if name != "result"}


def rows_of(last: dict):
    """The rows of a session's last run: run again (a run is deterministic) unless the session kept them."""
    if "result" in last:
        return last["result"]
    return run_once(last["package"], last["scenario"], last["parameters"], last["step"], last["stop"])["result"]


def _add_band_callbacks(app) -> None:
    """The Monte-Carlo band: started on a thread, polled until drawn."""
    from dash import Input, Output, State, html, no_update

    @app.callback(Output("band-poll", "disabled"), Output("band-progress", "children", allow_duplicate=True),
                  Input("band-run", "n_clicks"), State("band-draws", "value"), State("band-percent", "value"),
                  State("band-seed", "value"), State("band-params", "value"), State("session", "data"),
                  prevent_initial_call=True)
    def start_band(_clicks, draws, percent, seed, keys, sid):
        state = session(sid)
        if state.band_running:
            return no_update, "a band is running"
        if state.last is None or state.last["failure"]:
            return True, "run the loop first (the band perturbs the last good run)"
        if not keys:
            return True, "choose the plant parameters to perturb"
        perturbable = perturbable_keys(state.last["controls"])
        if not isinstance(keys, list) or not all(isinstance(k, str) and k in perturbable for k in keys):
            wrong = [k for k in keys if k not in perturbable] if isinstance(keys, list) else [keys]
            return True, (f"refused: {', '.join(_shown(k) for k in wrong[:5])} is not a Real plant parameter of "
                          "the package shown")
        try:
            draws = band_setting("draws N", draws, int, 1, 1000)
            fraction = band_setting("P [%]", percent, float, 0.0, 100.0, open_ends=True) / 100.0
            seed = band_setting("seed", seed, int, 0, 2 ** 63 - 1)
        except ValueError as error:
            return True, f"refused: {error}"
        nominal = {k: float(state.last["values"][k]) for k in keys}
        last = state.last
        base = {k: v for k, v in last["parameters"].items() if k not in nominal}
        entry = open_system(last["package"], last["scenario"])
        state.band_running, state.band_error, state.band_progress = True, None, (0, draws)

        def work():
            try:
                state.band = run_band(entry.system, entry.lock, base, nominal, fraction, draws, last["step"],
                                      last["stop"], seed=seed, bound=BAND_BOUND,
                                      on_done=lambda n: setattr(state, "band_progress", (n, draws)))
                state.band_nominal = last["traces"]
            except Exception as error:  # the page reports it; the server keeps serving
                state.band_error = f"{type(error).__name__}: {error}"
            finally:
                state.band_running = False

        threading.Thread(target=work, daemon=True).start()
        return False, f"0 of {draws} draws"

    @app.callback(Output("band-progress", "children"), Output("band-summary", "children"),
                  Output("band-graph", "figure"), Output("band-graph", "style"),
                  Output("band-poll", "disabled", allow_duplicate=True),
                  Input("band-poll", "n_intervals"), State("session", "data"), prevent_initial_call=True)
    def poll_band(_ticks, sid):
        state = session(sid)
        done, total = state.band_progress
        if state.band_running:
            return f"{done} of {total} draws", no_update, no_update, no_update, False
        if state.band_error:
            return "", html.Div(f"band failed: {state.band_error}", className="failure"), no_update, no_update, True
        band = state.band
        if band is None:
            return "", no_update, no_update, no_update, True
        summary = [html.Div(f"{band.within} of {band.draws} draws within ±{band.bound:g} N "
                            f"(max |e| after 2 s): share {100 * band.share:.0f} %", id="band-share")]
        if band.failures:
            summary.append(html.Div(f"{len(band.failures)} draw(s) failed:", className="failure"))
            summary.append(html.Ul([html.Li(text) for text in band.failures[:20]]))
        return (f"{total} of {total} draws", summary, band_figure(band, state.band_nominal),
                {"display": "block"}, True)


def _add_export_callback(app) -> None:
    """The run, the parameters or the tuned package as a download."""
    from dash import Input, Output, State, ctx, dcc, no_update

    @app.callback(Output("download", "data"), Output("export-refusal", "children"),
                  Input("export-csv", "n_clicks"), Input("export-parquet", "n_clicks"), Input("export-ssv", "n_clicks"),
                  Input("export-ssp", "n_clicks"), State("export-name", "value"), State("session", "data"),
                  prevent_initial_call=True)
    def export(_csv, _parquet, _ssv, _ssp, name, sid):
        from ..cosim.ssp import SspError

        state = session(sid)
        last = state.last
        if last is None:
            return no_update, "nothing to export yet: no run"
        stem = Path(last["package"]).stem
        if ctx.triggered_id in ("export-csv", "export-parquet"):
            suffix = ".csv" if ctx.triggered_id == "export-csv" else ".parquet"
            try:
                data = run_bytes(rows_of(last), suffix)
            except ValueError as error:  # Parquet without pyarrow
                return no_update, str(error)
            return dcc.send_bytes(data, f"{stem}_{last['scenario']}{suffix}"), ""
        types = {c.key: c.type for c in last["controls"]}
        changed = {k: (types[k], v) for k, v in last["parameters"].items()}
        if ctx.triggered_id == "export-ssv":
            every = {k: (types[k], v) for k, v in last["values"].items()}
            text = ssv_text(f"{stem}_{last['scenario']}_tuned", every,
                            "every parameter of the tuning page, named component.variable (bind at system level)")
            return dcc.send_string(text, f"{stem}_{last['scenario']}_tuned.ssv"), ""
        try:
            data = tuned_package(last["package"], last["scenario"], name, changed, last["step"], last["stop"])
        except (ValueError, SspError) as error:
            return no_update, str(error)
        return dcc.send_bytes(data, f"{stem}_{name.strip()}.ssp"), ""


def report_callback_error(error: Exception):
    """What a callback raised, said in the page's status line and in one line on stderr (no traceback).

    Dash's global callback error handler: the callback's outputs stay as they were (None is
    no update) and the server keeps serving. A :class:`RefusedRequest` is a request the page
    does not make; anything else is a fault of the server's, said as such.
    """
    from dash import html, set_props

    if isinstance(error, RefusedRequest):
        text = f"refused: {_cut(str(error))}"
    else:
        text = f"the server could not answer: {type(error).__name__}: {_cut(str(error))}"
    print(f"ehsfmu app: {text}", file=sys.stderr, flush=True)
    set_props("status", {"children": html.Div(text, className="failure", id="refused")})
    return None


def _answer_bad_request(error: Exception):
    """A request that never reached a callback (not one the page makes): 400 and one line, not a traceback.

    HTTP errors (404, 405, a body that is not JSON, ...) keep their own status, also in one line.
    """
    from werkzeug.exceptions import HTTPException

    if isinstance(error, HTTPException):
        if error.code is None or error.code < 400:  # a redirect: as it is
            return error
        return f"ehsfmu app: {error.code} {error.name}\n", error.code, {"Content-Type": "text/plain; charset=utf-8"}
    text = f"ehsfmu app: not a request of this page: {type(error).__name__}: {_cut(str(error), 200)}"
    print(text, file=sys.stderr, flush=True)
    return text + "\n", 400, {"Content-Type": "text/plain; charset=utf-8"}


def serve(packages: list[Path], host: str = "127.0.0.1", port: int = 8050, token: str | None = None,
          log=print) -> None:
    """Serve the page until interrupted; prints its URL first.

    ``token`` is the one the page requires (:func:`ehsfmu.app.access.page_token` chooses it:
    None only on a loopback address); the URL printed carries it.
    """
    import logging

    from .access import install_access_check, is_loopback, page_url

    if token is None and not is_loopback(host):
        raise ValueError(f"--host {host} serves other machines: the page needs a token there")
    global _lanes
    from ..studies.pool import default_workers
    from .lanes import Lanes

    app = create_app(packages)
    install_access_check(app.server, host, port, token)
    for package in app_packages(packages):  # load before the first request: the first redraw is fast too
        open_system(package, None)
    _lanes = Lanes(app_packages(packages), default_workers())  # a run per core at once, whatever the sessions
    _lanes.warm()
    logging.getLogger("werkzeug").setLevel(logging.ERROR)
    app.logger.setLevel(logging.WARNING)  # Dash's own "running on" line would show the URL without its token
    where = "" if is_loopback(host) else f" (bound to {host}: anyone who reaches the port needs the token)"
    log(f"ehsfmu app: serving {len(packages)} package(s) on {page_url(host, port, token)}{where} (Ctrl-C to stop)")
    app.run(host=host, port=port, debug=False)


def app_packages(packages) -> list[str]:
    return [str(Path(p).resolve()) for p in packages]

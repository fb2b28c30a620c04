"""The page's **Tune** section: its fields, the request they make, the progress and result shown, the callbacks.

The user ticks the Real parameters to tune in the controls (each with its range ``LOW:HIGH``,
by default its slider's span) and presses **Tune**: a :class:`~ehsfmu.app.tuner.TuningJob`
runs ``ehsfmu tune``'s tuner in the background from the last good run of the tab (its package,
its step, the values it changed held fixed), polled by the page; **Cancel** ends it. When it
ends the tuned values go into their fields (the sliders follow, the loop is redrawn) and the
``best: --set ...`` line ``ehsfmu tune`` prints last is shown.

The callbacks are plain functions of their inputs (:func:`start_tune`, :func:`poll_tune`,
:func:`cancel_tune`), registered by :func:`add_tune_callbacks`, so the tests call them as the
page does.
"""
from __future__ import annotations

from ..studies.tuning import DEFAULT_DRAWS as TUNE_DRAWS
from ..studies.tuning import DEFAULT_TRIALS as TUNE_TRIALS
from .session import range_of
from .page import MAX_TUNINGS, _sessions, _sessions_lock, _text, band_setting, parse_grid, session
from .tuner import DEFAULT_DRAWS, DEFAULT_FRACTION, DEFAULT_STOP, DEFAULT_TRIALS, TuneRequest, TuningJob

__all__ = ["tune_section", "tune_request", "progress_text", "start_tune", "poll_tune", "cancel_tune",
           "add_tune_callbacks"]

#: The start of the steady window of the tuner's objective [s].
WINDOW = 2.0

HELP = ("Tick ☐ beside the Real parameters on the left to tune them, each within its range LOW:HIGH (by default "
        "its slider's span), then Tune. The tuner is ehsfmu tune's (differential evolution, seeded): it minimizes "
        "the worst max |e| after 2 s over fig3, fig6, uncertain, the realistic actuator on fig3 and fig6 (where "
        "its package lies beside this one) and N draws of ±P % on the plant's {perturbed}, at the page's step h, "
        "with no failure, no chattering and |Vin| within the valve's range. The values changed on the page stay "
        "fixed (--set). Small defaults for interactive use: "
        f"{DEFAULT_DRAWS} draws (7 cases with the realistic actuator's), {DEFAULT_STOP:g} s runs, "
        f"{DEFAULT_TRIALS} trials (ehsfmu tune's: {TUNE_DRAWS} draws, the package's stop time, {TUNE_TRIALS} "
        "trials); measured on two busy cores: 6-9 s at h = 1e-3 s, 10-32 s at h = 1e-4 s.")


def _field(label: str, id_: str, value: str):
    from dash import dcc, html

    return html.Label([label, dcc.Input(id=id_, type="text", value=value, debounce=True)])


def tune_section():
    """The Tune section of the page."""
    from dash import dcc, html

    from ..studies.robustness import PERTURBED

    return html.Div([
        html.H4("Tune: the worst case over the cases of ehsfmu tune"),
        html.Div(HELP.format(perturbed=", ".join(PERTURBED)), className="help"),
        html.Div([_field("draws N", "tune-draws", str(DEFAULT_DRAWS)),
                  _field("± P [%]", "tune-percent", f"{100 * DEFAULT_FRACTION:g}"),
                  _field("seed", "tune-seed", "0"), _field("trials", "tune-trials", str(DEFAULT_TRIALS)),
                  _field("stop [s]", "tune-stop", f"{DEFAULT_STOP:g}")], className="row"),
        html.Button("Tune", id="tune-run"), html.Button("Cancel", id="tune-cancel"),
        html.Span(id="tune-progress"),
        html.Div(id="tune-result"),
        dcc.Interval(id="tune-poll", interval=400, disabled=True),
    ], className="section")


# ---- the request ---------------------------------------------------------------------------------


def tuned_bounds(controls, ticked: list[str], ranges: dict) -> tuple:
    """``((name, low, high), ...)`` of the ticked parameters, in the order ticked."""
    by_key = {control.key: control for control in controls}
    bounds = []
    for key in ticked:
        control = by_key.get(key)
        if control is None or control.type != "Real":
            raise ValueError(f"{key}: only the Real parameters of the package shown are tuned")
        bounds.append((key, *range_of(control, ranges.get(key))))
    if not bounds:
        raise ValueError("tick the parameters to tune (the box at the end of each Real parameter's row)")
    return tuple(bounds)


def tune_request(last: dict | None, ticked: list[str], ranges: dict, draws, percent, seed, trials, stop,
                 workers: int | None = None) -> TuneRequest:
    """The request of the page's fields from the tab's last good run; ``ValueError`` with the allowed values."""
    from ..studies.pool import default_workers

    if last is None or last["failure"]:
        raise ValueError("run the loop first: the tuning starts from the last good run (its package, step and values)")
    bounds = tuned_bounds(last["controls"], ticked, ranges)
    draws = band_setting("draws N", draws, int, 0, 1000)
    fraction = band_setting("P [%]", percent, float, 0.0, 100.0, open_ends=True) / 100.0
    seed = band_setting("seed", seed, int, 0, 2 ** 32 - 1)
    trials = band_setting("trials", trials, int, max(5, len(bounds)), 100_000)
    stop = band_setting("stop", stop, float, WINDOW, 1e4, open_ends=True)
    refusal = parse_grid(last["step"], stop)[2]["stop"]
    if refusal:
        raise ValueError(f"stop = {stop:g} s at the page's h = {last['step']:g} s: {refusal}")
    tuned = {name for name, _, _ in bounds}
    fixed = {key: value for key, value in last["parameters"].items() if key not in tuned}
    return TuneRequest(last["package"], bounds, last["step"], stop, draws, fraction, seed, trials, fixed,
                       workers or default_workers(), WINDOW)


# ---- what the page shows -------------------------------------------------------------------------


def best_text(best) -> str:
    """The best point so far in words."""
    from ..studies.tuning import INFEASIBLE

    if best is None:
        return "none yet"
    energy, point = best
    if energy >= INFEASIBLE:
        return "no point meets the constraints yet"
    values = ", ".join(f"{key} = {value:.4g}" for key, value in point.items())
    return f"worst max |e| {energy:.4g} N at {values}"


def progress_text(job: TuningJob) -> str:
    """Trials done of the budget, runs, time and the best so far; or how the tuning ended."""
    seconds = f"{job.seconds:.1f} s"
    if job.cancelled:
        return f"cancelled after {job.trials_done()} of {job.trials} trials ({job.runs} runs), {seconds}"
    if job.error is not None:
        return f"stopped after {seconds}"
    if job.outcome is not None:
        cases = job.outcome["cases"]
        return f"done: {job.outcome['trials']} trials over {len(cases)} cases ({', '.join(cases)}) in {seconds}"
    if not job.total:
        return f"preparing the cases and their limits ({seconds})"
    return (f"{job.trials_done()} of {job.trials} trials done ({job.runs} runs, at most {job.total}), {seconds}; "
            f"best so far: {best_text(job.best)}")


def result_children(job: TuningJob, applied: bool) -> list:
    """The result: the ``best: --set ...`` line and whether the fields took it, or why there is none."""
    from dash import html

    if job.error is not None:
        return [html.Div(f"tuning failed: {job.error}", className="failure")]
    if job.outcome is None:
        return []
    if not job.outcome["feasible"]:
        return [html.Div(job.outcome["message"], className="failure")]
    where = ("the fields and sliders are set to it and the loop is redrawn at the page's stop time" if applied
             else "not applied: the page shows another package now")
    edges = [html.Div(edge, className="failure tune-edge") for edge in job.outcome.get("edges", [])]
    return [html.Div(job.outcome["line"], id="tune-line", className="metrics"), *edges,
            html.Div(where, className="timing")]


# ---- the callbacks -------------------------------------------------------------------------------


def start_tune(_clicks, ticks, tick_ids, ranges, range_ids, draws, percent, seed, trials, stop, sid):
    """Tune pressed: ``(poll disabled, progress, result)``; a refusal names the field and its allowed values."""
    from dash import html, no_update

    state = session(sid)
    if state.tuning is not None and state.tuning.running:
        return no_update, "a tuning is running: Cancel it first", no_update
    try:
        ticked = [key for key, value in zip(_keys(tick_ids), _listed(ticks)) if value]
        typed = dict(zip(_keys(range_ids), _listed(ranges)))
        request = tune_request(state.last, ticked, typed, draws, percent, seed, trials, stop)
        with _sessions_lock:  # each tuning forks a worker per core: a few at once, over every tab
            running = sum(1 for other in _sessions.values() if other.tuning is not None and other.tuning.running)
            if running >= MAX_TUNINGS:
                raise ValueError(f"{running} tunings are running in other tabs, the most at once on this server: "
                                 "try again when one has ended")
            state.tuning = TuningJob(request)
    except (ValueError, OSError) as error:
        return True, "", [html.Div(f"refused: {error}", className="failure")]
    return False, progress_text(state.tuning), []


def _listed(values) -> list:
    """A pattern-matching list as posted, or an empty one if it is not a list."""
    return values if isinstance(values, list) else []


def _keys(ids) -> list[str]:
    """The parameter names of pattern-matching ids as posted; ``ValueError`` for an id the page does not make."""
    keys = []
    for identity in _listed(ids):
        key = identity.get("key") if isinstance(identity, dict) else None
        if not isinstance(key, str):
            raise ValueError(f"{str(identity)[:60]!r} is not an id of the page's controls")
        keys.append(key)
    return keys


def poll_tune(_ticks, sid, package, real_ids):
    """The poll: ``(progress, result, poll disabled, the Real fields' values)``; the result enters them once."""
    from dash import no_update

    job = session(sid).tuning
    real_ids = _listed(real_ids)
    unchanged = [no_update] * len(real_ids)
    if job is None:
        return "", no_update, True, unchanged
    if job.running:
        return progress_text(job), no_update, False, unchanged
    values = unchanged
    ours = package == job.request.ssp
    if job.outcome is not None and job.outcome["feasible"] and ours and not job.applied:
        best = job.outcome["best"]
        values = [_text(best[key]) if key in best else no_update for key in _keys(real_ids)]
        job.applied = True
    return progress_text(job), result_children(job, ours), True, values


def cancel_tune(_clicks, sid):
    """Cancel pressed: the tuning's processes end (within 2 s); the progress line says so."""
    from dash import no_update

    job = session(sid).tuning
    if job is None or not job.running:
        return no_update
    job.cancel()
    return progress_text(job)


def add_tune_callbacks(app) -> None:
    from dash import ALL, Input, Output, State

    app.callback(Output("tune-poll", "disabled"), Output("tune-progress", "children", allow_duplicate=True),
                 Output("tune-result", "children", allow_duplicate=True), Input("tune-run", "n_clicks"),
                 State({"type": "tune", "key": ALL}, "value"), State({"type": "tune", "key": ALL}, "id"),
                 State({"type": "range", "key": ALL}, "value"), State({"type": "range", "key": ALL}, "id"),
                 State("tune-draws", "value"), State("tune-percent", "value"), State("tune-seed", "value"),
                 State("tune-trials", "value"), State("tune-stop", "value"), State("session", "data"),
                 prevent_initial_call=True)(start_tune)
    app.callback(Output("tune-progress", "children"), Output("tune-result", "children"),
                 Output("tune-poll", "disabled", allow_duplicate=True),
                 Output({"type": "real", "key": ALL}, "value", allow_duplicate=True),
                 Input("tune-poll", "n_intervals"), State("session", "data"), State("package", "value"),
                 State({"type": "real", "key": ALL}, "id"), prevent_initial_call=True)(poll_tune)
    app.callback(Output("tune-progress", "children", allow_duplicate=True), Input("tune-cancel", "n_clicks"),
                 State("session", "data"), prevent_initial_call=True)(cancel_tune)

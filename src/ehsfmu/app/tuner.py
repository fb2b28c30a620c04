"""The page's **Tune** action: :func:`ehsfmu.studies.tuning.tune` in a background process of the session.

A :class:`TuneRequest` holds what the page sends: the package, the ticked parameters and their
ranges, the step, the stop time, the draws (N, ±P, seed) and the budget. Its cases are those of
``ehsfmu tune`` (:func:`~ehsfmu.studies.tuning.default_cases`: fig3, fig6, uncertain, the
realistic actuator on fig3 and fig6 where its package lies beside the tuned one, and N draws of
±P % on the seven plant parameters), and the values the page changed are held fixed as ``--set``
values: the same settings and seed give what ``ehsfmu tune`` gives, bit for bit.

A :class:`TuningJob` runs it in a child process (``python -m ehsfmu.app.tuner``) in a process
group of its own, which forks the tuner's workers: the server's threads keep serving, and
**Cancel** ends the whole group at once (SIGTERM, then SIGKILL) whatever run is under way. The
child reads the request as one JSON line on its standard input, writes its events as JSON lines
(``plan``, ``progress``, ``done`` or ``error``) on its standard output, and ends its group
when its standard input closes (the server gone). ``tune`` takes no progress callback: in the
child, :func:`ehsfmu.studies.progress.progress_bar` and :func:`scipy.optimize.differential_evolution`,
which ``tune`` looks up when called, are replaced by wrappers that count the finished runs and
note the best point of each generation; nothing else of the search changes.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import asdict, dataclass, field

__all__ = ["DEFAULT_DRAWS", "DEFAULT_TRIALS", "DEFAULT_STOP", "DEFAULT_FRACTION", "TuneRequest", "TuningJob",
           "run_request", "edges", "EDGE_SHARE"]

#: The page's defaults, small for interactive use: perturbed plants, points evaluated, run length [s].
DEFAULT_DRAWS, DEFAULT_TRIALS, DEFAULT_STOP = 2, 40, 4.0
#: Half-width of the draws (as ``ehsfmu tune``'s, a fraction).
DEFAULT_FRACTION = 0.2
#: A tuned value within this share of its range from an end (in the optimizer's coordinate: log10 on a
#: log-scale range) is at the edge of its range: the best may lie beyond it.
EDGE_SHARE = 0.01
#: Seconds between two progress events of the child (and at every generation's end).
PROGRESS_INTERVAL = 0.2


@dataclass(frozen=True)
class TuneRequest:
    """One tuning as the page asks for it (module docstring).

    ``bounds`` are ``(name, low, high)``; ``fixed`` the ``--set`` values; ``fraction`` the
    half-width of the draws (0.2: ±20 %); ``workers`` the tuner's worker processes.
    """

    ssp: str
    bounds: tuple
    step: float
    stop: float = DEFAULT_STOP
    draws: int = DEFAULT_DRAWS
    fraction: float = DEFAULT_FRACTION
    seed: int = 0
    trials: int = DEFAULT_TRIALS
    fixed: dict = field(default_factory=dict)
    workers: int = 1
    window: float = 2.0

    def to_json(self) -> str:
        return json.dumps(asdict(self))

    @classmethod
    def from_json(cls, text: str) -> "TuneRequest":
        data = json.loads(text)
        data["bounds"] = tuple(tuple(bound) for bound in data["bounds"])
        return cls(**data)

    def realistic(self) -> bool:
        """Whether the realistic-actuator cases are in: its package lies beside this one."""
        from ..studies.tuning import hf_package

        twin = hf_package(self.ssp)
        return twin is not None and twin.is_file()

    def cases(self) -> list:
        """The cases of ``ehsfmu tune`` for this request (:func:`~ehsfmu.studies.tuning.default_cases`)."""
        from ..studies.tuning import default_cases, draw_cases

        return (default_cases(self.ssp, 0, self.seed, self.realistic())
                + draw_cases(self.ssp, self.draws, self.seed, self.fraction))


class _Observer:
    """What the child reports while ``tune`` runs: finished runs (a progress bar's protocol) and the best point."""

    def __init__(self, emit, bounds, runs_per_point: int):
        self.emit, self.bounds, self.runs_per_point = emit, bounds, runs_per_point
        self.runs = self.total = self.evaluated = 0
        self.best: tuple[float, dict] | None = None
        self._reported = 0.0

    # the progress bar ``tune`` opens: its total the trials planned, ``bar.update(n)`` per generation's trials
    def bar(self, total, description="", unit="", stream=None) -> "_Observer":
        trials = int(total)
        self.total = trials * self.runs_per_point  # runs at most: screening drops some
        self.emit("plan", total=self.total, trials=trials, runs_per_trial=self.runs_per_point)
        return self

    def __enter__(self) -> "_Observer":
        return self

    def __exit__(self, *exc) -> None:
        self.report()

    def update(self, n: int = 1) -> None:
        self.runs += n * self.runs_per_point  # trials done, as runs at most
        if time.monotonic() - self._reported >= PROGRESS_INTERVAL:
            self.report()

    # the optimizer: its objective wrapped, each generation's best noted
    def optimizer(self, minimize):
        def differential_evolution(objective, search_range, *args, **kwargs):
            return minimize(self._observed(objective), search_range, *args, **kwargs)

        return differential_evolution

    def _observed(self, objective):
        import numpy as np

        def energies(population):
            values = objective(population)
            columns = np.atleast_2d(population).T
            self.evaluated += len(columns)
            best = int(np.argmin(values))
            if self.best is None or values[best] < self.best[0]:
                self.best = (float(values[best]), {b.name: b.value(c) for b, c in zip(self.bounds, columns[best])})
            self.report()
            return values

        return energies

    def report(self) -> None:
        self._reported = time.monotonic()
        energy, point = self.best if self.best is not None else (None, None)
        self.emit("progress", runs=self.runs, total=self.total, evaluated=self.evaluated, energy=energy, point=point)


def run_request(request: TuneRequest, emit=None):
    """Run ``request`` in this process: :func:`~ehsfmu.studies.tuning.tune` on its cases; the :class:`TuningResult`.

    ``emit(event, **fields)`` receives the ``plan`` and ``progress`` events (module docstring).
    """
    import scipy.optimize

    from ..studies import progress
    from ..studies.tuning import Bound, tune

    cases = request.cases()
    bounds = [Bound(name, float(low), float(high)) for name, low, high in request.bounds]
    observer = _Observer(emit or (lambda event, **fields: None), bounds, len(cases))
    saved = progress.progress_bar, scipy.optimize.differential_evolution
    progress.progress_bar, scipy.optimize.differential_evolution = observer.bar, observer.optimizer(saved[1])
    try:
        return tune(cases, bounds, (request.step,), dict(request.fixed), request.seed, request.trials, request.stop,
                    request.window, request.workers)
    finally:
        progress.progress_bar, scipy.optimize.differential_evolution = saved


def edges(bounds, best: dict) -> list[str]:
    """One sentence per tuned value at an end of its range (:data:`EDGE_SHARE`), saying which end.

    ``bounds`` are :class:`~ehsfmu.studies.tuning.Bound`; ``best`` the tuned values by name.
    """
    import math

    found = []
    for bound in bounds:
        value = best.get(bound.name)
        if value is None:
            continue
        low, high = bound.search_range
        coordinate = math.log10(value) if bound.log and value > 0 else value
        share = (coordinate - low) / (high - low)
        end = "bottom" if share <= EDGE_SHARE else "top" if share >= 1.0 - EDGE_SHARE else None
        if end is not None:
            found.append(f"{bound.name} = {value:.6g} is at the {end} of its range {bound.low:g}:{bound.high:g}; "
                         "the best may lie beyond it: widen the range and tune again")
    return found


def summary(result) -> dict:
    """What the page shows of a :class:`~ehsfmu.studies.tuning.TuningResult` (JSON-ready)."""
    return {"line": result.line(), "best": result.best, "feasible": result.feasible, "worst": result.evaluation.worst,
            "trials": result.trials, "cases": [case.name for case in result.cases],
            "message": "" if result.feasible else result.infeasible_message(),
            "edges": edges(result.bounds, result.best)}


# ---- the parent's side ----------------------------------------------------------------------------


def _group_alive(group: int) -> bool:
    """Whether a process of process group ``group`` still runs (zombies aside)."""
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as stat:
                fields = stat.read().rpartition(")")[2].split()
        except OSError:
            continue
        if int(fields[2]) == group and fields[0] != "Z":
            return True
    return False


class TuningJob:
    """A tuning in a child process of the server, its progress, its result, and how to stop it."""

    def __init__(self, request: TuneRequest, python: str = sys.executable):
        self.request = request
        self.started, self.ended = time.monotonic(), None
        self.total = self.runs = self.evaluated = self.trials = self.runs_per_trial = 0
        self.best: tuple[float, dict] | None = None
        self.outcome: dict | None = None
        self.error: str | None = None
        self.cancelled = self.applied = False
        self._stderr = tempfile.TemporaryFile()
        self.process = subprocess.Popen([python, "-m", "ehsfmu.app.tuner"], stdin=subprocess.PIPE,
                                        stdout=subprocess.PIPE, stderr=self._stderr, text=True,
                                        start_new_session=True)
        self.process.stdin.write(request.to_json() + "\n")
        self.process.stdin.flush()  # kept open: the child ends its group when it closes
        self._reader = threading.Thread(target=self._read, daemon=True, name="tuning-reader")
        self._reader.start()

    @property
    def running(self) -> bool:
        return self.ended is None

    @property
    def seconds(self) -> float:
        return (self.ended or time.monotonic()) - self.started

    def _read(self) -> None:
        try:
            for line in self.process.stdout:
                self._event(json.loads(line))
        except (ValueError, OSError) as error:
            self.error = f"the tuner's report was unreadable: {error}"
        status = self.process.wait()
        if self.outcome is None and self.error is None and not self.cancelled:
            self.error = f"the tuner stopped (exit status {status}): {self._last_words()}"
        self._close_pipes()
        self.ended = time.monotonic()

    def _event(self, event: dict) -> None:
        kind = event.pop("event")
        if kind == "plan":
            self.total, self.trials, self.runs_per_trial = event["total"], event["trials"], event["runs_per_trial"]
        elif kind == "progress":
            self.runs, self.evaluated = event["runs"], event["evaluated"]
            if event["energy"] is not None:
                self.best = (event["energy"], event["point"])
        elif kind == "done":
            self.outcome = event
        elif kind == "error":
            self.error = event["message"]

    def _last_words(self) -> str:
        self._stderr.seek(0)
        lines = [line.strip() for line in self._stderr.read().decode(errors="replace").splitlines() if line.strip()]
        return lines[-1] if lines else "no message"

    def _close_pipes(self) -> None:
        for stream in (self.process.stdin, self.process.stdout, self._stderr):
            try:
                stream.close()
            except (OSError, ValueError):
                pass

    def _signal(self, number: int) -> None:
        try:
            os.killpg(self.process.pid, number)
        except (ProcessLookupError, PermissionError):
            pass

    def cancel(self, timeout: float = 2.0, wait: bool = True) -> None:
        """Stop the child and its workers: SIGTERM to its group, SIGKILL after ``timeout`` s."""
        if not self.running:
            return
        self.cancelled = True
        self._signal(signal.SIGTERM)
        if not wait:
            return
        deadline = time.monotonic() + timeout
        while _group_alive(self.process.pid) and time.monotonic() < deadline:
            time.sleep(0.02)
        if _group_alive(self.process.pid):
            self._signal(signal.SIGKILL)
        self._reader.join(timeout=timeout)

    def trials_done(self) -> int:
        """Points of the generations evaluated so far (the optimizer's trials)."""
        return self.evaluated


# ---- the child ------------------------------------------------------------------------------------


def _read_line(fd: int = 0) -> str:
    """The first line of file descriptor ``fd``, read without Python's buffered streams.

    A buffered stream's lock held by a thread at a fork stays held in the forked worker, whose
    start closes ``sys.stdin``: this process reads its input with ``os.read`` only.
    """
    data = b""
    while b"\n" not in data:
        chunk = os.read(fd, 65536)
        if not chunk:
            break
        data += chunk
    return data.partition(b"\n")[0].decode()


def _end_with_parent(fd: int = 0) -> None:
    """Wait for the standard input to close (the server cancelled or gone), then end this process's group.

    The group only where this process leads it (started as :class:`TuningJob` starts it), else this process.
    """
    try:
        while os.read(fd, 65536):
            pass
    finally:
        if os.getpgrp() == os.getpid():
            os.killpg(os.getpid(), signal.SIGTERM)
        else:
            os.kill(os.getpid(), signal.SIGTERM)


def _child() -> int:
    from ..cosim.master import ParameterError
    from ..cosim.ssp import SspError
    from ..studies.pool import release_prepared
    from ..studies.tuning import TuningError

    protocol = os.fdopen(os.dup(1), "w", buffering=1)
    os.dup2(2, 1)  # what anything else prints goes to the error stream, not into the events
    sys.stdout = sys.stderr
    request = TuneRequest.from_json(_read_line())
    threading.Thread(target=_end_with_parent, daemon=True).start()

    def emit(event: str, **fields) -> None:
        protocol.write(json.dumps({"event": event, **fields}) + "\n")

    try:
        result = run_request(request, emit)
    except (TuningError, ParameterError, SspError) as error:
        emit("error", message=" ".join(str(error).split()))
        return 2
    finally:
        release_prepared()
    emit("done", **summary(result))
    return 0


if __name__ == "__main__":
    from ..cosim.master import exit_process

    exit_process(_child())

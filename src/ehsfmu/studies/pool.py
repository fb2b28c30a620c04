"""Independent runs on local worker processes, with a progress bar: what sweeps and figures share.

Workers are forked (``fork`` start method): they inherit the loaded package; the pool
ends them (a forked worker's exit skips the parent's exit handlers). A run that raises is an outcome like any
other (:class:`Failed`), so one bad run never ends a study; Ctrl-C cancels the pending
runs, stops the workers and propagates after the finished outcomes were reported.
"""
from __future__ import annotations

import multiprocessing
import os
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass

from .progress import progress_bar

__all__ = ["Failed", "quietly", "run_tasks", "fork_pool", "default_workers", "prepared", "release_prepared"]


@dataclass(frozen=True)
class Failed:
    """The outcome of a task that raised: the exception's type and message."""

    error: str


_PREPARED: dict = {}


def prepared(ssp, scenario: str | None = None, package: bytes | None = None):
    """The :class:`~ehsfmu.cosim.prepared.PreparedSystem` of ``ssp`` and ``scenario`` in this process, kept for reuse.

    One per package file (its path, size and modification time) and process: a worker prepares
    the package at its first run and reuses it for every later run, of any scenario. ``package``:
    the package's bytes (a dask task, whose worker may not see the file), kept in a file of the process.
    """
    from ..cosim.prepared import PreparedSystem

    if package is not None:
        import hashlib
        import tempfile
        from pathlib import Path

        key = (os.getpid(), "bytes", hashlib.sha256(package).hexdigest())
        if key not in _PREPARED:
            folder = Path(tempfile.mkdtemp(prefix="ehsfmu_package_"))
            path = folder / (Path(str(ssp)).name or "package.ssp")
            path.write_bytes(package)
            _PREPARED[key] = PreparedSystem(path)
    else:
        if not os.path.isfile(ssp):
            return PreparedSystem(ssp, scenario)  # raises the package's own error (SspError)
        stat = os.stat(ssp)
        key = (os.getpid(), os.path.realpath(ssp), stat.st_size, stat.st_mtime_ns)
        if key not in _PREPARED:
            _PREPARED[key] = PreparedSystem(ssp)
    return _PREPARED[key].scenario(scenario)


def release_prepared() -> None:
    """Close the prepared systems of this process (those inherited from a parent process are left alone)."""
    for key in [key for key in _PREPARED if key[0] == os.getpid()]:
        _PREPARED.pop(key).close()
    _PREPARED.clear()


def default_workers() -> int:
    """One worker per core."""
    return os.cpu_count() or 1


def fork_pool(workers: int) -> ProcessPoolExecutor:
    return ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("fork"))


def quietly(function, *args):
    """``function(*args)`` without the FMUs' warnings: a study's runs at a step outside a form's range are
    what the study asks for, and its tables say where each form holds."""
    import warnings

    from ..cosim.master import FmuWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FmuWarning)
        return function(*args)


def _guarded(function, args):
    try:
        return quietly(function, *args)
    except Exception as error:  # an outcome, not the end of the study
        return Failed(f"{type(error).__name__}: {error}")


def run_tasks(tasks, workers: int | None = None, on_done=None, description: str = "runs", stream=None) -> list:
    """Run ``tasks`` (a list of ``(function, args)``) on ``workers`` processes; outcomes in task order.

    ``on_done(index, outcome)`` is called as each task finishes. With one worker the tasks
    run in this process, one after the other. The progress bar goes to ``stream``
    (default stderr) when it is a terminal.
    """
    workers = default_workers() if workers is None else workers
    outcomes: dict[int, object] = {}
    with progress_bar(len(tasks), description, unit="run", stream=stream) as bar:
        def finish(index, outcome):
            outcomes[index] = outcome
            if on_done is not None:
                on_done(index, outcome)
            bar.update(1)

        if workers <= 1 or len(tasks) <= 1:
            for index, (function, args) in enumerate(tasks):
                finish(index, _guarded(function, args))
        else:
            _run_on_pool(tasks, workers, finish)
    return [outcomes[i] for i in range(len(tasks))]


def _run_on_pool(tasks, workers: int, finish) -> None:
    pool = fork_pool(min(workers, len(tasks)))
    futures = {pool.submit(_guarded, function, args): i for i, (function, args) in enumerate(tasks)}
    try:
        pending = set(futures)
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                try:
                    outcome = future.result()
                except Exception as error:  # a worker that died (for example killed)
                    outcome = Failed(f"worker failed: {type(error).__name__}: {error}")
                finish(futures[future], outcome)
    except KeyboardInterrupt:
        processes = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            process.terminate()
        raise
    pool.shutdown(wait=True)

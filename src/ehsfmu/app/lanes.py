"""The page's runs on worker processes ("lanes"), one per core: several sessions' redraws at once.

A redraw is one compiled co-simulation, bound by the CPU. In the server's own process the runs
of a package take its lock in turn (:mod:`ehsfmu.app.session`), so N sessions redrawing at once
wait for N runs each, on one core. A second loaded system of the package in the same process is
no way out: the FMUs' logger routes messages by instance name within a process, and two
systems of one package have the same names. So each lane is a process of its own (spawned, not
forked from the server's threads) that loads every package served once; a redraw sends it the
run's values and gets back what the page draws (decimated traces, metrics, failure, timings),
about 70 KiB, never the rows.

A lane ignores Ctrl-C (the server's own handling ends the page) and ends itself when the server's
process is gone. A lane that dies under a run (an FMU that crashed its process) is replaced: the
lanes start anew and that run is reported as failed, with a message.
"""
from __future__ import annotations

import multiprocessing
import os
import signal
import threading
import time

__all__ = ["Lanes"]


def _watch_parent(parent: int) -> None:
    """End the lane once the server is gone: nothing to run for."""
    while os.getppid() == parent:
        time.sleep(0.5)
    # A thread cannot end the process's main thread, which waits for the next run or, with the server gone,
    # for ever to write a result to a full pipe: a signal sent to that thread interrupts the wait, and its
    # handler (_end) makes that an ordinary exit, the loaded FMUs' exit handlers included. Again and again:
    # the executor's worker catches a SystemExit raised inside a run, or inside sending its result back.
    while True:
        signal.pthread_kill(threading.main_thread().ident, signal.SIGTERM)
        time.sleep(0.5)


def _end(signum, frame) -> None:
    raise SystemExit(0)


def _prepare(packages: list[str], parent: int) -> None:
    """A lane's start: Ctrl-C left to the server, an eye on the server's life, every package loaded."""
    from .session import open_system

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _end)
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()
    for package in packages:
        open_system(package, None)


def _ready() -> int:
    return os.getpid()


def _lane_run(package: str, scenario: str | None, parameters: dict, step: float, stop: float) -> dict:
    """One run in a lane: what :func:`ehsfmu.app.page.tab_run` adds to a run, without its rows."""
    from .page import run_once, traces_of

    outcome = run_once(package, scenario, parameters, step, stop)
    result = outcome.pop("result")
    decimated = time.perf_counter()
    outcome["traces"] = traces_of(result) if len(result) else {}
    outcome["decimation_seconds"] = time.perf_counter() - decimated
    outcome["rows"] = len(result)
    return outcome


class Lanes:
    """``workers`` lane processes with ``packages`` loaded; :meth:`run` is a run on the first lane free.

    Parameters
    ----------
    packages : list of str
        The packages served (resolved paths), loaded by every lane when it starts.
    workers : int
        Lanes: one per core makes the most of the machine.
    """

    def __init__(self, packages: list[str], workers: int):
        self.packages, self.workers = list(packages), max(1, int(workers))
        self._lock = threading.Lock()
        self._pool = None
        self._start()

    def _start(self) -> None:
        from concurrent.futures import ProcessPoolExecutor

        self._pool = ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context("spawn"),
                                         initializer=_prepare, initargs=(self.packages, os.getpid()))

    def warm(self, timeout: float = 120.0) -> list[int]:
        """Start every lane and wait until each has loaded the packages; their process ids."""
        from concurrent.futures import wait

        # spawned pools start a process per task waiting: as many tasks as lanes start them all
        futures = [self._pool.submit(_ready) for _ in range(self.workers)]
        wait(futures, timeout=timeout)
        return [future.result() for future in futures]

    def run(self, package: str, scenario: str | None, parameters: dict, step: float, stop: float) -> dict:
        """A run's outcome as :func:`ehsfmu.app.page.tab_run` gives it, without ``result`` (the rows)."""
        from concurrent.futures.process import BrokenProcessPool

        pool = self._pool
        try:
            return pool.submit(_lane_run, package, scenario, dict(parameters), step, stop).result()
        except BrokenProcessPool:
            with self._lock:
                if self._pool is pool:  # the first to see it starts the lanes anew
                    pool.shutdown(wait=False, cancel_futures=True)
                    self._start()
            raise RuntimeError("the process running this run ended (an FMU crashed it); the server started a "
                               "new one: change a value to run again") from None

    def close(self) -> None:
        self._pool.shutdown(wait=False, cancel_futures=True)

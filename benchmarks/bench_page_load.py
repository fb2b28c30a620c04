"""Tuning page under load: N sessions redrawing at once on loopback, latency and the server's memory.

    python benchmarks/bench_page_load.py [--sessions 8] [--duration 120] [--warm-up 20] [--stop 10]
                                         [--pause 0] [--ssp ssp/native/EHSForceControl.ssp]

Starts ``ehsfmu app`` on the package in a process of its own (loopback, a free port), then
``--sessions`` clients, each a tab of the page over HTTP (:class:`ehsfmu.app.client.PageClient`:
the page, its layout, its controls, then the requests the browser posts). Each client redraws
in a loop, as a slider released over and over: a new ε each time (drawn from the slider's decade
either side of the scenario's value, its own seeded generator), so every redraw is a new run
(fig3, h = 1e-4 s, ``--stop`` s: the page's defaults, 1e5 steps), and the next as soon as the
answer is in (or ``--pause`` s after it: a user releases a slider about once a second at most).
A redraw is an error unless it answers 200 with the run's status line.

Prints the machine's load (``uptime``) before and after, the redraws and errors, the latency of a
redraw (request to full answer) as p50, p95 and max after the warm-up, the CPU time a redraw costs
the server, its lanes and the clients, and the resident memory
(VmRSS of /proc/PID/status, sampled every second) of the server's process and of it with its
lanes (the worker processes that run the redraws): at the end of the warm-up, its greatest after
it, at the end, and the least-squares slope after the warm-up.
"""
from __future__ import annotations

import argparse
import math
import os
import random
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from ehsfmu.app.client import PageClient  # noqa: E402


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def resident_mib(pid: int) -> float:
    """VmRSS of process ``pid`` in MiB (the kernel's count of its resident pages)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    raise RuntimeError(f"no VmRSS for process {pid}")


def children(pid: int) -> list[int]:
    """The child processes of ``pid`` (the page's lanes)."""
    found = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            found += [int(child) for child in (task / "children").read_text().split()]
        except OSError:  # that thread of the server has just ended
            pass
    return found


def cpu_seconds(pid: int) -> float:
    """User and system CPU time of process ``pid`` so far [s], from /proc/PID/stat."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def tree_cpu(pid: int) -> tuple[float, float]:
    """``(server, its lanes)`` CPU time so far [s] (a lane that just ended counts no more)."""
    lanes = 0.0
    for child in children(pid):
        try:
            lanes += cpu_seconds(child)
        except (OSError, IndexError):
            pass
    return cpu_seconds(pid), lanes


def tree_mib(pid: int) -> tuple[float, float]:
    """``(server, server and its lanes)`` resident memory in MiB."""
    own = resident_mib(pid)
    lanes = 0.0
    for child in children(pid):
        try:
            lanes += resident_mib(child)
        except (OSError, RuntimeError):  # a lane that just ended
            pass
    return own, own + lanes


def load_average() -> str:
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def percentile(values: list[float], share: float) -> float:
    """The nearest-rank percentile of ``values`` (``share`` in 0..1)."""
    ordered = sorted(values)
    return ordered[max(0, math.ceil(share * len(ordered)) - 1)]


def slope_per_minute(samples: list[tuple[float, float]]) -> float:
    """Least-squares slope of ``(seconds, MiB)`` samples, in MiB per minute."""
    n = len(samples)
    if n < 2:
        return 0.0
    mean_t = sum(t for t, _ in samples) / n
    mean_m = sum(m for _, m in samples) / n
    spread = sum((t - mean_t) ** 2 for t, _ in samples)
    return 60.0 * sum((t - mean_t) * (m - mean_m) for t, m in samples) / spread if spread else 0.0


def start_server(ssp: Path) -> tuple[subprocess.Popen, str]:
    port = free_port()
    process = subprocess.Popen([sys.executable, "-m", "ehsfmu.cli", "app", str(ssp), "--port", str(port)],
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT)
    line = process.stdout.readline()
    url = f"http://127.0.0.1:{port}/"
    if url not in line:
        process.kill()
        raise SystemExit(f"the server did not start: {line}{process.stdout.read()}")
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:  # the URL is printed just before it listens
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=1):
                break
        except OSError:
            time.sleep(0.1)
    # what the server prints (its refusals, if any) goes on being read, so its pipe never fills
    threading.Thread(target=lambda: [None for _ in process.stdout], daemon=True).start()
    return process, url


def client_loop(url: str, index: int, stop_time: str, deadline: float, pause: float, redraws: list,
                errors: list) -> None:
    generator = random.Random(index)
    try:
        client = PageClient(url, timeout=60).open()
        client.redraw(stop=stop_time)
    except Exception as error:  # noqa: BLE001 - counted and shown, the others go on
        errors.append((time.monotonic(), f"client {index} could not open the page: {type(error).__name__}: {error}"))
        return
    while time.monotonic() < deadline:
        eps = f"{0.01 * 10 ** generator.uniform(-1.0, 1.0):.6g}"
        started = time.monotonic()
        try:
            answer = client.redraw(**{"controller.eps": eps})
        except Exception as error:  # noqa: BLE001
            errors.append((started, f"{type(error).__name__}: {error}"))
            continue
        status = answer.text("status")
        if answer.status != 200 or f"controller.eps = {eps}" not in status:
            errors.append((started, f"HTTP {answer.status}: {(status or answer.body)[:200]}"))
        else:
            redraws.append((started, answer.seconds))
        time.sleep(pause)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--ssp", type=Path, default=ROOT / "ssp" / "native" / "EHSForceControl.ssp")
    parser.add_argument("--sessions", type=int, default=8, help="clients redrawing at once (default 8)")
    parser.add_argument("--duration", type=float, default=120.0, help="seconds of load (default 120)")
    parser.add_argument("--warm-up", type=float, default=20.0,
                        help="first seconds left out of the latency and the memory's trend (default 20)")
    parser.add_argument("--stop", default="10", help="the page's stop time [s] (default 10, the page's)")
    parser.add_argument("--pause", type=float, default=0.0,
                        help="seconds a client waits after each answer before its next redraw (default 0: at once)")
    args = parser.parse_args()
    if not args.ssp.is_file():
        raise SystemExit(f"{args.ssp}: no such package (build them with: python build_fmu.py)")

    print(f"before: {load_average()}  ({os.cpu_count()} cores)")
    process, url = start_server(args.ssp)
    try:
        memory: list[tuple[float, float]] = []
        redraws: list[tuple[float, float]] = []
        errors: list[tuple[float, str]] = []
        began = time.monotonic()
        deadline = began + args.duration
        done = threading.Event()

        def sample():
            while not done.is_set():
                memory.append((time.monotonic() - began, *tree_mib(process.pid)))
                done.wait(1.0)

        sampler = threading.Thread(target=sample, daemon=True)
        sampler.start()
        cpu_before, own_before = tree_cpu(process.pid), sum(os.times()[:2])
        clients = [threading.Thread(target=client_loop, args=(url, i, args.stop, deadline, args.pause, redraws, errors))
                   for i in range(args.sessions)]
        for thread in clients:
            thread.start()
        for thread in clients:
            thread.join()
        cpu_after, own_after = tree_cpu(process.pid), sum(os.times()[:2])
        done.set()
        sampler.join()
        memory.append((time.monotonic() - began, *tree_mib(process.pid)))
        alive = process.poll() is None
    finally:
        process.terminate()
        process.wait(timeout=20)
    print(f"after:  {load_average()}")

    warm = began + args.warm_up
    latencies = [seconds for started, seconds in redraws if started >= warm]
    late_errors = [text for started, text in errors if started >= warm]
    print(f"{args.sessions} sessions, {args.duration:g} s (warm-up {args.warm_up:g} s), {args.ssp.name}, fig3, "
          f"h = 1e-4 s, stop {args.stop} s, pause {args.pause:g} s between a client's redraws; "
          f"the server {'still serving' if alive else 'ENDED'}")
    print(f"redraws: {len(redraws)} ({len(redraws) / args.duration:.2f}/s), errors: {len(errors)}"
          f" ({len(late_errors)} after the warm-up)")
    for _, text in errors[:5]:
        print(f"  error: {text}")
    if latencies:
        print(f"redraw latency after the warm-up ({len(latencies)} redraws): p50 {percentile(latencies, 0.5):.3f} s, "
              f"p95 {percentile(latencies, 0.95):.3f} s, max {max(latencies):.3f} s")
    if redraws:
        per = [1e3 * (after - before) / len(redraws) for before, after in zip((*cpu_before, own_before),
                                                                                (*cpu_after, own_after))]
        print(f"CPU per redraw (the whole load): server {per[0]:.1f} ms, lanes {per[1]:.1f} ms, "
              f"the clients (this process) {per[2]:.1f} ms")
    for column, what in ((1, "server process"), (2, "server and its lanes")):
        series = [(row[0], row[column]) for row in memory]
        after = [(t, m) for t, m in series if t >= args.warm_up]
        if after:
            print(f"memory (VmRSS), {what}: {series[0][1]:.0f} MiB at the start, {after[0][1]:.0f} MiB after the "
                  f"warm-up, greatest after it {max(m for _, m in after):.0f} MiB, {after[-1][1]:.0f} MiB at the end; "
                  f"trend after the warm-up {slope_per_minute(after):+.2f} MiB/min")
    return 0 if alive and not errors else 1


if __name__ == "__main__":
    sys.exit(main())

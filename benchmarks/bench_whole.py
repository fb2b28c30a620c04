"""Whole runs as a user meets them: the README's main job, ``ehsfmu figures`` and the test suite.

Clones this repository twice into a temporary folder, at an old commit (``--old``, by
default the first commit of the round: ``009a926``) and at ``HEAD``, and runs in each clone,
one after the other, the README's own commands of that commit (the first ``sh`` block is the
main job, the second the tests), exactly as a user on a fresh machine would: a new venv, pip
with a warm cache, the build, the co-simulation, the figures; then ``ehsfmu figures`` alone
again in the built clone; then the test command. Prints, per tree, the wall time and the CPU
time of each (the children's user + system time, from ``getrusage``), and the new/old ratios.

The two trees run at one sitting on one machine, so the ratios are what to read: this machine
kind varies about 2x between machines and in time.

    python benchmarks/bench_whole.py [--old COMMIT] [--what main,figures,suite] [--keep DIR]
"""
from __future__ import annotations

import argparse
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OLD_COMMIT = "009a926"


def readme_commands(tree: Path) -> tuple[str, str]:
    """The main job and the test command: the first two ``sh`` blocks of the tree's README."""
    blocks = re.findall(r"```sh\n(.*?)\n```", (tree / "README.md").read_text(), flags=re.S)
    if len(blocks) < 2:
        raise SystemExit(f"{tree}/README.md: expected the main job and the test command as its first two sh blocks")
    return blocks[0].strip(), blocks[1].strip()


def timed(command: str, cwd: Path, log: Path, check: bool = True) -> tuple[float, float]:
    """Wall and CPU seconds of a shell command run in ``cwd`` (output to ``log``).

    Exits if the command fails and ``check`` (a test suite with a failing test is still timed).
    """
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    with log.open("w") as out:
        status = subprocess.run(command, shell=True, cwd=cwd, stdout=out, stderr=subprocess.STDOUT,
                                env=dict(os.environ)).returncode
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if status != 0 and check:
        raise SystemExit(f"'{command}' failed in {cwd} with status {status}: see {log}")
    return wall, cpu


def clone(commit: str, into: Path) -> Path:
    subprocess.run(["git", "clone", "-q", "--no-checkout", str(ROOT), str(into)], check=True)
    subprocess.run(["git", "-C", str(into), "checkout", "-q", commit], check=True)
    return into


def measure(tree: Path, what: list[str]) -> dict[str, tuple[float, float]]:
    main_job, tests = readme_commands(tree)
    times = {}
    if "main" in what or "figures" in what:
        times["main job"] = timed(main_job, tree, tree / "main-job.log")
    if "figures" in what:
        times["ehsfmu figures"] = timed(".venv/bin/ehsfmu figures --outdir figures-again", tree, tree / "figures.log")
    if "suite" in what:
        shutil.rmtree(tree / ".venv", ignore_errors=True)
        times["test suite"] = timed(tests, tree, tree / "suite.log", check=False)
        summary = (tree / "suite.log").read_text().strip().splitlines()[-1]
        times["test suite"] += (summary,)
    return times


def _clock(seconds: float) -> str:
    return f"{int(seconds // 60)} min {seconds % 60:04.1f} s"


def report(results: dict[str, dict], old: str) -> str:
    lines = [f"| run | old ({old}) wall | new wall | new/old wall | old CPU | new CPU | new/old CPU |",
             "|---|---:|---:|---:|---:|---:|---:|"]
    for name in results["new"]:
        (ow, oc, *_), (nw, nc, *_) = results["old"][name], results["new"][name]
        lines.append(f"| {name} | {_clock(ow)} | {_clock(nw)} | {nw / ow:.2f} | {_clock(oc)} | {_clock(nc)} | "
                     f"{nc / oc:.2f} |")
    for tree in ("old", "new"):
        if "test suite" in results[tree]:
            lines.append(f"\n{tree} suite: {results[tree]['test suite'][2]}")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--old", default=OLD_COMMIT, help=f"the commit to compare with (default {OLD_COMMIT})")
    parser.add_argument("--what", default="main,figures,suite", help="which of main, figures, suite")
    parser.add_argument("--keep", type=Path, default=None, help="keep the clones (and their logs) here")
    args = parser.parse_args(argv)
    what = args.what.split(",")
    folder = Path(args.keep or tempfile.mkdtemp(prefix="ehsfmu-whole-"))
    folder.mkdir(parents=True, exist_ok=True)
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at the start; clones in {folder}")
    results = {}
    for tree, commit in (("old", args.old), ("new", "HEAD")):
        path = clone(commit, folder / tree)
        results[tree] = measure(path, what)
        for name, (wall, cpu, *_) in results[tree].items():
            print(f"{tree} {name}: {_clock(wall)} wall, {_clock(cpu)} CPU", flush=True)
    print(f"load average {os.getloadavg()[0]:.2f} at the end\n")
    print(report(results, args.old))
    if args.keep is None:
        shutil.rmtree(folder, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Whole runs, old code against new in one sitting: per-run overhead, a fig3 run, CSV recording, the C floor.

``python benchmarks/bench_prepared.py [--base /work/base] [--ssp PATH] [--rounds N] [--stop T]`` from the
project folder after ``python build_fmu.py``. ``--base`` is a checkout of the code to compare with, with its
own ``.venv``; both trees run the same native package (``--ssp``), so only the master differs.

Each tree runs :data:`CHILD` in a process of its own interpreter, old and new alternating for ``--rounds``
rounds; every figure is the process's CPU time (``time.process_time``, not disturbed by other load on the
machine as wall time is), the median over the rounds of each round's median. Figures:

- ``overhead``: a run of one communication step (h = 1e-4 s) with one parameter set: everything but
  the stepping. Fresh: ``CoSimulation(ssp, "fig3", parameters).run(...)`` (reads the package, extracts,
  instantiates); prepared: ``PreparedSystem.run(parameters=...)`` on a system prepared once;
- ``run``: the fig3 run (``--stop``, default 10 s, 1e5 steps), fresh and prepared;
- ``csv``: the same run streamed to a CSV file (``CoSimulation.stream``), and the CSV sink alone
  (the rows of that run formatted and written) in MB/s;
- ``cli``: ``ehsfmu simulate PKG --scenario fig3`` with and without ``--output run.csv``, CPU time of the
  command (its process, from ``getrusage``);
- the C floors of :mod:`bench_native` (``fig3_floor models`` and ``fig3_floor fmi``), CPU time.

Prints a table and the ratios the targets are stated in.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

#: What each tree's interpreter runs: prints one JSON object of sorted CPU times [s] and sizes.
CHILD = r"""
import json, os, sys, tempfile, time
import numpy as np
from ehsfmu.cosim.master import CoSimulation, exit_process
from ehsfmu.cosim.results import CsvSink

ssp, stop, repeats = sys.argv[1], float(sys.argv[2]), int(sys.argv[3])
parameters = {"controller.eps": 0.01}
clock = time.process_time
tmp = tempfile.mkdtemp(prefix="ehsfmu_bench_")

def timed(function, n):
    times = []
    for _ in range(n):
        start = clock()
        function()
        times.append(clock() - start)
    return sorted(times)

def fresh(stop_):
    with CoSimulation(ssp, "fig3", parameters) as cosim:
        return cosim.run(stop=stop_)

def fresh_csv():
    with CoSimulation(ssp, "fig3", parameters) as cosim:
        cosim.stream(os.path.join(tmp, "run.csv"), stop=stop)

result = fresh(stop)  # warm-up: extraction, the compiled loop, the caches
plain = result.view(np.float64).reshape(len(result), -1)

def sink_alone():
    sink = CsvSink(os.path.join(tmp, "sink.csv"))
    sink.open(list(result.dtype.names))
    for first in range(0, len(plain), 4096):
        block = plain[first:first + 4096]
        sink.consume(np.arange(first, first + len(block)), block)
    sink.close()

out = {"fresh_overhead": timed(lambda: fresh(1e-4), 4 * repeats), "fresh_run": timed(lambda: fresh(stop), repeats),
       "fresh_csv": timed(fresh_csv, repeats), "csv_sink": timed(sink_alone, repeats)}
out["csv_bytes"] = os.path.getsize(os.path.join(tmp, "sink.csv"))
try:
    from ehsfmu.cosim.prepared import PreparedSystem
except ImportError:
    PreparedSystem = None
if PreparedSystem is not None:
    with PreparedSystem(ssp, "fig3") as system:
        system.run(parameters=parameters, stop=stop)
        out["prepared_overhead"] = timed(lambda: system.run(parameters=parameters, stop=1e-4), 20 * repeats)
        out["prepared_run"] = timed(lambda: system.run(parameters=parameters, stop=stop), repeats)
        out["prepared_csv"] = timed(lambda: system.stream(os.path.join(tmp, "p.csv"), parameters=parameters,
                                                          stop=stop), repeats)
print(json.dumps(out))
# each tree's own exit: an older tree's pythonfmu FMUs abort a normal exit, its exit_process skips it
exit_process(0)
"""


def interpreter(tree: Path) -> Path:
    python = tree / ".venv" / "bin" / "python"
    if not python.is_file():
        raise SystemExit(f"{tree}: no .venv/bin/python")
    return python


def measure_tree(tree: Path, ssp: Path, stop: float, repeats: int) -> dict:
    """One child process of ``tree``'s interpreter running :data:`CHILD`."""
    environment = dict(os.environ, PYTHONPATH=str(tree / "src"))
    run = subprocess.run([str(interpreter(tree)), "-c", CHILD, str(ssp), repr(stop), str(repeats)],
                         capture_output=True, text=True, env=environment, cwd=tree)
    if run.returncode != 0:
        raise RuntimeError(f"{tree}: {run.stderr.strip()[-2000:]}")
    return json.loads(run.stdout.strip().splitlines()[-1])


def cli_cpu(tree: Path, ssp: Path, stop: float, output: Path | None) -> float:
    """CPU time [s] of ``ehsfmu simulate`` in ``tree`` (the command's process and its children)."""
    command = [str(tree / ".venv" / "bin" / "ehsfmu"), "simulate", str(ssp), "--scenario", "fig3", "--stop", repr(stop)]
    if output is not None:
        command += ["--output", str(output)]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run(command, capture_output=True, check=True, cwd=tree,
                   env=dict(os.environ, PYTHONPATH=str(tree / "src")))
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def c_floors(ssp: Path) -> dict:
    """ns per step of the plain-C fig3 loops (``fig3_floor models`` and ``fmi``), CPU time, or {} without a compiler."""
    import bench_native

    with tempfile.TemporaryDirectory(prefix="ehsfmu_floor_") as tmp:
        try:
            executable = bench_native.build(Path(tmp), ssp)
        except Exception as error:  # no compiler: the table says so
            print(f"C floor skipped: {error}", file=sys.stderr)
            return {}
        floors = bench_native.run_models(executable, 5, "cpu")
        floors.update(bench_native.run_fmi(executable, bench_native.unzip_fmus(ssp, Path(tmp) / "fmus"), 5, "cpu"))
    return floors


def collect(base: Path, ssp: Path, stop: float, rounds: int, repeats: int) -> dict:
    """Measuring: the rounds of old and new children and of the two commands, alternating; raw samples."""
    samples = {"old": [], "new": [], "cli": {key: [] for key in ("old", "old_csv", "new", "new_csv")}}
    with tempfile.TemporaryDirectory(prefix="ehsfmu_cli_") as tmp:
        for round_ in range(rounds):
            print(f"round {round_ + 1}/{rounds}", file=sys.stderr, flush=True)
            for label, tree in (("old", base), ("new", ROOT)):
                samples[label].append(measure_tree(tree, ssp, stop, repeats))
                samples["cli"][label].append(cli_cpu(tree, ssp, stop, None))
                samples["cli"][f"{label}_csv"].append(cli_cpu(tree, ssp, stop, Path(tmp) / "run.csv"))
    samples["floor"] = c_floors(ssp)
    return samples


def _median(rounds: list[dict], key: str) -> float | None:
    values = [statistics.median(r[key]) for r in rounds if key in r]
    return statistics.median(values) if values else None


def figures(samples: dict, stop: float, step: float = 1e-4) -> dict:
    """Reporting, step 1: the medians and the derived figures (seconds, MB/s, ratios)."""
    old, new = samples["old"], samples["new"]
    f = {f"{tree}.{key}": _median(rounds, key) for tree, rounds in (("old", old), ("new", new))
         for key in ("fresh_overhead", "fresh_run", "fresh_csv", "csv_sink", "prepared_overhead", "prepared_run",
                     "prepared_csv")}
    size = new[0]["csv_bytes"]
    f["csv_mb"] = size / 1e6
    for tree in ("old", "new"):
        f[f"{tree}.csv_mb_per_s"] = size / 1e6 / f[f"{tree}.csv_sink"]
        for key in ("old", "old_csv", "new", "new_csv"):
            f[f"cli.{key}"] = statistics.median(samples["cli"][key])
    steps = round(stop / step)
    floor = samples.get("floor", {})
    for name, key in (("models", "models.ns_per_step.median"), ("fmi", "fmi.loop.ns_per_step.median")):
        ns = floor.get(key)
        f[f"floor.{name}"] = ns * 1e-9 * steps if isinstance(ns, float) else None
    return f


def _s(value) -> str:
    if value is None:
        return "–"
    return f"{value * 1e3:.2f} ms" if value < 1 else f"{value:.3f} s"


def _ratio(a, b) -> str:
    return "–" if a is None or b is None or b == 0 else f"{a / b:.2f}×"


def report(f: dict, stop: float, rounds: int) -> str:
    """Reporting, step 2: the markdown table."""
    floor = f["floor.fmi"] or f["floor.models"]
    rows = [
        ("per-run overhead (a 1-step run)", f["old.fresh_overhead"], f["new.prepared_overhead"], "target ≤ 5 ms"),
        ("per-run overhead, fresh CoSimulation", f["old.fresh_overhead"], f["new.fresh_overhead"], ""),
        (f"fig3 run, {stop:g} s (prepared)", f["old.fresh_run"], f["new.prepared_run"],
         f"{_ratio(f['new.prepared_run'], floor)} the C floor through FMI (target ≤ 2×)"),
        (f"fig3 run, {stop:g} s (fresh)", f["old.fresh_run"], f["new.fresh_run"],
         f"{_ratio(f['new.fresh_run'], floor)} the C floor through FMI"),
        (f"fig3 streamed to CSV, {f['csv_mb']:.1f} MB", f["old.fresh_csv"], f["new.fresh_csv"],
         f"{_ratio(f['new.fresh_csv'], f['new.fresh_run'])} the run without output (target ≤ 2×)"),
        ("CSV sink alone", f["old.csv_sink"], f["new.csv_sink"],
         f"{f['old.csv_mb_per_s']:.0f} → {f['new.csv_mb_per_s']:.0f} MB/s (target ≥ 200 MB/s)"),
        ("`ehsfmu simulate` fig3", f["cli.old"], f["cli.new"], ""),
        ("`ehsfmu simulate` fig3 `--output run.csv`", f["cli.old_csv"], f["cli.new_csv"],
         f"{_ratio(f['cli.new_csv'], f['cli.new'])} the command without output (old "
         f"{_ratio(f['cli.old_csv'], f['cli.old'])})"),
    ]
    lines = [f"CPU time, median of {rounds} rounds (old and new alternating, one sitting)", "",
             "| figure | old | new | new / old | note |", "|---|---:|---:|---:|---|"]
    for label, old, new, note in rows:
        lines.append(f"| {label} | {_s(old)} | {_s(new)} | {_ratio(new, old)} | {note} |")
    lines += ["", f"C floors of the fig3 run ({stop:g} s): on the C models {_s(f['floor.models'])}, through the "
              f"native FMUs' FMI calls {_s(f['floor.fmi'])}"]
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", type=Path, default=Path("/work/base"), help="the old tree, with .venv")
    parser.add_argument("--ssp", type=Path, default=ROOT / "ssp" / "native" / "EHSForceControl.ssp")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--repeats", type=int, default=3, help="timed repeats of each figure per round")
    parser.add_argument("--stop", type=float, default=10.0)
    args = parser.parse_args()
    ssp = args.ssp.resolve()
    samples = collect(args.base.resolve(), ssp, args.stop, args.rounds, args.repeats)
    print(report(figures(samples, args.stop), args.stop, args.rounds))
    return 0


if __name__ == "__main__":
    sys.exit(main())

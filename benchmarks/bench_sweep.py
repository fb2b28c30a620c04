"""Parameter studies at scale: the speed-up of worker processes, and the Monte-Carlo robustness study.

Run ``python benchmarks/bench_sweep.py [--skip-speedup] [--skip-monte-carlo] [--runs N]`` from the
project folder after ``python build_fmu.py``. Prints, from one run on one machine:

1. a 16-run grid (controller.eps x controller.Gamma, fig3, 5 s) on 1 and on 2 worker
   processes: wall times and the speed-up (ratio of the two, measured in one run), beside the
   machine's own ceiling: the same ratio for a pure-Python loop on 1 and 2 processes;
2. the Monte-Carlo study of the README: HOSMC, PIOBC and PI on fig3 (5 s) with ks, beta_e, m
   and c drawn uniformly within +-20 % (seed 1, N runs each, the same draws for the three):
   the fraction of runs whose max |e| after 2 s stays within 1 % of the smallest reference
   (10 N), and the median and worst max |e|;
3. ``--robustness DRAWS``: the robustness study's Monte-Carlo (:func:`ehsfmu.studies.robustness.monte_carlo`:
   HOSMC, its two variants, PI and PIOBC on the same DRAWS perturbed plants, fig3, 10 s, 2 workers), old
   tree (``--base``, its own interpreter) and new alternating in one sitting: wall time of each, the
   ratio, and whether the two tables are equal (every metric bit for bit);
4. ``--scale DRAWS``: DRAWS perturbed plants of HOSMC alone (the robustness study's draws), on the local
   pool of 2 workers and on a dask LocalCluster of 2 single-threaded worker processes: wall time and
   runs per second of each.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from ehsfmu.studies.sweep import build_study, parse_grid, parse_perturbation, run_study  # noqa: E402

STOP = 5.0
PACKAGES = {"HOSMC": "EHSForceControl", "PIOBC": "EHSForceControl_PIOBC", "PI": "EHSForceControl_PI"}


def _burn(n):
    total = 0.0
    for i in range(n):
        total += i * 0.5
    return total


def machine_ceiling(n=20_000_000, tasks=4) -> float:
    import multiprocessing

    start = time.perf_counter()
    for _ in range(tasks):
        _burn(n)
    one = time.perf_counter() - start
    with multiprocessing.get_context("fork").Pool(2) as pool:
        start = time.perf_counter()
        pool.map(_burn, [n] * tasks)
        two = time.perf_counter() - start
    return one / two


def speedup():
    ssp = ROOT / "ssp" / "EHSForceControl.ssp"
    grid = [parse_grid("controller.eps=0.005,0.01,0.02,0.05"), parse_grid("controller.Gamma=100,300,1000,3000")]
    study = build_study(ssp, "fig3", grid, stop=STOP)
    times = {}
    for workers in (1, 2):
        start = time.perf_counter()
        rows = run_study(study, workers=workers)
        times[workers] = time.perf_counter() - start
        print(f"{len(rows)} runs on {workers} worker(s): {times[workers]:.1f} s "
              f"({sum(r['status'] == 'ok' for r in rows)} ok)", flush=True)
    print(f"speed-up of 2 workers over 1: {times[1] / times[2]:.2f}")
    print(f"the machine's own ceiling (pure-Python loop, 2 processes over 1): {machine_ceiling():.2f}")


def monte_carlo(runs: int):
    perturb = [parse_perturbation(f"plant.{name}=20%") for name in ("ks", "beta_e", "m", "c")]
    print(f"| controller | runs | within 1 % (max \\|e\\| after 2 s <= 10 N) | median max \\|e\\| [N] "
          f"| worst max \\|e\\| [N] | failed |")
    print("|---|---:|---:|---:|---:|---:|")
    for name, stem in PACKAGES.items():
        study = build_study(ROOT / "ssp" / f"{stem}.ssp", "fig3", [], runs, perturb, seed=1, stop=STOP)
        rows = run_study(study, workers=2)
        errors = np.array([r["max_error"] for r in rows])
        finite = errors[np.isfinite(errors)]
        within = np.sum(finite <= 10.0)
        print(f"| {name} | {len(rows)} | {within / len(rows):.0%} | "
              f"{np.median(finite) if finite.size else math.nan:.3g} | "
              f"{finite.max() if finite.size else math.nan:.3g} | {len(rows) - finite.size} |", flush=True)


#: Run by each tree's interpreter: the robustness Monte-Carlo on 2 workers; prints wall time and the table's digest.
ROBUSTNESS_CHILD = r"""
import hashlib, json, sys, time
from ehsfmu.cosim.master import exit_process
from ehsfmu.studies.robustness import monte_carlo
ssp_dir, draws = sys.argv[1], int(sys.argv[2])
start = time.perf_counter()
rows = monte_carlo(ssp_dir, draws, seed=0, workers=2)
wall = time.perf_counter() - start
table = [(r["controller"], r["draw"], r["status"], *(repr(float(r[c])) for c in
          ("max_error", "rms_error", "time_into_1pct", "peak_vin", "total_variation_vin"))) for r in rows]
print(json.dumps({"wall": wall, "runs": len(rows), "failed": sum(r["status"] != "ok" for r in rows),
                  "digest": hashlib.sha256(repr(table).encode()).hexdigest()}))
# each tree's own exit: an older tree's pythonfmu FMUs abort a normal exit, its exit_process skips it
exit_process(0)
"""


def robustness_old_vs_new(base: Path, draws: int, rounds: int, ssp_dir: Path) -> dict:
    """Measuring: the robustness Monte-Carlo in the old and the new tree, alternating; wall times."""
    import json
    import os
    import subprocess

    samples = {"old": [], "new": []}
    for _ in range(rounds):
        for label, tree in (("old", base), ("new", ROOT)):
            run = subprocess.run([str(tree / ".venv" / "bin" / "python"), "-c", ROBUSTNESS_CHILD,
                                  str(ssp_dir), str(draws)], capture_output=True, text=True,
                                 cwd=tree, env=dict(os.environ, PYTHONPATH=str(tree / "src")))
            if run.returncode != 0:
                raise RuntimeError(f"{tree}: {run.stderr.strip()[-2000:]}")
            samples[label].append(json.loads(run.stdout.strip().splitlines()[-1]))
            print(f"{label}: {samples[label][-1]['wall']:.1f} s", file=sys.stderr, flush=True)
    return samples


def report_robustness(samples: dict, draws: int) -> str:
    """Reporting: the table of :func:`robustness_old_vs_new`."""
    old = min(s["wall"] for s in samples["old"])
    new = min(s["wall"] for s in samples["new"])
    same = len({s["digest"] for s in samples["old"] + samples["new"]}) == 1
    runs = samples["new"][0]["runs"]
    return "\n".join([
        f"robustness Monte-Carlo, {draws} draws x 5 controllers = {runs} runs of 10 s, 2 workers (wall, best of "
        f"{len(samples['new'])})", "", "| tree | wall | runs/s | failed |", "|---|---:|---:|---:|",
        f"| old | {old:.1f} s | {runs / old:.1f} | {samples['old'][0]['failed']} |",
        f"| new | {new:.1f} s | {runs / new:.1f} | {samples['new'][0]['failed']} |", "",
        f"new / old: {new / old:.2f} (target <= 1/3); tables {'equal bit for bit' if same else 'DIFFER'}"])


def scale(draws: int, ssp_dir: Path) -> dict:
    """Measuring: ``draws`` perturbed plants of HOSMC on the pool (2 workers) and on a dask LocalCluster."""
    from ehsfmu.studies.robustness import PERTURBED

    ssp = ssp_dir / "EHSForceControl.ssp"
    study = build_study(ssp, "fig3", [], draws, [(f"plant.{name}", 0.2) for name in PERTURBED], seed=0, step=1e-4)
    times = {}
    start = time.perf_counter()
    rows = run_study(study, workers=2)
    times["pool"] = (time.perf_counter() - start, sum(r["status"] != "ok" for r in rows))
    try:
        import distributed
    except ImportError:
        print("dask skipped: pip install 'ehsfmu[dask]'", file=sys.stderr)
        return times
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        start = time.perf_counter()
        on_dask = run_study(study, scheduler=client)
        times["dask"] = (time.perf_counter() - start, sum(r["status"] != "ok" for r in on_dask))
    # bit patterns, so that the NaN of two failed runs compares equal
    times["same"] = (np.array([r["max_error"] for r in rows]).tobytes()
                     == np.array([r["max_error"] for r in on_dask]).tobytes())
    return times


def report_scale(times: dict, draws: int) -> str:
    lines = [f"{draws} draws of HOSMC (fig3, 10 s, 7 plant parameters +-20 %), 2 workers (wall)", "",
             "| executor | wall | runs/s | failed |", "|---|---:|---:|---:|"]
    for name in ("pool", "dask"):
        if name in times:
            wall, failed = times[name]
            lines.append(f"| {name} | {wall:.1f} s | {draws / wall:.1f} | {failed} |")
    if "same" in times:
        lines += ["", f"max |e| of every run: {'equal' if times['same'] else 'DIFFER'} on the two executors"]
    return "\n".join(lines)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skip-speedup", action="store_true")
    parser.add_argument("--skip-monte-carlo", action="store_true")
    parser.add_argument("--runs", type=int, default=40)
    parser.add_argument("--robustness", type=int, default=0, metavar="DRAWS",
                        help="the robustness Monte-Carlo, old tree against new (0: skip)")
    parser.add_argument("--base", type=Path, default=Path("/work/base"), help="the old tree, with its .venv")
    parser.add_argument("--ssp-dir", type=Path, default=ROOT / "ssp" / "native",
                        help="the native packages both trees run (default: %(default)s)")
    parser.add_argument("--rounds", type=int, default=1, help="rounds of --robustness")
    parser.add_argument("--scale", type=int, default=0, metavar="DRAWS", help="HOSMC draws on pool and dask (0: skip)")
    args = parser.parse_args()
    if not args.skip_speedup:
        speedup()
    if not args.skip_monte_carlo:
        monte_carlo(args.runs)
    if args.robustness:
        print(report_robustness(robustness_old_vs_new(args.base.resolve(), args.robustness, args.rounds,
                                                      args.ssp_dir.resolve()), args.robustness), flush=True)
    if args.scale:
        print(report_scale(scale(args.scale, args.ssp_dir.resolve()), args.scale), flush=True)

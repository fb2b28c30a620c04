"""Continuous solves and ``ehsfmu figures``: the compiled loop against the scipy reference and the co-simulation.

``python benchmarks/bench_continuous.py [--stop 10] [--step 1e-4] [--repeats 3] [--old-ehsfmu PATH
--old-ssp PATH] [--figures-only | --solves-only]`` from the project folder, after ``python build_fmu.py``.

Prints, for each continuous solve of ``ehsfmu figures`` (the scenarios of
:func:`ehsfmu.studies.figures.figure_jobs`, at the figures' settings: output every
communication step, largest solver step 1 ms, rtol = atol = 1e-8):

- ``scipy``: the reference, scipy's DOP853 on the Python models (what figures ran before);
- ``compiled``: CVODE on the C right-hand side (:mod:`ehsfmu.studies.continuous_compiled`);
- ``co-sim``: the co-simulation of the same package, scenario and parameters at the same step;
- the ratios compiled/co-sim and scipy/compiled, the solver's steps and the largest difference
  of F between the two solves (relative to max |F|).

Each time is the best of ``--repeats`` (the scipy solve once: it is the slow one), measured
interleaved in one run. With ``--old-ehsfmu`` (the ``ehsfmu`` command of an older checkout, for
example ``/work/base/.venv/bin/ehsfmu``) and ``--old-ssp`` (its native HOSMC package), the
whole ``ehsfmu figures`` is timed old, new, old, new in this run (wall clock and the CPU time of
the process and its workers) and the two ``metrics.md`` are compared row by row.
"""
from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT / "src") not in sys.path:
    sys.path.insert(0, str(ROOT / "src"))

from ehsfmu.models.disturbance import disturbance_signal  # noqa: E402
from ehsfmu.studies.continuous import simulate_closed_loop  # noqa: E402
from ehsfmu.studies.continuous_compiled import compiled_closed_loop  # noqa: E402
from ehsfmu.studies.figures import CONTINUOUS_MAX_STEP, figure_jobs  # noqa: E402
from ehsfmu.studies.scenarios import scenario_parameters  # noqa: E402

NATIVE_SSP = ROOT / "ssp" / "native" / "EHSForceControl.ssp"


def _best(function, repeats: int) -> tuple[float, object]:
    best, result = float("inf"), None
    for _ in range(repeats):
        start = time.perf_counter()
        result = function()
        best = min(best, time.perf_counter() - start)
    return best, result


def measure_solves(ssp: Path, step: float, stop: float, repeats: int) -> list[dict]:
    """Per continuous job of the figures: the times of the three runs, the steps and the difference."""
    from ehsfmu.cosim.master import simulate_ssp

    jobs = figure_jobs(ssp, step, stop)
    rows = []
    for name, job in jobs.items():
        if job.kind != "continuous":
            continue
        plant, controller, reference, disturbance = scenario_parameters(job.package, job.scenario,
                                                                        job.parameters or None)
        settings = dict(stop_time=stop, output_step=min(step, 1e-3), max_step=max(step, CONTINUOUS_MAX_STEP))
        stats: dict = {}
        compiled_time, compiled = _best(lambda: compiled_closed_loop(plant, controller, reference, disturbance,
                                                                     stats=stats, **settings), repeats)
        cosim_time, _ = _best(lambda: simulate_ssp(job.package, scenario=job.scenario, step=step, stop=stop,
                                                   parameters=job.parameters or None), repeats)
        scipy_time, reference_solve = _best(lambda: simulate_closed_loop(
            plant, controller, reference, disturbance=lambda t: disturbance_signal(t, disturbance),
            **settings), 1)
        difference = np.max(np.abs(compiled.x[:, 0] - reference_solve.x[:, 0])) / np.max(np.abs(reference_solve.x[:, 0]))
        rows.append(dict(name=name, scipy=scipy_time, compiled=compiled_time, cosim=cosim_time,
                         steps=stats["steps"], difference=difference))
    return rows


def report_solves(rows: list[dict], step: float, stop: float) -> None:
    print(f"Continuous solves of ehsfmu figures ({stop:g} s, output every {min(step, 1e-3):g} s), "
          f"co-simulation at h = {step:g} s [s]")
    print(f"{'solve':42s} {'scipy':>8s} {'compiled':>9s} {'co-sim':>8s} {'comp/cosim':>10s} "
          f"{'scipy/comp':>10s} {'steps':>7s} {'max dF/|F|':>10s}")
    for r in rows:
        print(f"{r['name']:42s} {r['scipy']:8.3f} {r['compiled']:9.3f} {r['cosim']:8.3f} "
              f"{r['compiled'] / r['cosim']:10.2f} {r['scipy'] / r['compiled']:10.0f} {r['steps']:7d} "
              f"{r['difference']:10.1e}")
    total = {k: sum(r[k] for r in rows) for k in ("scipy", "compiled", "cosim")}
    print(f"{'all ' + str(len(rows)) + ' solves':42s} {total['scipy']:8.3f} {total['compiled']:9.3f} "
          f"{total['cosim']:8.3f} {total['compiled'] / total['cosim']:10.2f} "
          f"{total['scipy'] / total['compiled']:10.0f}")
    print(f"largest compiled/co-sim ratio: {max(r['compiled'] / r['cosim'] for r in rows):.2f} "
          "(target <= 2)")


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def time_figures(command: list[str], outdir: Path) -> tuple[float, float]:
    """Wall and CPU seconds (the command, its workers) of one ``figures`` run into ``outdir``."""
    cpu, start = _children_cpu(), time.perf_counter()
    subprocess.run([*command, "--outdir", str(outdir)], check=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL, env={**os.environ, "PYTHONWARNINGS": "ignore"})
    return time.perf_counter() - start, _children_cpu() - cpu


def _table_rows(path: Path) -> dict[str, str]:
    rows = {}
    for line in path.read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("|") and len(cells) > 1 and not set(cells[0]) <= set("-: ") and cells[0] != "run":
            rows[cells[0]] = " | ".join(cells[1:])
    return rows


def compare_figures(old: list[str], new: list[str], rounds: int = 2) -> None:
    """``figures`` old and new, interleaved ``rounds`` times; the totals and the metrics rows that differ."""
    with tempfile.TemporaryDirectory(prefix="bench_figures_") as tmp:
        times = {"old": [], "new": []}
        for index in range(rounds):
            for label, command in (("old", old), ("new", new)):
                times[label].append(time_figures(command, Path(tmp) / f"{label}{index}"))
                wall, cpu = times[label][-1]
                print(f"  figures {label}, round {index + 1}: {wall:.1f} s wall, {cpu:.1f} s CPU", flush=True)
        best = {label: (min(w for w, _ in t), min(c for _, c in t)) for label, t in times.items()}
        print(f"ehsfmu figures, best of {rounds}: old {best['old'][0]:.1f} s wall / {best['old'][1]:.1f} s CPU, "
              f"new {best['new'][0]:.1f} s wall / {best['new'][1]:.1f} s CPU; new/old = "
              f"1/{best['old'][0] / best['new'][0]:.1f} wall, 1/{best['old'][1] / best['new'][1]:.1f} CPU "
              "(target <= 1/8)")
        old_rows, new_rows = (_table_rows(Path(tmp) / f"{label}0" / "metrics.md") for label in ("old", "new"))
        changed = [name for name in old_rows if new_rows.get(name) != old_rows[name]]
        missing = sorted(set(old_rows) ^ set(new_rows))
        print(f"metrics.md: {len(old_rows)} rows, {len(changed)} changed, {len(missing)} only in one table")
        for name in changed:
            print(f"  {name}\n    old: {old_rows[name]}\n    new: {new_rows.get(name)}")
        for name in missing:
            print(f"  only in {'old' if name in old_rows else 'new'}: {name}")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ssp", type=Path, default=NATIVE_SSP)
    parser.add_argument("--step", type=float, default=1e-4)
    parser.add_argument("--stop", type=float, default=10.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--old-ehsfmu", help="the ehsfmu command of the checkout to compare figures with")
    parser.add_argument("--old-ssp", type=Path, help="the native HOSMC package of that checkout")
    parser.add_argument("--rounds", type=int, default=2, help="old/new figures runs, interleaved")
    which = parser.add_mutually_exclusive_group()
    which.add_argument("--solves-only", action="store_true")
    which.add_argument("--figures-only", action="store_true")
    args = parser.parse_args(argv)
    if not args.figures_only:
        report_solves(measure_solves(args.ssp, args.step, args.stop, args.repeats), args.step, args.stop)
    if args.old_ehsfmu and not args.solves_only:
        new = [str(Path(sys.executable).with_name("ehsfmu")), "figures", "--ssp", str(args.ssp)]
        old = [args.old_ehsfmu, "figures", "--ssp", str(args.old_ssp)]
        compare_figures(old, new, args.rounds)


if __name__ == "__main__":
    main()

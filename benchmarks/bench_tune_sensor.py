"""The PI tuned for a real sensor: ``ehsfmu tune`` of its three parameters under named sensor conditions.

Run ``python benchmarks/bench_tune_sensor.py [--sensor noisy] [--step 1e-3] [--workers 2] [--trials N]
[--holdout N] [--ssp-dir ssp/native]`` from the project folder after ``python build_fmu.py``
(``--sensor`` and ``--step`` repeatable; default every condition of ``ehsfmu.studies.sensors`` at 1e-3 s).
Each tuning runs ``controller.Kp`` in 0.01 … 3 V/N, ``controller.Ki`` in 1 … 300 V/(N·s) and
``controller.filter_cutoff`` in 1 … 1000 Hz (all on a log scale; 1000 Hz is hardly a filter at 1 ms)
of ``EHSForceControl_PI.ssp`` over the default cases, every case with the condition's sensor and a
noise seed of its own, and checks the best points on ``--holdout`` draws it never tuned on. It prints
per condition and step:

- the wall time of the tuning (target: at most 3 min on 2 workers), the CPU time this process and
  its workers spent, the load average of the machine at the end of the run, and the runs done (the early stop and the screening
  skip the others);
- the tuned values, the worst max |e| of the true force after 2 s and its case, the hold-out's worst
  and verdict, the largest valve travel TV(Vin) after 2 s over the cases;
- the entry of ``ehsfmu.studies.baselines.TUNED_PI`` to paste, and ``tune``'s pasteable line.
"""
from __future__ import annotations

import argparse
import os
import resource
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from ehsfmu.cosim.master import exit_process  # noqa: E402
from ehsfmu.studies.sensors import SENSOR_CONDITIONS  # noqa: E402
from ehsfmu.studies.tuning import (DEFAULT_DRAWS, DEFAULT_HOLDOUT, DEFAULT_TRIALS, default_cases,  # noqa: E402
                                   holdout_cases, parse_bound, tune)

PARAMETERS = ("controller.Kp=0.01:3", "controller.Ki=1:300", "controller.filter_cutoff=1:1000")


def _cpu() -> float:
    """CPU time of this process and its finished worker processes [s]."""
    return sum(usage.ru_utime + usage.ru_stime
               for usage in (resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)))


def tune_for(sensor: str, step: float, args) -> dict:
    """One tuning of the PI under ``sensor`` at ``step``: the result, wall and CPU time, load average."""
    package = args.ssp_dir / "EHSForceControl_PI.ssp"
    cases = default_cases(package, args.draws, args.seed, sensor=sensor)
    holdout = holdout_cases(package, args.holdout, args.seed, after=args.draws, sensor=sensor)
    cpu, start = _cpu(), time.perf_counter()
    result = tune(cases, [parse_bound(text) for text in PARAMETERS], steps=(step,), seed=args.seed,
                  trials=args.trials, workers=args.workers, holdout=holdout, progress_stream=sys.stderr)
    return {"sensor": sensor, "step": step, "result": result, "wall": time.perf_counter() - start,
            "cpu": _cpu() - cpu, "load": os.getloadavg()[0]}


def row(run: dict) -> str:
    result = run["result"]
    best, worst = result.best, result.evaluation.worst_result
    verdict = f"{result.evaluation.worst:.6g}" if result.evaluation.feasible else "infeasible"
    held = result.holdout
    held_text = "–" if held is None else f"{held.worst:.4g} ({'holds' if held.feasible else 'breaks'})"
    travel = max(r.total_variation_vin for r in result.evaluation.results)
    return (f"| {run['sensor']} | {run['step']:g} | {best['controller.Kp']:.6g} | {best['controller.Ki']:.6g} "
            f"| {best['controller.filter_cutoff']:.6g} | {verdict} | {worst.run.case.name} | {held_text} "
            f"| {travel:.4g} | {result.trials} | {result.runs} | {run['wall']:.0f} | {run['cpu']:.0f} "
            f"| {run['load']:.1f} |")


def entry(run: dict) -> str:
    result = run["result"]
    values = ", ".join(f'"{key}": {value!r}' for key, value in result.best.items())
    return f'{run["sensor"]!r}: {{{run["step"]!r}: {{{values}, "worst": {float(f"{result.evaluation.worst:.6g}")!r}}}}}'


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sensor", dest="sensors", action="append", choices=list(SENSOR_CONDITIONS))
    parser.add_argument("--step", dest="steps", action="append", type=float)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--trials", type=int, default=DEFAULT_TRIALS)
    parser.add_argument("--draws", type=int, default=DEFAULT_DRAWS)
    parser.add_argument("--holdout", type=int, default=DEFAULT_HOLDOUT)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--ssp-dir", type=Path, default=ROOT / "ssp" / "native")
    args = parser.parse_args()
    if not (args.ssp_dir / "EHSForceControl_PI.ssp").is_file():
        print(f"{args.ssp_dir / 'EHSForceControl_PI.ssp'}: missing; build it with python build_fmu.py", file=sys.stderr)
        return 1
    print("| sensor | h [s] | Kp [V/N] | Ki [V/(N.s)] | filter_cutoff [Hz] | worst max \\|e\\| after 2 s [N] "
          "| worst case | hold-out worst [N] | largest TV(Vin) after 2 s [V] | trials | runs | wall [s] | CPU [s] "
          "| load |", flush=True)
    print("|---|---:|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|", flush=True)
    runs = []
    for step in args.steps or [1e-3]:
        for sensor in args.sensors or list(SENSOR_CONDITIONS):
            runs.append(tune_for(sensor, step, args))
            print(row(runs[-1]), flush=True)
    print()
    for run in runs:
        print(entry(run))
    print()
    for run in runs:
        print(run["result"].line() if run["result"].feasible else run["result"].infeasible_message())
    return 0


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    exit_process(code)

"""Worst-case tuning of the PI (``ehsfmu tune``): how long it takes, and the tuned PI at each step.

Run ``python benchmarks/bench_tune.py [--steps 1e-4,2e-4,5e-4,1e-3,2e-3] [--workers 2] [--trials N]
[--draws N] [--seed S]`` from the project folder after ``python build_fmu.py``. It tunes
``controller.Kp`` in 0.01 … 3 V/N and ``controller.Ki`` in 1 … 300 V/(N·s) (both on a log scale) of
``ssp/native/EHSForceControl_PI.ssp`` over the default cases (fig3, fig6, uncertain, the realistic
actuator on fig3 and fig6, the perturbed plants), one step at a time, and prints:

1. the wall time of the tuning at h = 1e-3 s on the workers (target: at most 2 min on 2 workers),
   with the CPU time the workers spent and the machine's load average over the run, since other
   work on the machine stretches the wall time;
2. per step: the best gains, the worst max |e| after 2 s and the case where it is, the trials, the
   wall time, and the same gains on 100 perturbed plants they were not tuned on (seed ``--seed`` +
   1): how many break a constraint and the worst max |e| of the others; the pasteable line of each.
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
from ehsfmu.studies.tuning import (DEFAULT_DRAWS, DEFAULT_TRIALS, default_cases, draw_cases, evaluate,  # noqa: E402
                                   parse_bound, tune)

PACKAGE = ROOT / "ssp" / "native" / "EHSForceControl_PI.ssp"
GAINS = ("controller.Kp=0.01:3", "controller.Ki=1:300")
TIMED_STEP = 1e-3
UNSEEN_DRAWS = 100


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def tune_at(step: float, args) -> dict:
    """One tuning at ``step``: the result, its wall time, the workers' CPU time and the load average."""
    cases = default_cases(PACKAGE, args.draws, args.seed)
    cpu, start = _children_cpu(), time.perf_counter()
    result = tune(cases, [parse_bound(text) for text in GAINS], steps=(step,), seed=args.seed, trials=args.trials,
                  workers=args.workers, progress_stream=sys.stderr)
    return {"step": step, "result": result, "wall": time.perf_counter() - start, "cpu": _children_cpu() - cpu,
            "load": os.getloadavg()[0]}


def unseen(run: dict, args) -> dict:
    """The tuned gains on :data:`UNSEEN_DRAWS` perturbed plants of another seed: constraint breaks and worst max |e|."""
    evaluation = evaluate(draw_cases(PACKAGE, UNSEEN_DRAWS, args.seed + 1), run["result"].best, steps=(run["step"],),
                          workers=args.workers)
    held = [r.max_error for r in evaluation.results if r.feasible]
    return {"broken": len(evaluation.results) - len(held), "worst": max(held, default=float("nan"))}


def row(run: dict) -> str:
    result, check = run["result"], run["unseen"]
    best, worst = result.best, result.evaluation.worst_result
    verdict = f"{result.evaluation.worst:.4g}" if result.feasible else "infeasible"
    return (f"| {run['step']:g} | {best['controller.Kp']:.6g} | {best['controller.Ki']:.6g} | {verdict} "
            f"| {worst.run.case.name} | {result.trials} | {run['wall']:.0f} | {check['broken']} "
            f"| {check['worst']:.4g} |")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", default="1e-4,2e-4,5e-4,1e-3,2e-3", help="steps of the table, comma-separated")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--trials", type=int, default=DEFAULT_TRIALS)
    parser.add_argument("--draws", type=int, default=DEFAULT_DRAWS)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    if not PACKAGE.is_file():
        print(f"{PACKAGE}: missing; build it with python build_fmu.py", file=sys.stderr)
        return 1
    steps = [float(text) for text in args.steps.split(",") if text.strip()]
    timed = tune_at(TIMED_STEP, args)
    cases = len(timed["result"].cases)
    print(f"tuning {', '.join(GAINS)} of {PACKAGE.name} at h = {TIMED_STEP:g} s over {cases} cases, "
          f"{timed['result'].trials} trials on {args.workers} workers: {timed['wall']:.1f} s wall "
          f"(target <= 120 s), {timed['cpu']:.1f} s CPU in the workers, load average {timed['load']:.1f} "
          f"on {os.cpu_count()} cores", flush=True)
    runs = [timed if step == TIMED_STEP else tune_at(step, args) for step in steps]
    for run in runs:
        run["unseen"] = unseen(run, args)
    print(f"\n| h [s] | Kp [V/N] | Ki [V/(N.s)] | worst max \\|e\\| after 2 s [N] | worst case | trials | wall [s] "
          f"| of {UNSEEN_DRAWS} other draws: broken | their worst max \\|e\\| [N] |")
    print("|---:|---:|---:|---:|---|---:|---:|---:|---:|")
    for run in runs:
        print(row(run))
    print()
    for run in runs:
        print(run["result"].line() if run["result"].feasible else run["result"].infeasible_message())
    return 0


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    exit_process(code)

"""The sampled-data design against the tuned PI at every step: the table of docs/sampled-data-control.md.

For each step of ehsfmu.studies.rate.STEPS, on the default cases of ``ehsfmu tune`` with ``--draws``
seeded ±20 % plants (fig3, fig6, uncertain, the draws on fig3, the realistic actuator on fig3 and
fig6), and again on draws of another seed (plants neither design saw): the worst max |e| after 2 s
of the sampled-data design (EHSForceControl_Sampled.ssp) and of the PI tuned at that step
(ehsfmu.studies.baselines.TUNED_PI), on the ideal plant's cases and on the realistic actuator's, and
the PI again on the 37 cases it was tuned on (the default 32 draws, seed 0: its best light, which the
ratios use), and whether every case holds (no failure, no chatter, within ±10 V). At 1e-4 s also
today's integral variant. Native packages; prints a Markdown table.

    python benchmarks/bench_sampled.py [--ssp-dir ssp/native] [--draws 100] [--seeds 0,1] [--workers 2]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ehsfmu.studies.rate import FORMS, STEPS, RatePoint
from ehsfmu.studies.tuning import DEFAULT_DRAWS, default_cases, evaluate


def _point(form, ssp_dir: Path, step: float, draws: int, seed: int, workers: int) -> RatePoint:
    cases = default_cases(ssp_dir / f"{form.package}.ssp", draws, seed)
    return RatePoint.from_evaluation(form.name, step, evaluate(cases, form.values(step), steps=(step,),
                                                               workers=workers))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ssp-dir", type=Path, default=Path("ssp/native"))
    parser.add_argument("--draws", type=int, default=100)
    parser.add_argument("--seeds", default="0,1")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--steps", default=",".join(f"{h:g}" for h in STEPS))
    args = parser.parse_args(argv)
    forms = {form.name: form for form in FORMS}
    steps = [float(h) for h in args.steps.split(",")]
    print(f"{args.draws} draws per seed, seeds {args.seeds}; worst max |e| after 2 s [N], ideal / realistic; "
          "* = some case fails, chatters or leaves ±10 V\n")
    tuning_cases = len(default_cases(args.ssp_dir / f"{forms['tuned PI'].package}.ssp", DEFAULT_DRAWS, 0))
    print(f"| seed | h [s] | sampled-data | tuned PI | tuned PI, its {tuning_cases} tuning cases | ratio ideal | ratio realistic "
          "| integral variant |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|")
    started = time.perf_counter()
    for seed in (int(s) for s in args.seeds.split(",")):
        for step in steps:
            sampled = _point(forms["sampled-data"], args.ssp_dir, step, args.draws, seed, args.workers)
            pi = _point(forms["tuned PI"], args.ssp_dir, step, args.draws, seed, args.workers)
            own = _point(forms["tuned PI"], args.ssp_dir, step, DEFAULT_DRAWS, 0, args.workers)
            variant = ""
            if step == steps[0]:
                v = _point(forms["integral variant"], args.ssp_dir, step, args.draws, seed, args.workers)
                variant = f"{v.ideal:.3g} / {v.realistic:.3g}{'' if v.holds else ' *'}"

            def cell(p):
                return f"{p.ideal:.3g} / {p.realistic:.3g}{'' if p.holds else ' *'}"

            print(f"| {seed} | {step:g} | {cell(sampled)} | {cell(pi)} | {cell(own)} | 1/{own.ideal / sampled.ideal:.3g} | "
                  f"1/{own.realistic / sampled.realistic:.3g} | {variant} |", flush=True)
            for p in (sampled, pi):
                if not p.holds:
                    print(f"  ({p.form} at {step:g} s: {p.why})", file=sys.stderr)
    print(f"\n{time.perf_counter() - started:.0f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())

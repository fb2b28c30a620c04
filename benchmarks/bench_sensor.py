"""Who wins where with a real sensor: the table of the sampled-data design told its sensor against the PI tuned for it.

Run ``python benchmarks/bench_sensor.py [--step H ...] [--sensor NAME ...] [--seeds 3] [--draws 32]
[--holdout 16] [--workers 2] [--ssp-dir ssp/native]`` from the project folder after ``python build_fmu.py``
(default: every step of ``ehsfmu.studies.rate.STEPS`` and every condition of
``ehsfmu.studies.sensors.SENSOR_CONDITIONS``). It prints ``sensor.md``'s table
(:func:`ehsfmu.studies.sensor_study.sensor_table`) and, per condition and step, the verdict on the
targets:

- no failure and the valve never at ±10 V after 2 s (the design);
- nominal (fig3, fig6, uncertain) and realistic actuator (fig3, fig6): the design's worst true max |e| at
  most 1/3 of the PI's tuned for the same sensor and step;
- the ±20 % draws and the hold-out draws: at most 1/2 of the PI's;
- valve travel no larger than the PI's on every case;
- a perfect sensor: the realistic actuator at least 5 times better than the PI.

A PI that was not tuned for the condition at that step is the perfect sensor's (the table says so), and
its verdict is marked as against that PI. The time of the whole run is printed at the end.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from ehsfmu.cosim.master import exit_process  # noqa: E402
from ehsfmu.studies.rate import STEPS  # noqa: E402
from ehsfmu.studies.sensor_study import DESIGN, PI, sensor_study, sensor_table, travel_ratio  # noqa: E402
from ehsfmu.studies.sensors import SENSOR_CONDITIONS  # noqa: E402


def verdicts(points) -> list[str]:
    """One line per condition and step: which targets hold, with the numbers of those that do not."""
    by = {}
    for p in points:
        by.setdefault((p.condition, p.step), {})["design" if p.form == DESIGN else "pi"] = p
    lines = []
    for (condition, step), pair in by.items():
        design, pi = pair["design"], pair["pi"]
        missed = []
        if not design.holds:
            missed.append(f"does not hold ({design.why})")
        for group, share in (("nominal", 1 / 3), ("realistic", 1 / 3), ("draws", 1 / 2), ("holdout", 1 / 2)):
            d, p = design.worst(group), pi.worst(group)
            if math.isnan(d) or math.isnan(p):
                continue
            if not d <= share * p:
                missed.append(f"{group} {d:.3g} N > 1/{round(1 / share)} of the PI's {p:.3g} N")
        ratio = travel_ratio(design, pi)
        if math.isfinite(ratio) and ratio > 1.0:
            missed.append(f"valve travel up to {ratio:.4g} times the PI's")
        if SENSOR_CONDITIONS[condition].ideal and not design.realistic * 5 <= pi.realistic:
            missed.append(f"realistic actuator only {pi.realistic / design.realistic:.3g}× better (target 5×)")
        against = "" if pi.form == PI else " (against the PI tuned for a perfect sensor)"
        lines.append(f"- {condition} at {step:g} s{against}: " + ("every target met" if not missed else
                                                               "; ".join(missed)))
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--step", type=float, action="append", help="communication step [s] (repeatable)")
    parser.add_argument("--sensor", action="append", choices=list(SENSOR_CONDITIONS), help="condition (repeatable)")
    parser.add_argument("--seeds", type=int, default=3, help="noise realisations of every case (default 3)")
    parser.add_argument("--draws", type=int, default=32, help="±20 %% draws (default 32)")
    parser.add_argument("--holdout", type=int, default=16, help="hold-out draws (default 16)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--ssp-dir", type=Path, default=ROOT / "ssp" / "native")
    args = parser.parse_args()
    steps = tuple(args.step or STEPS)
    conditions = tuple(args.sensor or SENSOR_CONDITIONS)
    start = time.perf_counter()
    points = sensor_study(args.ssp_dir, conditions, steps, seeds=args.seeds, draws=args.draws,
                          holdout=args.holdout, workers=args.workers)
    print(sensor_table(points, args.draws, args.seeds, args.holdout))
    print("Targets:\n")
    print("\n".join(verdicts(points)))
    print(f"\n{len(points)} points in {time.perf_counter() - start:.0f} s")
    sys.stdout.flush()
    exit_process(0)


if __name__ == "__main__":
    main()

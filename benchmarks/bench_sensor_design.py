"""The sampled-data design told its sensor against the PI, in closed loops of the pure models: the table of
docs/sampled-data-control.md ("A told sensor").

Each run: the paper's plant (ehsfmu.models.plant) or the realistic actuator (ehsfmu.models.plant_hf), the
controller, and a load cell between them (Gaussian noise drawn from its seed, a mid-tread quantization of
step q, a delay of d samples: reading_k = q round((F_{k-d} + n_k)/q)); 10 s at the step h; fig3
(r = 1200 + 200 sin 2t) and fig6 (r = 1000 + 300 sin 5t), three noise seeds. Printed per sensor condition
(ehsfmu.studies.sensors): the worst true max |F_ref - F| after 2 s, the largest valve travel
TV(Vin) = sum |Vin_{k+1} - Vin_k| after 2 s, and whether |Vin| reaches 10 V after 2 s (``*``), for the
design told the condition's sigma and d, and for the PI of ehsfmu.studies.baselines.TUNED_PI at that step
(the PI tuned for a perfect sensor, or the gains given with --pi). ``--draws N`` adds N seeded ±20 %
plants (fig3, the parameters of ehsfmu.studies.robustness.PERTURBED), the design keeping the nominal ones.

    python benchmarks/bench_sensor_design.py [--steps 1e-3] [--conditions ideal,noisy] [--plants ideal,hf]
                                             [--draws 0] [--seeds 0,1,2] [--workers 2] [--stop 10]
"""
from __future__ import annotations

import argparse
import itertools
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace

import numpy as np

from ehsfmu.models.parameters import (ActuatorParameters, ControllerParameters, PIParameters, PlantHFParameters,
                                      PlantParameters)
from ehsfmu.models.pi_control import PIForceController
from ehsfmu.models.plant import Plant
from ehsfmu.models.plant_hf import PlantHF
from ehsfmu.models.reference import sine_reference
from ehsfmu.models.sampled_control import SampledHOSMC
from ehsfmu.studies.baselines import tuned_pi
from ehsfmu.studies.robustness import PERTURBED
from ehsfmu.studies.sensors import SENSOR_CONDITIONS

SCENARIOS = {"fig3": (1200.0, 200.0, 2.0), "fig6": (1000.0, 300.0, 5.0)}
#: The realistic actuator's valve in the design's model (its packages' Sampled_HF.ssv).
HF_VALVE = {"valve_bandwidth": 2.0 * math.pi * 100.0, "valve_damping": 0.7}


def actuator_draws(count: int, seed: int = 0, fraction: float = 0.2) -> list[ActuatorParameters]:
    """``count`` plants with each parameter of PERTURBED uniform within ±fraction of its nominal value."""
    generator = np.random.default_rng(seed)
    nominal = ActuatorParameters()
    draws = []
    for _ in range(count):
        values = {name: float(getattr(nominal, name) * generator.uniform(1.0 - fraction, 1.0 + fraction))
                  for name in PERTURBED}
        draws.append(replace(nominal, **values))
    return draws


def run(controller: str, plant: str, scenario: str, condition: str, seed: int, step: float, stop: float = 10.0,
        actuator: ActuatorParameters | None = None, pi: tuple | None = None, design: dict | None = None):
    """``(max |e| after 2 s, TV(Vin) after 2 s, max |Vin| after 2 s)`` of one closed loop; inf on a failure."""
    sensor = SENSOR_CONDITIONS[condition]
    offset, amplitude, omega = SCENARIOS[scenario]
    actuator = actuator or ActuatorParameters()
    if plant == "hf":
        model = PlantHF(PlantHFParameters(actuator=actuator))
    else:
        model = Plant(PlantParameters(actuator=actuator))
    if controller == "design":
        values = dict(design=1, saturate_output=True, sensor_noise=sensor.told_noise,
                      measurement_delay=sensor.delay_samples, **(HF_VALVE if plant == "hf" else {}))
        values.update(design or {})
        control = SampledHOSMC(ControllerParameters(**values))
    else:
        gains = pi or (tuned_pi(step)["controller.Kp"], tuned_pi(step)["controller.Ki"])
        control = PIForceController(PIParameters(Kp=gains[0], Ki=gains[1]))
    samples = round(stop / step)
    noise = np.random.default_rng(seed).standard_normal(samples + 1) * sensor.noise_std
    past = [model.outputs()["F"]] * (sensor.delay_samples + 1)
    worst = travel = peak = 0.0
    last = None
    try:
        for k in range(samples + 1):
            t = k * step
            force = model.outputs()["F"]
            past = [force, *past[:-1]]
            reading = past[-1] + noise[k]
            if sensor.resolution > 0.0:
                reading = sensor.resolution * round(reading / sensor.resolution)
            reference = sine_reference(t, offset, amplitude, omega)
            v = control.sample(reading, reference)
            if t >= 2.0:
                worst = max(worst, abs(reference[0] - force))
                peak = max(peak, abs(v))
                travel += abs(v - last) if last is not None else 0.0
                last = v
            control.advance(step)
            model.advance(step, v)
    except (ArithmeticError, ValueError):
        return math.inf, math.inf, math.inf
    if not math.isfinite(worst):
        return math.inf, math.inf, math.inf
    return worst, travel, peak


def _run(args):
    return run(*args[:-1], **args[-1])


def cell(results) -> str:
    worst = max(r[0] for r in results)
    travel = max(r[1] for r in results)
    limit = any(r[2] >= 10.0 - 1e-9 for r in results)
    return f"{worst:.3g} / {travel:.3g}{' *' if limit else ''}"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", default="1e-3")
    parser.add_argument("--conditions", default=",".join(SENSOR_CONDITIONS))
    parser.add_argument("--plants", default="ideal,hf")
    parser.add_argument("--scenarios", default="fig3,fig6")
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--draws", type=int, default=0)
    parser.add_argument("--draw-seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--stop", type=float, default=10.0)
    parser.add_argument("--pi", default=None, help="Kp,Ki of the PI (default: TUNED_PI at each step)")
    parser.add_argument("--controllers", default="design,pi")
    parser.add_argument("--set", action="append", default=[], help="a design parameter name=value")
    args = parser.parse_args(argv)
    steps = [float(h) for h in args.steps.split(",")]
    conditions = args.conditions.split(",")
    seeds = [int(s) for s in args.seeds.split(",")]
    scenarios = args.scenarios.split(",")
    pi = tuple(float(x) for x in args.pi.split(",")) if args.pi else None
    design = {}
    for item in args.set:
        name, value = item.split("=")
        design[name] = type(getattr(ControllerParameters(), name))(float(value))
    controllers = args.controllers.split(",")
    groups = [(plant, None) for plant in args.plants.split(",")]
    groups += [(f"draw {i}", a) for i, a in enumerate(actuator_draws(args.draws, args.draw_seed))]
    jobs, keys = [], []
    for step, condition, (plant, actuator), controller in itertools.product(steps, conditions, groups, controllers):
        for scenario, seed in itertools.product(scenarios if actuator is None else ["fig3"], seeds):
            kind = "ideal" if actuator is not None else plant
            jobs.append((controller, kind, scenario, condition, seed, step, args.stop,
                         dict(actuator=actuator, pi=pi, design=design)))
            keys.append((step, condition, "draws" if actuator is not None else plant, controller))
    started = time.perf_counter()
    with ProcessPoolExecutor(args.workers) as pool:
        results = list(pool.map(_run, jobs, chunksize=1))
    table = {}
    for key, result in zip(keys, results):
        table.setdefault(key, []).append(result)
    plants = [p for p in args.plants.split(",")] + (["draws"] if args.draws else [])
    print(f"worst true max |e| after 2 s [N] / largest TV(Vin) after 2 s [V]; * = |Vin| reaches 10 V after 2 s; "
          f"{args.stop:g} s, {','.join(scenarios)} x seeds {args.seeds}"
          + (f"; {args.draws} draws (seed {args.draw_seed}) on fig3" if args.draws else "") + "\n")
    header = "| h [s] | sensor | " + " | ".join(f"{p}: {c}" for p in plants for c in controllers)
    if "design" in controllers and "pi" in controllers:
        header += " | " + " | ".join(f"{p}: ratio" for p in plants)
    print(header + " |")
    print("|" + "---:|" * (header.count("|")))
    for step, condition in itertools.product(steps, conditions):
        row = [f"{step:g}", condition]
        row += [cell(table[(step, condition, p, c)]) for p in plants for c in controllers]
        if "design" in controllers and "pi" in controllers:
            row += [f"1/{max(r[0] for r in table[(step, condition, p, 'pi')]) / max(r[0] for r in table[(step, condition, p, 'design')]):.3g}"
                    for p in plants]
        print("| " + " | ".join(row) + " |", flush=True)
    print(f"\n{time.perf_counter() - started:.0f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())

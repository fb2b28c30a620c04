"""The fair baselines: the PI (and PIOBC) gains tuned by ``ehsfmu tune`` at each communication step and sensor.

Every comparison of the project states HOSMC against the PI tuned at the same step over the same
cases, with the same sensor; the PI with its classical-rule gains (:func:`ehsfmu.models.pi_control.pi_tuning`,
the packages' default, Kp 0.136 V/N, Ki 0.671 V/(N s)) stays as a labelled row.

**The perfect sensor** (``TUNED_PI["ideal"]``): the values below are what

    ehsfmu tune ssp/native/EHSForceControl_PI.ssp --param controller.Kp=0.01:3 --param controller.Ki=1:300 \\
        --step H --draws 32 --seed 0 --workers 2

printed as its last line (``--draws 32`` is the default; the default cases: fig3, fig6, uncertain, 32
seeded ±20 % draws on fig3, the realistic actuator on fig3 and fig6, 37 cases; 10 s runs);
``benchmarks/bench_tune.py`` runs it again at every step and prints the same table (docs/tuning.md).
Tuned on 8 draws (13 cases) the gains came out more aggressive and chattered on some of 100 draws they
were not tuned on; tuned on 32 they break no constraint on those (docs/tuning.md). They were tuned with the
chatter test of that time (the valve's travel after 2 s at most 1.5 times the reference's need), stricter
than today's (no sample at the valve's limit after 2 s): they meet both.

**A named sensor** (``TUNED_PI[condition]``, :mod:`ehsfmu.studies.sensors`): the PI's three parameters,
with its low-pass on F_meas, are what

    ehsfmu tune ssp/native/EHSForceControl_PI.ssp --sensor CONDITION --param controller.Kp=0.01:3 \
        --param controller.Ki=1:300 --param controller.filter_cutoff=1:1000 --step H --seed 0 --workers 2

printed (the default cases with the condition's sensor, a noise seed per case, 16 hold-out draws checked):
:data:`TUNED_PI_SENSOR_STEPS` lists the conditions and steps tuned; the others are missing
(:func:`tuned_pi` says so).

The reconstructed PIOBC's backstepping gains and its two time units, over the 13 cases of 8 draws, are what

    ehsfmu tune ssp/native/EHSForceControl_PIOBC.ssp --param controller.k1=0.1:20 --param controller.k2=0.1:20 \
        --param controller.k3=0.1:20 --param controller.control_time_unit=1e-3:1 \
        --param controller.observer_time_unit=1e-4:1e-2 --set controller.saturate_output=true \
        --step H --draws 8 --trials 120 --seed 0 --workers 2

printed (docs/baselines.md). The output limit (±10 V, the PI's default) is part of the set: without it
PIOBC leaves the valve's range on every case; with the paper's time units (1 ms, 0.06 s) held and only
k1, k2, k3 tuned, no point was feasible at 1e-4 s (it chatters on the realistic actuator and the draws).
"""
from __future__ import annotations

__all__ = ["TUNED_PI", "TUNED_PI_SENSOR_STEPS", "TUNED_PIOBC", "tuned_pi", "tuned_piobc"]

#: ``{sensor condition: {step [s]: {"controller.Kp": V/N, "controller.Ki": V/(N s)[, "controller.filter_cutoff":
#: Hz]}}}``, and the worst max |e| [N] (of the true force) tune printed.
TUNED_PI = {
    "ideal": {
        1e-4: {"controller.Kp": 0.153493, "controller.Ki": 47.487, "worst": 1.10877},
        2e-4: {"controller.Kp": 0.155276, "controller.Ki": 46.4978, "worst": 1.11706},
        5e-4: {"controller.Kp": 0.20859, "controller.Ki": 57.004, "worst": 0.916773},
        1e-3: {"controller.Kp": 0.417626, "controller.Ki": 85.8579, "worst": 0.607065},
        2e-3: {"controller.Kp": 0.932071, "controller.Ki": 95.0631, "worst": 0.485579},
    },
    "loadcell": {
        1e-4: {"controller.Kp": 0.287104, "controller.Ki": 63.7989, "controller.filter_cutoff": 362.573,
               "worst": 0.922008},
        5e-4: {"controller.Kp": 0.583302, "controller.Ki": 93.3948, "controller.filter_cutoff": 245.133,
               "worst": 0.910569},
        1e-3: {"controller.Kp": 0.64616, "controller.Ki": 85.9029, "controller.filter_cutoff": 302.019,
               "worst": 0.669563},
        2e-3: {"controller.Kp": 0.731607, "controller.Ki": 78.0348, "controller.filter_cutoff": 225.029,
               "worst": 0.743853},
    },
    "noisy": {
        1e-4: {"controller.Kp": 0.25745, "controller.Ki": 52.5808, "controller.filter_cutoff": 396.257,
               "worst": 1.10875},
        2e-4: {"controller.Kp": 0.244777, "controller.Ki": 49.3038, "controller.filter_cutoff": 514.19,
               "worst": 1.23061},
        5e-4: {"controller.Kp": 0.437575, "controller.Ki": 72.2064, "controller.filter_cutoff": 287.445,
               "worst": 1.26509},
        1e-3: {"controller.Kp": 0.482325, "controller.Ki": 60.2785, "controller.filter_cutoff": 326.076,
               "worst": 1.3693},
        2e-3: {"controller.Kp": 0.681158, "controller.Ki": 47.2553, "controller.filter_cutoff": 440.294,
               "worst": 1.73826},
    },
    "very-noisy": {
        5e-4: {"controller.Kp": 0.257009, "controller.Ki": 35.5567, "controller.filter_cutoff": 313.455,
               "worst": 2.84578},
        1e-3: {"controller.Kp": 0.333403, "controller.Ki": 28.5189, "controller.filter_cutoff": 196.5,
               "worst": 3.18765},
        2e-3: {"controller.Kp": 0.316978, "controller.Ki": 19.176, "controller.filter_cutoff": 565.639,
               "worst": 4.76897},
    },
    "adc16": {
        5e-4: {"controller.Kp": 0.362256, "controller.Ki": 52.0664, "controller.filter_cutoff": 377.099,
               "worst": 1.02339},
        1e-3: {"controller.Kp": 0.545063, "controller.Ki": 67.3, "controller.filter_cutoff": 384.946,
               "worst": 0.868578},
        2e-3: {"controller.Kp": 0.729475, "controller.Ki": 69.7334, "controller.filter_cutoff": 235.05,
               "worst": 0.95478},
    },
    "delay1": {
        1e-4: {"controller.Kp": 0.343455, "controller.Ki": 67.894, "controller.filter_cutoff": 447.055,
               "worst": 0.866403},
        5e-4: {"controller.Kp": 0.715484, "controller.Ki": 105.751, "controller.filter_cutoff": 995.275,
               "worst": 0.872582},
        1e-3: {"controller.Kp": 0.855283, "controller.Ki": 92.6927, "controller.filter_cutoff": 724.966,
               "worst": 1.57108},
        2e-3: {"controller.Kp": 0.598722, "controller.Ki": 56.1186, "controller.filter_cutoff": 862.111,
               "worst": 3.07736},
    },
    "delayed": {
        1e-4: {"controller.Kp": 0.301427, "controller.Ki": 75.1102, "controller.filter_cutoff": 721.245,
               "worst": 0.794689},
        5e-4: {"controller.Kp": 0.745127, "controller.Ki": 99.5517, "controller.filter_cutoff": 896.442,
               "worst": 1.59639},
        1e-3: {"controller.Kp": 0.269021, "controller.Ki": 36.7117, "controller.filter_cutoff": 996.988,
               "worst": 3.23001},
        2e-3: {"controller.Kp": 0.481196, "controller.Ki": 28.4776, "controller.filter_cutoff": 731.496,
               "worst": 6.12636},
    },
    "rig": {
        1e-4: {"controller.Kp": 0.26433, "controller.Ki": 56.7639, "controller.filter_cutoff": 530.038,
               "worst": 1.10811},
        2e-4: {"controller.Kp": 0.331777, "controller.Ki": 65.2182, "controller.filter_cutoff": 702.672,
               "worst": 1.32967},
        5e-4: {"controller.Kp": 0.677619, "controller.Ki": 66.6346, "controller.filter_cutoff": 972.447,
               "worst": 1.54071},
        1e-3: {"controller.Kp": 0.492805, "controller.Ki": 32.1366, "controller.filter_cutoff": 643.558,
               "worst": 2.34831},
        2e-3: {"controller.Kp": 0.275725, "controller.Ki": 22.734, "controller.filter_cutoff": 581.492,
               "worst": 4.22874},
    },
}

#: The steps tuned for each sensor condition (the rest of :data:`ehsfmu.studies.sensors.SENSOR_CONDITIONS` × steps
#: is missing).
TUNED_PI_SENSOR_STEPS = {condition: tuple(sorted(table)) for condition, table in TUNED_PI.items()}

#: The reconstructed PIOBC's backstepping gains k1, k2, k3 (scaled time) and time units [s] tuned the same way,
#: with its output limited to ±10 V, by step, and the worst max |e| [N] tune printed.
TUNED_PIOBC = {
    1e-4: {"controller.saturate_output": True, "controller.k1": 1.87177, "controller.k2": 5.43289,
           "controller.k3": 9.26033, "controller.control_time_unit": 0.00254949,
           "controller.observer_time_unit": 0.00278808, "worst": 0.288933},
    2e-4: {"controller.saturate_output": True, "controller.k1": 1.87177, "controller.k2": 5.43289,
           "controller.k3": 9.26033, "controller.control_time_unit": 0.00254949,
           "controller.observer_time_unit": 0.00278808, "worst": 0.293303},
    5e-4: {"controller.saturate_output": True, "controller.k1": 3.61844, "controller.k2": 1.09541,
           "controller.k3": 5.52824, "controller.control_time_unit": 0.0030391,
           "controller.observer_time_unit": 0.00565512, "worst": 1.25704},
    # 1e-3: infeasible at this step: "no point of 60 trials meets the constraints over 13 cases at h = 0.001 s;
    # the least infeasible ... breaks them on 9 case runs: HF fig3 at h = 0.001 s chatters (TV(Vin) 35.4 V >
    # 27.7 V); draw 0 at h = 0.001 s chatters (TV(Vin) 262.9 V > 26.24 V); draw 1 ... (2291 V > 32.76 V); and 6 more"
    # 2e-3: feasible only by hardly acting (peak |Vin| 0.035-0.165 V on five draws): 1.3-8.1 kN on every case.
    2e-3: {"controller.saturate_output": True, "controller.k1": 5.77696, "controller.k2": 0.495242,
           "controller.k3": 0.130041, "controller.control_time_unit": 0.0858934,
           "controller.observer_time_unit": 0.000661818, "worst": 8081.02},
}


def _at(table: dict, step: float, what: str) -> dict:
    for tuned_step, values in table.items():
        if abs(step - tuned_step) <= 1e-9 * tuned_step:
            return {name: value for name, value in values.items() if name.startswith("controller.")}
    steps = ", ".join(f"{h:g}" for h in sorted(table))
    raise ValueError(f"no {what} gains tuned at h = {step:g} s: tuned at {steps} s (run ehsfmu tune at that step)")


def tuned_pi(step: float, sensor: str = "ideal") -> dict:
    """The PI's ``--set`` values tuned at ``step`` [s] for the named ``sensor`` condition (:data:`TUNED_PI`).

    A ``ValueError`` naming what was tuned when that condition or step was not.
    """
    from .sensors import sensor_condition

    sensor_condition(sensor)  # an unknown name: the known ones
    if sensor not in TUNED_PI:
        raise ValueError(f"no PI tuned for the sensor {sensor!r}: tuned for {', '.join(TUNED_PI)} (run ehsfmu tune "
                         f"--sensor {sensor})")
    return _at(TUNED_PI[sensor], step, "PI" if sensor == "ideal" else f"PI ({sensor} sensor)")


def tuned_piobc(step: float) -> dict:
    """The tuned PIOBC's ``--set`` values at ``step`` [s] (:data:`TUNED_PIOBC`)."""
    return _at(TUNED_PIOBC, step, "PIOBC")

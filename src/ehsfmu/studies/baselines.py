"""The fair baselines: the PI (and PIOBC) gains tuned by ``ehsfmu tune`` at each communication step.

Every comparison of the project states HOSMC against the PI tuned at the same step over the same
cases; the PI with its classical-rule gains (:func:`ehsfmu.models.pi_control.pi_tuning`, the packages'
default, Kp 0.136 V/N, Ki 0.671 V/(N s)) stays as a labelled row. The values below are what

    ehsfmu tune ssp/native/EHSForceControl_PI.ssp --param controller.Kp=0.01:3 --param controller.Ki=1:300 \\
        --step H --seed 0 --workers 2

printed as its last line (the default cases: fig3, fig6, uncertain, 8 seeded ±20 % draws on fig3, the
realistic actuator on fig3 and fig6; 10 s runs); ``benchmarks/bench_tune.py`` runs it again at every
step and prints the same table (docs/tuning.md).
"""
from __future__ import annotations

__all__ = ["TUNED_PI", "TUNED_PIOBC", "tuned_pi", "tuned_piobc"]

#: ``{step [s]: {"controller.Kp": V/N, "controller.Ki": V/(N s)}}``, and the worst max |e| [N] tune printed.
TUNED_PI = {
    1e-4: {"controller.Kp": 0.208537, "controller.Ki": 61.4433, "worst": 0.847293},
    2e-4: {"controller.Kp": 0.216477, "controller.Ki": 64.6032, "worst": 0.814017},
    5e-4: {"controller.Kp": 0.259308, "controller.Ki": 69.1835, "worst": 0.761882},
    1e-3: {"controller.Kp": 0.473951, "controller.Ki": 92.7646, "worst": 0.558861},
    2e-3: {"controller.Kp": 0.932071, "controller.Ki": 95.0631, "worst": 0.485579},
}

#: The reconstructed PIOBC's backstepping gains tuned the same way, by step.
TUNED_PIOBC = {}


def _at(table: dict, step: float, what: str) -> dict:
    for tuned_step, values in table.items():
        if abs(step - tuned_step) <= 1e-9 * tuned_step:
            return {name: value for name, value in values.items() if name.startswith("controller.")}
    steps = ", ".join(f"{h:g}" for h in sorted(table))
    raise ValueError(f"no {what} gains tuned at h = {step:g} s: tuned at {steps} s (run ehsfmu tune at that step)")


def tuned_pi(step: float) -> dict:
    """The tuned PI's ``--set`` values at ``step`` [s] (:data:`TUNED_PI`)."""
    return _at(TUNED_PI, step, "PI")


def tuned_piobc(step: float) -> dict:
    """The tuned PIOBC's ``--set`` values at ``step`` [s] (:data:`TUNED_PIOBC`)."""
    return _at(TUNED_PIOBC, step, "PIOBC")

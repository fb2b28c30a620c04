"""Tier 3: every pythonfmu FMU driven out of its model's range ends where its native twin ends.

A model that leaves its valid range (a chamber volume that vanishes, a numerical overflow)
makes the FMU discard the step. Both FMI 2.0 editions then ask the host to end
(``fmi2Terminated`` true at ``fmi2LastSuccessfulTime``, the step's start) and refuse the same
step from the same state with fmi2Error; fmpy's ``simulate_fmu`` ends there. Before, the
pythonfmu edition answered fmi2Terminated false and computed the same failing step again at
every retry: ``simulate_fmu`` looped until its timeout (139,920 rows in 20 s on
HOSMCController where the native FMU gives 40).
"""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from ehsfmu.fmi.native_edition import find_compiler

pytestmark = [pytest.mark.fmu, pytest.mark.skipif(find_compiler() is None, reason="no C compiler: no native edition")]

DBL_MAX = sys.float_info.max
OK, DISCARD, ERROR = 0, 2, 3

#: Per FMU: simulate_fmu's start values (inputs and parameters, held constant) that drive the model
#: out of its range, the stop time, the communication step, and the start of the message it ends with.
SCENARIOS = {
    # the actuator at a million volts reaches the cylinder end
    "EHSPlant": ({"Vin": 1e6}, 0.01, 1e-4, "ChamberVolumeError: chamber volume vanished"),
    # a disturbance force far beyond what the end stops hold drives the piston through them
    "EHSPlantHF": ({"d1": 1e12}, 0.05, 1e-4, "ChamberVolumeError: chamber volume vanished"),
    # a measured force beyond the nominal plant's range: the observer's estimate follows it there
    "HOSMCController": ({"F_meas": 2e4, "F_ref": 2e4}, 0.01, 1e-4, "ChamberVolumeError: chamber volume vanished"),
    # the case of the report: constant F_meas = F_ref = 1000 N, the backstepping law's plant model leaves
    "PIOBCController": ({"F_meas": 1000.0, "F_ref": 1000.0}, 0.01, 1e-4,
                        "ChamberVolumeError: chamber volume vanished"),
    # an unlimited integrator of a huge gain: Vin overflows at the first step
    "PIController": ({"F_ref": 1e10, "Ki": 1e300, "saturate_output": False}, 0.01, 1e-3,
                     "output Vin = inf is not finite"),
    # a sine about the largest double: F_ref overflows as soon as the sine is not 0
    "ForceReference": ({"offset": DBL_MAX, "amplitude": 1e300, "omega": 1.0}, 0.01, 1e-3,
                       "output F_ref = inf is not finite"),
    # omega * t overflows after 1 s: cos(inf) is a domain error (fmi2Error in both editions)
    "DisturbanceSource": ({"omega": DBL_MAX}, 2.0, 1e-3, "math domain error"),
}

RUN = """
import json, sys
from fmpy import simulate_fmu
start_values, stop, step = json.loads(sys.argv[2])
messages = []
def logger(component, instance, status, category, message):
    if status >= 2:
        messages.append(message.decode())
try:
    result = simulate_fmu(sys.argv[1], start_values=start_values, stop_time=stop, output_interval=step,
                          timeout=30, logger=logger)
    outcome = {"rows": len(result), "last": float(result["time"][-1])}
except Exception as error:
    outcome = {"raised": str(error)}
outcome["messages"] = messages
print(json.dumps(outcome))
"""


def _simulate(path, start_values, stop, step) -> dict:
    """fmpy's simulate_fmu on ``path`` in a process of its own (its loop is what is tested: a timeout ends it)."""
    run = subprocess.run([sys.executable, "-c", RUN, str(path), json.dumps([start_values, stop, step])],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]
    return json.loads(run.stdout.splitlines()[-1])


@pytest.mark.parametrize("name", SCENARIOS)
def test_simulate_fmu_ends_where_the_native_twin_ends_when_the_model_leaves_its_range(built, name):
    start_values, stop, step, message = SCENARIOS[name]
    native = _simulate(built / "fmus" / "native" / f"{name}.fmu", start_values, stop, step)
    pythonfmu = _simulate(built / "fmus" / f"{name}.fmu", start_values, stop, step)
    # the scenario does what it says on the native FMU: the run ends early, on the model's message
    assert native["messages"] and native["messages"][-1].startswith(message), native
    if "raised" in native:
        assert native["raised"] == "fmi2DoStep failed with status 3 (error)."
    else:
        assert native["last"] < stop - step / 2 and native["rows"] < 1000, native
    # and the pythonfmu edition ends the same way: same rows, same time, the same one message
    assert pythonfmu == native


class _Fmu:
    """An FMU of either FMI 2.0 edition driven call by call, with its log."""

    count = 0

    def __init__(self, path, name):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        from ehsfmu.cosim.instances import log_for, shared_callbacks

        description = read_model_description(str(path))
        self.refs = {v.name: v.valueReference for v in description.modelVariables}
        _Fmu.count += 1
        instance = f"range{_Fmu.count}"
        self.log = log_for(instance)
        self.fmu = FMU2Slave(guid=description.guid, unzipDirectory=extract(str(path)), modelIdentifier=name,
                             instanceName=instance)
        self.fmu.instantiate(loggingOn=False, callbacks=shared_callbacks())
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def call(self, method, *args):
        """(status, messages of status Discard and worse) of one call."""
        from fmpy.fmi1 import FMICallException

        self.log.clear()
        try:
            getattr(self.fmu, method)(*args)
            status = OK
        except FMICallException as error:
            status = error.status
        return status, [message for level, _, message in self.log if level >= DISCARD]

    def terminated(self) -> bool:
        from fmpy.fmi2 import fmi2Terminated

        return bool(self.fmu.getBooleanStatus(fmi2Terminated))

    def last_successful_time(self) -> float:
        from fmpy.fmi2 import fmi2LastSuccessfulTime

        return self.fmu.getRealStatus(fmi2LastSuccessfulTime)

    def close(self):
        self.fmu.terminate()
        self.fmu.fmi2FreeInstance(self.fmu.component)


def _discard_and_retries(path) -> list:
    """What a host that retries meets: the statuses, messages and requests to end, in order."""
    fmu = _Fmu(path, "EHSPlant")
    record = []

    def step(label, t, h):
        status, messages = fmu.call("doStep", t, h)
        record.append((label, status, messages, fmu.terminated(), fmu.last_successful_time()))
        return status

    at_rest = fmu.fmu.getFMUstate()
    fmu.fmu.setReal([fmu.refs["Vin"]], [1e6])
    k, before = 0, None
    while True:
        if before is not None:
            fmu.fmu.freeFMUstate(before)
        before = fmu.fmu.getFMUstate()  # the state at the start of the step that fails
        if step(f"step {k}", k * 1e-4, 1e-4) != OK:
            break
        k += 1
        assert k < 100
    t = k * 1e-4
    step("the same step again", t, 1e-4)
    step("a longer step from a start within the FMU's tolerance", t + 1e-12, 2e-4)
    fmu.fmu.setFMUstate(before)  # the state the failing step started from: the same step again
    record.append(("after setFMUstate", fmu.terminated()))
    step("the same step from the restored state", t, 1e-4)
    step("a shorter step", t, 1e-7)
    fmu.fmu.setFMUstate(at_rest)  # an earlier state: computed
    step("from the state at rest", 0.0, 1e-4)
    fmu.fmu.setReal([fmu.refs["Vin"]], [0.0])
    step("other inputs", 1e-4, 1e-4)
    for state in (at_rest, before):
        fmu.fmu.freeFMUstate(state)
    fmu.close()
    return record


def test_a_retried_discard_is_refused_and_asks_to_end_in_both_editions(built):
    pythonfmu = _discard_and_retries(built / "fmus" / "EHSPlant.fmu")
    native = _discard_and_retries(built / "fmus" / "native" / "EHSPlant.fmu")
    assert pythonfmu == native
    steps = {row[0]: row for row in pythonfmu}
    failed = next(row for row in pythonfmu if row[0].startswith("step ") and row[1] != OK)
    k = int(failed[0].split()[1])
    t = k * 1e-4
    assert failed[1:] == (DISCARD, failed[2], True, pytest.approx(t, abs=1e-15))
    assert failed[2][0].startswith("ChamberVolumeError: chamber volume vanished")
    assert steps["the same step again"][1:4] == (
        ERROR, [f"doStep from t = {t!r} s by 0.0001 s repeats a discarded step from the same state: the model "
                "cannot continue from here (a shorter step, other inputs or an earlier FMU state may)"], True)
    assert steps["a longer step from a start within the FMU's tolerance"][1] == ERROR
    assert steps["after setFMUstate"] == ("after setFMUstate", False)
    assert steps["the same step from the restored state"][1] == ERROR
    assert steps["a shorter step"][1] in (OK, DISCARD)
    assert steps["from the state at rest"][1:4] == (OK, [], False)
    assert steps["other inputs"][1] == OK

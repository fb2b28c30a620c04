"""The ctypes mirrors of control.h and sampled_control.h and the comparison helpers shared by the tier-1
tests of HOSMC.

Used by tests/test_native_control.py (the paper's law), tests/test_robust_native.py (the
disturbance-rejecting variants) and tests/test_native_sampled.py (the sampled-data design).
"""
from __future__ import annotations

import ctypes
import math
import struct

from hypothesis import strategies as st

from ehsfmu.fmi.native_edition import ctypes_structure
from ehsfmu.models.interfaces import INTERFACES, failure_message
from ehsfmu.models.parameters import ActuatorParameters, ControllerParameters

D = ctypes.c_double
D3, D4 = D * 3, D * 4
P_D = ctypes.POINTER(D)
SIZE = ctypes.c_size_t
MESSAGE_SIZE = 1024
STATUS = ctypes.c_int
Actuator = ctypes_structure(ActuatorParameters)
Controller = ctypes_structure(ControllerParameters)
P_A, P_C = ctypes.POINTER(Actuator), ctypes.POINTER(Controller)


class HOSMCState(ctypes.Structure):
    """The C struct HOSMC of control.h (the fields after ``measurement`` belong to the disturbance-rejecting
    variants)."""
    _fields_ = [("estimate", D3), ("gains", D3), ("v_in", D), ("s", D), ("u_applied", D), ("last_step", D),
                ("measurement", D), ("disturbance", D), ("sigma", D), ("model", D3), ("reference", D4), ("error", D),
                ("surface", D3), ("eso_gains", D4), ("limited", ctypes.c_int), ("pending", ctypes.c_int)]


class SampledHOSMCState(ctypes.Structure):
    """The C struct SampledHOSMC of sampled_control.h."""
    _fields_ = [("estimate", D3), ("gains", D3), ("v_in", D), ("s", D), ("u_applied", D), ("measurement", D),
                ("samples", ctypes.c_longlong), ("step", D), ("history", D3), ("derivatives_seen", ctypes.c_int),
                ("deviation", D3), ("sums", D * 2), ("feedback", D), ("previous_feedback", D),
                ("limited", ctypes.c_int), ("estimator", D3), ("filtered", D3),
                ("rates", D * (ControllerParameters.__dataclass_fields__["measurement_delay"].metadata["high"] + 1)),
                ("force_estimate", D)]


HOSMCControllerSignals = type("HOSMCControllerSignals", (ctypes.Structure,), {
    "_fields_": [(name, D) for name, *_ in INTERFACES["HOSMCController"].signals]})


class HOSMCControllerInstance(ctypes.Structure):
    """The C struct HOSMCControllerInstance of control.h."""
    _fields_ = [("io", HOSMCControllerSignals), ("params", Controller), ("controller", HOSMCState),
                ("sampled", SampledHOSMCState)]


#: The FMU part of control.c.
FMU_PROTOTYPES = {
    "HOSMCController_initialize": (STATUS, [ctypes.POINTER(HOSMCControllerInstance), D, ctypes.c_char_p, SIZE]),
    "HOSMCController_step": (STATUS, [ctypes.POINTER(HOSMCControllerInstance), D, D, ctypes.c_char_p, SIZE]),
}


def bind(lib, prototypes: dict):
    """Set restype and argtypes of ``lib``'s functions: ``{name: (restype, argtypes)}``; returns ``lib``."""
    for name, (restype, argtypes) in prototypes.items():
        function = getattr(lib, name)
        function.restype, function.argtypes = restype, argtypes
    return lib


def bits(value: float):
    """The bit pattern of a double, all NaNs alike: what 'bit-identical' compares."""
    return "nan" if math.isnan(value) else struct.pack("<d", value)


def assert_identical(native, python):
    native, python = tuple(native), tuple(python)
    assert len(native) == len(python)
    assert [bits(v) for v in native] == [bits(float(v)) for v in python], (native, python)


def python_call(function, *args):
    """(status, result or message) of a Python model call, as the C functions report it."""
    try:
        return 0, function(*args)
    except ArithmeticError as error:
        return 1, failure_message(error)


def message_buffer():
    return ctypes.create_string_buffer(MESSAGE_SIZE)


def around(default: float, low: float = 0.7, high: float = 1.4):
    return st.floats(default * low, default * high)


defaults = ActuatorParameters()
actuators = st.one_of(st.just(defaults), st.builds(
    ActuatorParameters, beta_e=around(defaults.beta_e), K=around(defaults.K), A1=around(defaults.A1),
    A2=around(defaults.A2), V01=around(defaults.V01), V02=around(defaults.V02), m=around(defaults.m),
    c=st.floats(0.0, 1000.0), ks=around(defaults.ks)))


def resolved_controller(**fields) -> ControllerParameters:
    """ControllerParameters of drawn ``fields``, with max_step lowered to eps and eso_pole to 1/max_step where
    they are not: the cross checks of ControllerParameters.__post_init__, which the strategies draw inside."""
    fields["max_step"] = min(fields["max_step"], fields["eps"])
    if fields.get("disturbance_rejection") == 2:
        fields["eso_pole"] = min(fields["eso_pole"], 1.0 / fields["max_step"])
    return ControllerParameters(**fields)

"""Tier 1: the C disturbance model against its Python twin (bit-identical: same libm cos)."""
from __future__ import annotations

import ctypes

from hypothesis import given, settings
from hypothesis import strategies as st

from ehsfmu.fmi.native_edition import to_ctypes
from ehsfmu.models.disturbance import disturbance_signal
from ehsfmu.models.parameters import DisturbanceParameters
from sizes import examples

finite = st.floats(-1e4, 1e4, allow_nan=False)


@settings(max_examples=examples(200), deadline=None)
@given(t=st.floats(0.0, 1e4), d1=finite, d2=finite, omega=st.floats(0.0, 1e3))
def test_disturbance_signal_is_bit_identical(native_models, t, d1, d2, omega):
    p = DisturbanceParameters(d1_amplitude=d1, d2_amplitude=d2, omega=omega)
    out = (ctypes.c_double * 2)()
    native_models.disturbance_signal(ctypes.c_double(t), ctypes.byref(to_ctypes(p)), out)
    assert tuple(out) == disturbance_signal(t, p)

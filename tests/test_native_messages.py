"""Tier 1: the messages' number formats of model.c against Python's (repr and the 'g' format)."""
from __future__ import annotations

import ctypes
import math
import struct

from hypothesis import example, given, settings
from hypothesis import strategies as st
from sizes import examples


def _c_repr(lib, value: float) -> str:
    buffer = ctypes.create_string_buffer(32)
    lib.repr_double.restype = ctypes.c_char_p
    lib.repr_double.argtypes = [ctypes.c_double, ctypes.c_char_p]
    return lib.repr_double(value, buffer).decode()


@settings(max_examples=examples(3000), deadline=None)
@given(value=st.floats(allow_nan=True, allow_infinity=True) | st.integers(-1074, 1023).map(lambda e: 2.0 ** e)
       | st.integers(0, 2 ** 64 - 1).map(lambda bits: struct.unpack("<d", struct.pack("<Q", bits))[0]))
@example(value=2.0 ** -24)  # printf's round-half-even gives digits that do not read back: Python's neighbour
@example(value=5e-324)
@example(value=1e16)
@example(value=0.1)
@example(value=-0.0)
def test_repr_double_is_pythons_repr(native_models, value):
    expected = "nan" if math.isnan(value) else repr(value)
    assert _c_repr(native_models, value) == expected


@settings(max_examples=examples(500), deadline=None)
@given(value=st.floats(allow_nan=False), digits=st.sampled_from([3, 6]))
def test_format_g_is_pythons_g(native_models, value, digits):
    native_models.format_g.restype = ctypes.c_char_p
    native_models.format_g.argtypes = [ctypes.c_double, ctypes.c_int, ctypes.c_char_p]
    buffer = ctypes.create_string_buffer(32)
    assert native_models.format_g(value, digits, buffer).decode() == format(value, f".{digits}g")

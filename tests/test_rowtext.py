"""Tier 1 and 3: the compiled CSV text of rows (``cosim/rowtext.c``) against Python's ``"%.17g"``, byte for byte."""
from __future__ import annotations

import math
import os
import shutil
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ehsfmu.cosim import stepper
from ehsfmu.cosim.results import CsvSink, RowText, _powers_of_ten
from sizes import examples


@pytest.fixture(scope="module")
def compiled() -> RowText:
    # where a compiler exists and rowtext.c does not compile, RowText.create raises (an error here)
    text = RowText.create()
    if text.lib is None:
        assert stepper.find_compiler() is None or os.environ.get("EHSFMU_PYTHON_LOOP") is not None
        pytest.skip("no C compiler (cc, gcc or $CC): the CSV text is Python's own")
    return text


def _python_text(rows: np.ndarray) -> bytes:
    """Python's %-formatting of every value with %.17g, negative zero written as 0 (``value + 0.0`` is +0.0)."""
    return "".join(",".join("%.17g" % (value + 0.0) for value in row) + "\n" for row in rows.tolist()).encode()


def _as_rows(values, width=5) -> np.ndarray:
    values = list(values) + [0.0] * (-len(values) % width)
    return np.array(values, dtype=np.float64).reshape(-1, width)


EDGES = [0.0, -0.0, math.inf, -math.inf, math.nan, 5e-324, -5e-324, 2.2250738585072014e-308,
         2.225073858507201e-308, 1.7976931348623157e308, 0.5, 0.1, 1200.0, 1e16, 1e17, 9.999999999999999e16,
         1e-4, 1e-5, 123456789012345678.0, 2.0 ** -24, 1.0 / 3.0, 0.30000000000000004, 1e22, 1e23]


def test_edges_powers_of_two_and_of_ten(compiled):
    values = EDGES + [2.0 ** k for k in range(-1074, 1024)] + [-(2.0 ** k) for k in range(-1074, 1024, 7)]
    values += [float(f"1e{k}") for k in range(-323, 309)] + [float(f"5e{k}") for k in range(-323, 308)]
    rows = _as_rows(values)
    assert bytes(compiled.format(rows)) == _python_text(rows)


def test_exact_decimal_ties_fall_back_to_the_exact_rounding(compiled):
    # values whose 18th significant digit is an exact 5: the rounding is to even, as printf and Python do
    ties = [1.0 + 2.0 ** -k for k in range(50, 53)] + [float(2 ** 60 + 2 ** 8), 0.5 ** 60, 2.0 ** 60 + 1024.0]
    rows = _as_rows(ties)
    assert bytes(compiled.format(rows)) == _python_text(rows)


@settings(max_examples=examples(300), deadline=None)
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True), min_size=1, max_size=60))
def test_drawn_doubles(compiled, values):
    rows = _as_rows(values, width=3)
    assert bytes(compiled.format(rows)) == _python_text(rows)


@settings(max_examples=examples(200), deadline=None)
@given(st.lists(st.integers(min_value=0, max_value=2 ** 64 - 1), min_size=1, max_size=60))
def test_drawn_bit_patterns(compiled, patterns):
    values = [struct.unpack("<d", struct.pack("<Q", bits))[0] for bits in patterns]
    rows = _as_rows(values, width=4)
    assert bytes(compiled.format(rows)) == _python_text(rows)


def test_a_million_random_doubles_over_every_exponent(compiled):
    generator = np.random.default_rng(23)
    bits = generator.integers(0, 2 ** 63, 200_000, dtype=np.uint64) | (
        generator.integers(0, 2, 200_000, dtype=np.uint64) << np.uint64(63))
    values = np.concatenate([bits.view(np.float64), generator.standard_normal(100_000) * 1200.0])
    rows = values.reshape(-1, 10)
    assert bytes(compiled.format(rows)) == _python_text(rows)


def test_the_table_of_powers_of_ten_is_exact_to_its_128_bits():
    highs, lows, shifts = _powers_of_ten(-30, 30)
    for k, high, low, shift in zip(range(-30, 31), highs, lows, shifts):
        mantissa = (high << 64) | low
        assert 2 ** 127 <= mantissa < 2 ** 128
        # mantissa 2^shift <= 10^k < (mantissa + 1) 2^shift, in exact rationals
        if shift >= 0:
            assert mantissa << shift <= 10 ** k < (mantissa + 1) << shift
        else:
            scaled = 10 ** k * 2 ** -shift if k >= 0 else None
            if scaled is not None:
                assert mantissa <= scaled < mantissa + 1
            else:
                assert mantissa * 10 ** -k <= 2 ** -shift < (mantissa + 1) * 10 ** -k


@pytest.mark.parametrize("formatter", ["compiled", "python"])
def test_negative_zero_is_written_as_0(compiled, formatter):
    """A model output of -0.0 (the reference's d2F_ref at t = 0) is 0 in the file, as a reader expects."""
    text = (compiled if formatter == "compiled" else RowText(None)).format(_as_rows([-0.0, 1.0, -0.0, -1.0, 0.0]))
    assert bytes(text) == b"0,1,0,-1,0\n"


def test_the_python_fallback_writes_the_same_text():
    rows = _as_rows(EDGES + [1.5, -2.25e-300])
    assert RowText(None).format(rows) == _python_text(rows)


@pytest.mark.fmu
def test_a_real_run_streams_the_text_of_the_python_writer(native_ssp, tmp_path, compiled):
    from ehsfmu.cosim.master import CoSimulation

    with CoSimulation(native_ssp, "fig3") as cosim:
        cosim.stream(tmp_path / "run.csv", stop=0.5)
        result = cosim.run(stop=0.5)
    plain = result.view(np.float64).reshape(len(result), -1)
    header = (",".join(result.dtype.names) + "\n").encode()
    assert (tmp_path / "run.csv").read_bytes() == header + _python_text(plain)
    sink = CsvSink(tmp_path / "again.csv")
    sink.open(list(result.dtype.names))
    sink.consume(np.arange(len(plain)), plain)
    sink.close()
    assert (tmp_path / "again.csv").read_bytes() == (tmp_path / "run.csv").read_bytes()


# --- a compiler that fails is an error, no compiler at all is Python's text -------------------------

@pytest.fixture
def fresh_library(monkeypatch):
    """This process's compiled library and formatter forgotten, so the next use builds them again."""
    monkeypatch.setattr(stepper, "_LIBRARY", [])
    monkeypatch.setattr(RowText, "_shared", [])
    monkeypatch.delenv("EHSFMU_PYTHON_LOOP", raising=False)


@pytest.mark.skipif(stepper.find_compiler() is None, reason="no C compiler")
def test_rowtext_that_does_not_compile_is_an_error_with_the_compilers_message(fresh_library, monkeypatch,
                                                                            tmp_path):
    sources = []
    for source in stepper.SOURCES:
        copy = tmp_path / source.name
        shutil.copy(source, copy)
        sources.append(copy)
    broken = tmp_path / "rowtext.c"
    broken.write_text(broken.read_text() + "\n#error rowtext broken on purpose\n")
    monkeypatch.setattr(stepper, "SOURCES", tuple(sources))
    with pytest.raises(stepper.CompileError, match="rowtext broken on purpose") as raised:
        RowText.create()
    assert "did not compile" in str(raised.value) and str(broken) in str(raised.value)
    sink = CsvSink(tmp_path / "run.csv")
    with pytest.raises(stepper.CompileError, match="rowtext broken on purpose"):  # kept: no Python fallback
        sink.open(["time", "x"])
    sink._file.close()


def test_without_any_compiler_the_text_is_pythons(fresh_library, monkeypatch):
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setattr(stepper.shutil, "which", lambda name, *args, **kwargs: None)
    assert stepper.library() is None
    text = RowText.create()
    assert text.lib is None
    rows = _as_rows(EDGES)
    assert bytes(text.format(rows)) == _python_text(rows)


def test_a_cc_that_cannot_be_run_is_an_error(fresh_library, monkeypatch, tmp_path):
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    with pytest.raises(stepper.CompileError, match="no-such-cc.* cannot be run"):
        RowText.create()

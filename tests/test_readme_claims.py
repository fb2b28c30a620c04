"""The README's Results table, read from README.md and measured on the native packages, to the digits it prints.

Each claim names its row (by the start of its first cell) and its column, and a pattern that
takes the printed numbers out of the cell's text: rows may be added or moved around them, but a
claim whose wording or numbers change no longer matches, and its test says so. The runs are the
ones ``ehsfmu figures`` makes (:func:`ehsfmu.studies.figures.figure_jobs`: co-simulation at
h = 1e-4 s, Gauss-Seidel, 10 s; the continuous solve by CVODE at rtol = atol = 1e-8), on the
native FMI 2.0 packages (bit for bit the pythonfmu edition's, tests/test_native_fmus.py), and
each number is held to the interval of its printed digits: half a unit of the last one either
side (:func:`doc_numbers.printed_interval`), nothing wider. Metrics are those of
:func:`ehsfmu.studies.metrics.tracking_metrics`: e = F_ref - F, max |e| and the total variation
of Vin after 2 s, the first time after which |e| stays within 1 % of F_ref.

Only the rows of the paper's law (HOSMC) and of the reconstructed PIOBC are pinned here.
"""
from __future__ import annotations

import math
import re

import numpy as np
import pytest

from doc_numbers import is_printed_as, printed_interval, results_cell, results_table

pytestmark = pytest.mark.fmu

CONTINUOUS, COSIM = "continuous", "co-simulation"
#: The rows pinned, each by the start of its figure cell and of what the paper shows.
FIG3 = ("Figs. 3, 4:", "fast, precise tracking")
FIG6 = ("Fig. 6:", "the same on a faster reference")
FIG5 = ("Fig. 5", "smooth input")
FIG2 = ("Fig. 2", "HO estimates F better than PIO")
HOSMC_PIOBC = ("Figs. 3, 4, 6", "HOSMC converges sooner than PIOBC")
FIG7 = ("Fig. 7:", "smaller ε")
FIG8_9 = ("Figs. 8, 9:", "larger Γ")
ROWS = (FIG3, FIG6, FIG5, FIG2, HOSMC_PIOBC, FIG7, FIG8_9)


@pytest.fixture(scope="module")
def runs(native_ssp):
    """The figures' runs of the native packages, by name, measured once; ``runs[name]`` is (signals, metrics)."""
    from ehsfmu.studies.figures import GAMMA_SWEEP, figure_jobs
    from ehsfmu.studies.metrics import tracking_metrics

    assert GAMMA_SWEEP == (10.0, 100.0, 1000.0)
    jobs = figure_jobs(native_ssp, 1e-4, 10.0)
    cache = {}

    def run(name):
        if name not in cache:
            signals = jobs[name].run()
            assert "failure" not in signals, (name, signals.get("failure"))
            metrics = tracking_metrics(signals["time"], signals["r"], signals["F"], signals["Vin"])
            cache[name] = signals, metrics
        return cache[name]

    return run


def _estimation_error(signals) -> float:
    """max |F - F^| after 2 s (the observer's estimate of the force)."""
    steady = signals["time"] >= 2.0 - 1e-12
    return float(np.abs(signals["F"][steady] - signals["Fhat"][steady]).max())


def claim(row: str, column: str, pattern: str) -> dict[str, str]:
    """The numbers ``pattern`` takes out of the README's cell (its named groups), as printed."""
    cell = results_cell(row, column)
    match = re.search(pattern, cell)
    assert match is not None, f"README Results, row {row!r}, column {column!r}: {cell!r} no longer says {pattern!r}"
    return match.groupdict()


def assert_printed(value: float, text: str, what: str) -> None:
    low, high = printed_interval(text)
    assert low <= value < high, f"{what}: measured {value!r}, the README prints {text} ([{low!r}, {high!r}))"


def numbers(text: str) -> list[str]:
    return [part.strip() for part in text.split(",")]


# --- the table as the README has it -------------------------------------------------------------

def test_the_results_table_has_the_columns_and_rows_these_tests_read():
    header, rows = results_table()
    assert header[0] == "paper" and any(h.startswith(CONTINUOUS) for h in header)
    assert any(h.startswith(COSIM) and "h = 1e-4 s" in h for h in header)
    for starts in ROWS:
        named = [row for row in rows if row[0].startswith(starts[0]) and row[1].startswith(starts[1])]
        assert len(named) == 1, (starts, [row[:2] for row in rows])
    assert len(rows) >= len(ROWS)  # other rows may be there: they are not read


def test_a_row_added_beside_the_pinned_ones_changes_nothing(tmp_path):
    from doc_numbers import README

    text = README.read_text(encoding="utf-8")
    first = next(line for line in text.splitlines() if line.startswith("| Figs. 3, 4, 6 |"))
    added = "| Figs. 3, 4, 6 | the industrial PI baseline | 0.1 s | 1 N |"
    copy = tmp_path / "README.md"
    copy.write_text(text.replace(first, f"{added}\n{first}\n{added}"), encoding="utf-8")
    for starts in ROWS:
        for column in (CONTINUOUS, COSIM):
            assert results_cell(starts, column, copy) == results_cell(starts, column)


def test_printed_intervals_are_half_a_unit_of_the_last_digit():
    assert printed_interval("7.4e-5") == pytest.approx((7.35e-5, 7.45e-5), rel=1e-12)
    assert printed_interval("540.6") == pytest.approx((540.55, 540.65), rel=1e-12)
    assert printed_interval("450") == (449.5, 450.5)
    assert is_printed_as(3.3566, "3.36") and not is_printed_as(3.365, "3.36")
    with pytest.raises(ValueError):
        printed_interval("never")


# --- Figs. 3, 4 and 6: tracking ------------------------------------------------------------------

def test_fig3_continuous(runs):
    stated = claim(FIG3, CONTINUOUS, r"max \|e\| (?P<max>\S+) N; into ±1 % at (?P<into>\S+) s")
    _, metrics = runs("fig3 continuous")
    assert_printed(metrics.max_error, stated["max"], "fig3 continuous max |e|")
    assert_printed(metrics.time_into_1pct, stated["into"], "fig3 continuous time into ±1 %")


def test_fig3_cosimulation_with_and_without_sampling_compensation(runs):
    stated = claim(FIG3, COSIM, r"max \|e\| (?P<max>\S+) N \((?P<compensated>\S+) N with sampling "
                                         r"compensation\); into ±1 % at (?P<into>\S+) s")
    _, metrics = runs("fig3 co-simulation")
    assert_printed(metrics.max_error, stated["max"], "fig3 co-simulation max |e|")
    assert_printed(metrics.time_into_1pct, stated["into"], "fig3 co-simulation time into ±1 %")
    _, compensated = runs("fig3 co-simulation, compensated")
    assert_printed(compensated.max_error, stated["compensated"], "fig3 compensated max |e|")


def test_fig6_continuous_and_cosimulation(runs):
    continuous = claim(FIG6, CONTINUOUS, r"max \|e\| (?P<max>\S+) N")
    cosim = claim(FIG6, COSIM, r"max \|e\| (?P<max>\S+) N \(±1 % not reached at this h\)")
    assert_printed(runs("fig6 continuous")[1].max_error, continuous["max"], "fig6 continuous max |e|")
    _, metrics = runs("fig6 co-simulation")
    assert_printed(metrics.max_error, cosim["max"], "fig6 co-simulation max |e|")
    assert math.isnan(metrics.time_into_1pct), metrics.time_into_1pct  # never into ±1 % at h = 1e-4 s


# --- Fig. 5: the control input ---------------------------------------------------------------------

def test_fig5_smooth_input(runs):
    continuous = claim(FIG5, CONTINUOUS, r"peak \|Vin\| (?P<peak>\S+) V; TV of Vin (?P<tv>\S+) V")
    cosim = claim(FIG5, COSIM, r"peak (?P<peak>\S+) V; TV (?P<tv>\S+) V \(sign switching \(15\): (?P<sign>\S+) V\)")
    _, metrics = runs("fig3 continuous")
    assert_printed(metrics.peak_vin, continuous["peak"], "continuous peak |Vin|")
    assert_printed(metrics.total_variation_vin, continuous["tv"], "continuous TV of Vin")
    _, metrics = runs("fig3 co-simulation")
    assert_printed(metrics.peak_vin, cosim["peak"], "co-simulation peak |Vin|")
    assert_printed(metrics.total_variation_vin, cosim["tv"], "co-simulation TV of Vin")
    _, sign = runs("fig3 co-simulation, sign switching")
    assert_printed(sign.total_variation_vin, cosim["sign"], "sign switching TV of Vin")


# --- Fig. 2: HO against PIO -----------------------------------------------------------------------

def test_fig2_observers(runs):
    continuous = claim(FIG2, CONTINUOUS, r"both exact to (?P<bound>\S+) N")
    cosim = claim(FIG2, COSIM, r"max \|F − F̂\| (?P<ho>\S+) N \(HO\) against (?P<pio>\S+) N \(PIO\)")
    for name in ("fig3 continuous", "fig3 continuous, PIOBC"):  # "exact to": a bound, not a value
        assert _estimation_error(runs(name)[0]) <= float(continuous["bound"]), name
    assert_printed(_estimation_error(runs("fig3 co-simulation")[0]), cosim["ho"], "HO max |F - F^|")
    assert_printed(_estimation_error(runs("fig3 co-simulation, PIOBC")[0]), cosim["pio"], "PIO max |F - F^|")


# --- Figs. 3, 4, 6: HOSMC against the reconstructed PIOBC -----------------------------------------

def test_hosmc_against_piobc_continuous(runs):
    stated = claim(HOSMC_PIOBC, CONTINUOUS, r"(?P<piobc>\S+) s against (?P<hosmc>\S+) s, at (?P<ratio>\S+)× "
                                                r"the peak voltage")
    _, piobc = runs("fig3 continuous, PIOBC")
    _, hosmc = runs("fig3 continuous")
    assert_printed(piobc.time_into_1pct, stated["piobc"], "continuous PIOBC time into ±1 %")
    assert_printed(hosmc.time_into_1pct, stated["hosmc"], "continuous HOSMC time into ±1 %")
    assert_printed(piobc.peak_vin / hosmc.peak_vin, stated["ratio"], "peak voltage PIOBC / HOSMC")


def test_hosmc_against_piobc_cosimulation(runs):
    stated = claim(HOSMC_PIOBC, COSIM, r"yes at equal peak voltage: ±1 % at (?P<hosmc>\S+) s against never "
                                           r"\(PIOBC (?P<piobc_max>\S+) N\)")
    _, hosmc = runs("fig3 co-simulation")
    _, piobc = runs("fig3 co-simulation, PIOBC")
    assert_printed(hosmc.time_into_1pct, stated["hosmc"], "co-simulation HOSMC time into ±1 %")
    assert math.isnan(piobc.time_into_1pct), piobc.time_into_1pct  # "never"
    assert_printed(piobc.max_error, stated["piobc_max"], "co-simulation PIOBC max |e|")
    # "equal peak voltage": the README prints voltages to 3 digits, "equal" to none; both are 25 V to 2
    assert f"{hosmc.peak_vin:.2g}" == f"{piobc.peak_vin:.2g}", (hosmc.peak_vin, piobc.peak_vin)


# --- Figs. 7-9: the uncertain system ---------------------------------------------------------------

def test_fig7_smaller_eps_smaller_estimation_error(runs):
    stated = claim(FIG7, CONTINUOUS, r"(?P<first>\S+) … (?P<last>\S+) N for ε = (?P<eps_first>\S+) … "
                                          r"(?P<eps_last>\S+) s")
    assert (float(stated["eps_first"]), float(stated["eps_last"])) == (0.05, 0.005)
    sweep = ["uncertain continuous, ε = 0.05", "uncertain continuous, ε = 0.02", "uncertain continuous",
             "uncertain continuous, ε = 0.005"]  # the package's ε is 0.01
    errors = [_estimation_error(runs(name)[0]) for name in sweep]
    assert_printed(errors[0], stated["first"], "estimation error at ε = 0.05")
    assert_printed(errors[-1], stated["last"], "estimation error at ε = 0.005")
    assert all(a > b for a, b in zip(errors, errors[1:])), errors  # smaller ε, smaller error: every step


def test_figs8_9_larger_gamma_faster_convergence(runs):
    continuous = claim(FIG8_9, CONTINUOUS, r"into ±1 % at (?P<into>[\d., ]+) s for Γ = (?P<gammas>[\d, ]+) /s; "
                                                  r"max \|e\| (?P<max>\S+) N at Γ = 1000")
    cosim = claim(FIG8_9, COSIM, r"max \|e\| (?P<max>[\d., ]+) N for Γ = (?P<gammas>[\d, ]+) /s: only "
                                        r"Γ = 1000 tracks at this h")
    assert numbers(continuous["gammas"]) == numbers(cosim["gammas"]) == ["10", "100", "1000"]
    names = {"10": ", Γ = 10", "100": ", Γ = 100", "1000": ""}  # the package's Γ is 1000
    into = numbers(continuous["into"])
    for gamma, text in zip(numbers(continuous["gammas"]), into):
        _, metrics = runs(f"uncertain continuous{names[gamma]}")
        assert_printed(metrics.time_into_1pct, text, f"continuous time into ±1 % at Γ = {gamma}")
    assert_printed(runs("uncertain continuous")[1].max_error, continuous["max"], "continuous max |e| at Γ = 1000")
    maxima = numbers(cosim["max"])
    assert len(maxima) == len(into) == 3
    for gamma, text in zip(numbers(cosim["gammas"]), maxima):
        _, metrics = runs(f"uncertain co-simulation{names[gamma]}")
        assert_printed(metrics.max_error, text, f"co-simulation max |e| at Γ = {gamma}")

"""``ehsfmu convergence``: its table of the error against the step, and the observed order, against the docs.

README: "the error grows with h (first order, from the zero-order hold)"; docs/sampled-data-accuracy.md
prints the table ``ehsfmu convergence SSP --scenario fig3`` writes (5 s, h = 1e-3 ... 2.5e-5 s).
The paper's Γ = 1000 /s rows of that table are read from the page and compared with the command's
own table as printed: the same digits of max |e|, RMS e and the observed order, the same status.
"""
from __future__ import annotations

import math
import re
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.fmu

DOCS = Path(__file__).resolve().parents[1] / "docs" / "sampled-data-accuracy.md"


def _rows(markdown: str, gamma: str) -> list[list[str]]:
    """The cells of the table rows of ``gamma`` in the first table of ``markdown``."""
    table = re.search(r"^\| Γ \[1/s\] \| h \[s\] .*?\n((?:\|.*\n?)+)", markdown, flags=re.M).group(1)
    rows = [[cell.strip() for cell in line.strip().strip("|").split("|")] for line in table.splitlines()[1:]]
    return [row for row in rows if row[0] == gamma]


@pytest.fixture(scope="module")
def measured(native_ssp, tmp_path_factory):
    outdir = tmp_path_factory.mktemp("convergence")
    run = subprocess.run([sys.executable, "-m", "ehsfmu.cli", "convergence", str(native_ssp), "--scenario", "fig3",
                          "--gammas", "1000", "--stop", "5", "--outdir", str(outdir)],
                         capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, run.stderr
    return _rows((outdir / "convergence_fig3.md").read_text(), "1000")


def test_the_table_is_the_docs_table_for_the_papers_gamma(measured):
    documented = _rows(DOCS.read_text(encoding="utf-8"), "1000")
    assert [row[1] for row in measured] == [row[1] for row in documented] == [
        "0.001", "0.0005", "0.00025", "0.0001", "5e-05", "2.5e-05", "continuous"]
    for ours, theirs in zip(measured, documented):
        # h, max |e|, RMS e, observed order as printed; the status by its word (a failure's message ends
        # in the force at which the diverging loop stopped, digits the page does not claim)
        assert ours[1:5] == theirs[1:5], (ours, theirs)
        assert ours[5].split(":")[0] == theirs[5].split(":")[0], (ours, theirs)


def test_the_observed_order_is_the_ratio_of_the_printed_errors_and_tends_to_one(measured):
    """order = log(E1/E2)/log(h1/h2) between successive steps that both ran; first order as h -> 0."""
    steps = [row for row in measured if row[1] != "continuous"]
    orders = []
    for previous, row in zip(steps, steps[1:]):
        if row[4] == "":
            continue
        e1, e2, h1, h2 = float(previous[2]), float(row[2]), float(previous[1]), float(row[1])
        recomputed = math.log(e1 / e2) / math.log(h1 / h2)
        # the order is printed to 2 decimals (+-0.005) and max |e| to 4 digits (each within 5e-4 of itself): the
        # order recomputed from the printed errors may differ by 0.005 + 2 x 5e-4 / ln 2 from the printed one
        assert abs(recomputed - float(row[4])) <= 0.005 + 1.5e-3, (row, recomputed)
        orders.append(float(row[4]))
    assert len(orders) >= 3
    # "first order": at the two finest steps the zero-order hold's error halves with h, to 5 % in the order
    assert abs(orders[-1] - 1.0) <= 0.05 and abs(orders[-2] - 1.0) <= 0.05, orders
    # and the error shrinks at every finer step that ran, to the continuous limit
    errors = [float(row[2]) for row in measured if row[2] != "nan"]
    assert all(a > b for a, b in zip(errors, errors[1:])), errors

"""The size of the suite's slowest tests: reduced by default, full with ``EHSFMU_TEST_SIZE=full``.

The default run (the README's test command, CI) checks every claim at a reduced size: shorter
fuzz runs, shorter runs of the pythonfmu packages, fewer drawn examples in the property tests
that compare the C twins with the Python models. ``EHSFMU_TEST_SIZE=full python -m pytest``
runs the same tests at the sizes they had before the reduction (docs/performance.md#the-suite).
"""
from __future__ import annotations

import os

_SIZE = os.environ.get("EHSFMU_TEST_SIZE", "reduced")
if _SIZE not in ("reduced", "full"):
    raise RuntimeError(f"EHSFMU_TEST_SIZE = {_SIZE!r}: allowed 'reduced' or 'full'")
#: Whether the full sizes are asked for.
FULL = _SIZE == "full"


def sized(reduced, full):
    """``full`` in a full-size run, else ``reduced``."""
    return full if FULL else reduced


def examples(full: int) -> int:
    """Hypothesis examples of a property test: ``full``, or a third of it (at least 15) by default."""
    return full if FULL else max(15, full // 3)

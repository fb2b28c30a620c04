"""Build every FMU of fmus/ into fmus/*.fmu and every SSP of ssp/ into ssp/*.ssp.

Usage: ``python build_fmu.py [--fmus-only] [--without-status-layer]``. Built files are not committed.
"""
from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT / "src"))

from ehsfmu.build import build_all  # noqa: E402

if __name__ == "__main__":
    options = sys.argv[1:]
    for path in build_all(ROOT, fmus_only="--fmus-only" in options,
                          status_layer="--without-status-layer" not in options):
        print(path.relative_to(ROOT))

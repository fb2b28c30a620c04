"""What building the native FMUs for three platforms costs, against the one-platform build it replaces.

Runs, interleaved and ``--rounds`` times, the native part of the main job (both native
editions, 14 FMUs) as the starting commit built it (``/work/base``, or ``--base``: one
platform, every FMU compiled from all its C files) and as this checkout builds it, for the
host platform only and for the three platforms (each C file compiled once per platform, in
parallel). Prints the wall times of
each round, their medians, the time added and the ratio, and the FMUs' sizes.

    python benchmarks/bench_build.py [--base /work/base] [--rounds 3]
"""
from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

OLD = """
import sys, time
from pathlib import Path
from ehsfmu.fmi.native_edition import build_native_edition
out = Path(sys.argv[1])
start = time.perf_counter()
build_native_edition(out / "native", 2)
build_native_edition(out / "fmi3", 3)
print(time.perf_counter() - start)
"""

NEW = """
import sys, time
from pathlib import Path
from ehsfmu.fmi.native_edition import build_native_editions
from ehsfmu.fmi.toolchains import HOST, TOOLCHAINS
out = Path(sys.argv[1])
start = time.perf_counter()
build_native_editions({2: out / "native", 3: out / "fmi3"}, toolchains=TOOLCHAINS if sys.argv[2] == "all" else (HOST,))
print(time.perf_counter() - start)
"""


def _time(python: Path, script: str, out: Path, *arguments: str) -> float:
    run = subprocess.run([str(python), "-c", script, str(out), *arguments], capture_output=True, text=True,
                         check=True)
    return float(run.stdout.split()[-1])


def _size(folder: Path) -> int:
    return sum(p.stat().st_size for p in folder.rglob("*.fmu"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", type=Path, default=Path("/work/base"))
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    old_python, new_python = args.base / ".venv" / "bin" / "python", ROOT / ".venv" / "bin" / "python"
    if not new_python.exists():
        new_python = Path(sys.executable)
    old_times, host_times, new_times = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for index in range(args.rounds):
            old_out, new_out = Path(tmp) / f"old{index}", Path(tmp) / f"new{index}"
            old_times.append(_time(old_python, OLD, old_out))
            host_times.append(_time(new_python, NEW, Path(tmp) / f"host{index}", "host"))
            new_times.append(_time(new_python, NEW, new_out, "all"))
            print(f"round {index + 1}: before (one platform) {old_times[-1]:.1f} s, now one platform "
                  f"{host_times[-1]:.1f} s, now three platforms {new_times[-1]:.1f} s", flush=True)
        old, host, new = (statistics.median(t) for t in (old_times, host_times, new_times))
        print(f"median: before {old:.1f} s; now one platform {host:.1f} s, three platforms {new:.1f} s")
        print(f"the two extra platforms add {new - host:+.1f} s to this build ({new / host:.2f} x); against the "
              f"build before, three platforms take {new - old:+.1f} s ({new / old:.2f} x)")
        for edition in ("native", "fmi3"):
            before, after = _size(Path(tmp) / "old0" / edition), _size(Path(tmp) / "new0" / edition)
            print(f"{edition}: 7 FMUs {before / 1e3:.0f} kB before, {after / 1e3:.0f} kB after "
                  f"({after / before:.2f} x)")


if __name__ == "__main__":
    main()

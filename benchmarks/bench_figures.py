"""``ehsfmu figures``: its run phase and its drawing, old drawing code against new, in one run.

``python benchmarks/bench_figures.py [--old REV] [--repeats 3] [--workers 2] [--whole ROUNDS]
[--step 1e-4] [--stop 10]`` from the project folder, after ``python build_fmu.py``.

The old drawing code is ``src/ehsfmu/studies/figures.py`` at the commit ``--old`` (by default
``7e45cdc``, the last one with ``tight_layout``), loaded beside the new one; both draw the same
runs. Prints:

- the run phase: the 36 runs of :func:`ehsfmu.studies.figures.figure_jobs` on the workers (once:
  it is the same code for both);
- the drawing, serial: each figure's time (wall and CPU), old and new, every figure drawn in
  order in a freshly forked process as a worker draws them (matplotlib's caches of text and
  glyphs start empty, as in the command), best of ``--repeats``, interleaved old, new, old, ...;
- the drawing on ``--workers`` forked processes (``draw_figures``, as the command does), best of
  ``--repeats``, interleaved;
- ``--whole ROUNDS``: the whole ``ehsfmu figures`` command (a new interpreter: imports, runs,
  drawing, ``metrics.md``), old and new alternating ROUNDS times, the wall times and whether the
  two ``metrics.md`` are the same bytes.

Ratios are new/old of the best times of this one run (the machine is shared: read the ratios).
"""
from __future__ import annotations

import argparse
import importlib.util
import os
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT / "src") not in sys.path:
    sys.path.insert(0, str(ROOT / "src"))

from ehsfmu.studies import figures as new_figures  # noqa: E402

NATIVE_SSP = ROOT / "ssp" / "native" / "EHSForceControl.ssp"
OLD_COMMIT = "7e45cdc"
MODULE = "src/ehsfmu/studies/figures.py"


def old_source(rev: str) -> str:
    return subprocess.run(["git", "show", f"{rev}:{MODULE}"], cwd=ROOT, check=True, capture_output=True,
                          text=True).stdout


def load_old(rev: str, folder: Path):
    """``figures.py`` at ``rev`` as the module ``ehsfmu.studies._figures_old`` (its relative imports work)."""
    path = folder / "_figures_old.py"
    path.write_text(old_source(rev))
    spec = importlib.util.spec_from_file_location("ehsfmu.studies._figures_old", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


class _State:
    """What the forked drawing processes inherit: the runs and the two modules."""

    runs: dict = {}
    modules: dict = {}
    step = stop = 0.0


def _drawing(label: str, outdir: Path):
    module = _State.modules[label]
    outdir.mkdir(parents=True, exist_ok=True)
    return module._Drawing(_State.runs, outdir, _State.step, _State.stop, module.BASELINES)


def _draw_in_order(label: str, outdir: str) -> dict[str, tuple[float, float]]:
    """Every figure of ``label``'s module in order, in this (fresh) process: (wall, CPU) each."""
    module, drawing = _State.modules[label], _drawing(label, Path(outdir))
    times = {}
    for name in module.FIGURES:
        wall, cpu = time.perf_counter(), time.process_time()
        getattr(module, name)(drawing)
        times[name] = (time.perf_counter() - wall, time.process_time() - cpu)
    return times


def serial(repeats: int, tmp: Path) -> dict[str, dict[str, tuple[float, float]]]:
    best: dict[str, dict] = {"old": {}, "new": {}}
    for index in range(repeats):
        for label in ("old", "new"):
            with ProcessPoolExecutor(1, mp_context=get_context("fork")) as pool:
                times = pool.submit(_draw_in_order, label, str(tmp / f"serial_{label}{index}")).result()
            for name, (wall, cpu) in times.items():
                previous = best[label].get(name, (float("inf"), float("inf")))
                best[label][name] = (min(previous[0], wall), min(previous[1], cpu))
    return best


def on_workers(repeats: int, workers: int, tmp: Path) -> dict[str, float]:
    best = {"old": float("inf"), "new": float("inf")}
    for index in range(repeats):
        for label in ("old", "new"):
            drawing = _drawing(label, tmp / f"workers_{label}{index}")
            start = time.perf_counter()
            _State.modules[label].draw_figures(drawing, workers)
            best[label] = min(best[label], time.perf_counter() - start)
    return best


_WHOLE = """
import importlib.util, sys
sys.path.insert(0, {src!r})
if {old!r}:
    spec = importlib.util.spec_from_file_location("ehsfmu.studies.figures", {old!r})
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    import ehsfmu.studies
    spec.loader.exec_module(module)
from ehsfmu.cli import main
sys.exit(main(sys.argv[1:]))
"""


def whole(rounds: int, old_path: Path, args, tmp: Path) -> None:
    """The whole command, old and new alternating: wall times and the metrics tables compared."""
    times = {"old": [], "new": []}
    for index in range(rounds):
        for label in ("old", "new"):
            code = _WHOLE.format(src=str(ROOT / "src"), old=str(old_path) if label == "old" else "")
            outdir = tmp / f"whole_{label}{index}"
            start = time.perf_counter()
            subprocess.run([sys.executable, "-c", code, "figures", "--ssp", str(args.ssp), "--outdir", str(outdir),
                            "--step", str(args.step), "--stop", str(args.stop), "--workers", str(args.workers)],
                           check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            times[label].append(time.perf_counter() - start)
            print(f"  ehsfmu figures {label}, round {index + 1}: {times[label][-1]:.2f} s wall", flush=True)
    best = {label: min(t) for label, t in times.items()}
    same = all((tmp / f"whole_old{i}" / "metrics.md").read_bytes() == (tmp / f"whole_new{i}" / "metrics.md").read_bytes()
               for i in range(rounds))
    print(f"ehsfmu figures (wall), best of {rounds}: old {best['old']:.2f} s, new {best['new']:.2f} s, "
          f"new/old {best['new'] / best['old']:.2f}; metrics.md the same bytes: {same}")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ssp", type=Path, default=NATIVE_SSP)
    parser.add_argument("--old", default=OLD_COMMIT, help="the commit of the old figures.py")
    parser.add_argument("--step", type=float, default=1e-4)
    parser.add_argument("--stop", type=float, default=10.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--whole", type=int, default=0, metavar="ROUNDS", help="time the whole command too")
    args = parser.parse_args(argv)

    with tempfile.TemporaryDirectory(prefix="bench_figures_") as folder:
        tmp = Path(folder)
        old = load_old(args.old, tmp)
        _State.modules = {"old": old, "new": new_figures}
        _State.step, _State.stop = args.step, args.stop
        jobs = new_figures.figure_jobs(args.ssp, args.step, args.stop)
        start = time.perf_counter()
        _State.runs = new_figures.run_jobs(jobs, args.workers, log=lambda message: None)
        print(f"run phase: {len(jobs)} runs on {args.workers} workers, {time.perf_counter() - start:.2f} s wall")
        new_figures._pyplot()  # as draw_figures does, before forking

        best = serial(args.repeats, tmp)
        print(f"\ndrawing, serial, each figure in order in a fresh process, best of {args.repeats} [s]")
        print(f"{'figure':22s} {'old wall':>9s} {'new wall':>9s} {'old CPU':>8s} {'new CPU':>8s} {'new/old':>8s}")
        for name in new_figures.FIGURES:
            (ow, oc), (nw, nc) = best["old"][name], best["new"][name]
            print(f"{name.lstrip('_'):22s} {ow:9.3f} {nw:9.3f} {oc:8.3f} {nc:8.3f} {nc / oc:8.2f}")
        total = {label: [sum(t[i] for t in best[label].values()) for i in (0, 1)] for label in best}
        print(f"{'all 12':22s} {total['old'][0]:9.3f} {total['new'][0]:9.3f} {total['old'][1]:8.3f} "
              f"{total['new'][1]:8.3f} {total['new'][1] / total['old'][1]:8.2f}")

        pooled = on_workers(args.repeats, args.workers, tmp)
        print(f"\ndrawing on {args.workers} workers (draw_figures), best of {args.repeats}: old {pooled['old']:.2f} s, "
              f"new {pooled['new']:.2f} s wall, new/old {pooled['new'] / pooled['old']:.2f}")
        sizes = {label: sum(p.stat().st_size for p in (tmp / f"workers_{label}0").glob("*.png")) for label in pooled}
        print(f"PNG bytes: old {sizes['old'] / 1e6:.2f} MB, new {sizes['new'] / 1e6:.2f} MB")

        if args.whole:
            print()
            whole(args.whole, tmp / "_figures_old.py", args, tmp)


if __name__ == "__main__":
    os.environ.setdefault("PYTHONWARNINGS", "ignore")
    main()

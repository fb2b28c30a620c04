"""Build the fuzz targets of the native harness and run each for a while (libFuzzer, ASan, UBSan).

    python tests/fuzz/run.py --seconds 30                  # every target, 30 s each
    python tests/fuzz/run.py --seconds 600 --target calls  # one target
    python tests/fuzz/run.py --seconds 60 --coverage       # also line coverage of the harness (llvm-cov)
    python tests/fuzz/run.py --seconds 300 --update-corpus # merge what was found into tests/fuzz/corpus

Targets (``fuzz_<name>.c`` here): ``state`` (FMU-state deserialization from arbitrary bytes),
``calls`` (arbitrary FMI call sequences with checks of their results), ``instantiate`` (odd
instantiate arguments). Each binary holds the harness of both FMI versions and all eight models
(see fuzz_common.h). The runs start from the corpus kept in ``tests/fuzz/corpus/<target>`` and the
reproducers of past findings in ``tests/fuzz/regressions/<target>`` (run first, every time);
new inputs go to a temporary folder unless ``--update-corpus`` merges them (minimized) into the
kept corpus. A finding (sanitizer report, failed check, timeout) stops the target, keeps its
input under ``--artifacts`` and makes the exit status 1; reproduce it with
``<build>/fuzz_<target> <input>`` (``--build`` keeps the binaries), and keep the input in
``tests/fuzz/regressions/<target>/`` once fixed.

Prints one line per target: executions, libFuzzer's coverage counters and, with ``--coverage``,
the line coverage of instance.c, fmi2.c and fmi3.c.
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
TARGETS = ("state", "calls", "instantiate")
SANITIZE = ("-fsanitize=fuzzer,address,undefined", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer")
#: The project's floating-point flags (the models compute what the Python twins compute) and C99.
FLAGS = ("-std=c99", "-g", "-O1", "-fno-fast-math", "-ffp-contract=off", "-Wall", "-Wextra", "-Werror")
COVERAGE = ("-fprofile-instr-generate", "-fcoverage-mapping")


def find_tool(name: str) -> str | None:
    """``name`` on PATH, or its versioned form (``llvm-cov-14``) as Debian installs it."""
    found = shutil.which(name)
    if found:
        return found
    for version in range(20, 10, -1):
        found = shutil.which(f"{name}-{version}")
        if found:
            return found
    return None


def build(target: str, out: Path, clang: str, coverage: bool = False) -> Path:
    """Compile ``fuzz_<target>.c`` with the harness and every model into ``out/fuzz_<target>``."""
    sys.path.insert(0, str(HERE.parents[1] / "src"))
    from ehsfmu.fmi.native_edition import NATIVE_DIR, fmi_headers, generate_sources, harness_sources, model_sources

    generated = generate_sources(out / "generated")
    include = [NATIVE_DIR / "models", NATIVE_DIR / "harness", generated, fmi_headers(2)[0].parent]
    flags = [*FLAGS, *SANITIZE, *(COVERAGE if coverage else ()), *(f"-I{p}" for p in include)]
    objects = []
    units = [(p, ()) for p in model_sources()]
    units += [(p, ("-Dehsfmu_model=(*fuzz_model)",)) for p in {*harness_sources(2), *harness_sources(3)}]
    units += [(p, (f"-Dehsfmu_model=ehsfmu_model_{p.stem.removesuffix('_model')}",))
              for p in sorted(generated.glob("*_model.c"))]
    units.append((HERE / f"fuzz_{target}.c", ()))
    for source, defines in units:
        # the harness and the models are the same objects in every target: compiled once per build folder
        own = source.stem.startswith("fuzz_")
        obj = out / (f"{target}_{source.stem}.o" if own else f"common_{source.stem}.o")
        if own or not obj.is_file():
            _run([clang, "-c", *flags, *defines, str(source), "-o", str(obj)])
        objects.append(str(obj))
    binary = out / f"fuzz_{target}"
    _run([clang, *SANITIZE, *(COVERAGE if coverage else ()), *objects, "-o", str(binary), "-lm"])
    return binary


def _run(command):
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(command)}\n{done.stderr.strip()}")


def fuzz(binary: Path, corpus: list[Path], seconds: float, artifacts: Path, work: Path) -> dict:
    """Run ``binary`` for ``seconds`` from ``corpus``; its final statistics and whether it found something."""
    found = work / "found"
    found.mkdir(parents=True, exist_ok=True)
    artifacts.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, ASAN_OPTIONS="detect_leaks=1:abort_on_error=1",
               UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1",
               LLVM_PROFILE_FILE=str(work / "profile-%p.profraw"))
    command = [str(binary), str(found), *map(str, corpus), f"-max_total_time={int(seconds)}", "-timeout=10",
               "-rss_limit_mb=1024", "-print_final_stats=1", f"-artifact_prefix={artifacts}/", "-max_len=512"]
    done = subprocess.run(command, capture_output=True, text=True, env=env)
    log = done.stderr
    stats = {"target": binary.name, "status": done.returncode, "log": log, "found": found}
    executions = re.search(r"stat::number_of_executed_units:\s*(\d+)", log)
    stats["executions"] = int(executions.group(1)) if executions else 0
    counters = re.findall(r"cov: (\d+) ft: (\d+)", log)
    stats["cov"], stats["ft"] = (int(counters[-1][0]), int(counters[-1][1])) if counters else (0, 0)
    # the replay of the kept corpus and the reproducers: how many inputs of each folder, and its coverage
    stats["replayed"] = {Path(folder).name if Path(folder).parent.name != "regressions" else "regressions":
                         int(count) for count, folder in re.findall(r"INFO:\s+(\d+) files found in (\S+)", log)
                         if Path(folder) != found}
    replay = re.search(r"INITED cov: (\d+)", log)
    stats["replay_cov"] = int(replay.group(1)) if replay else 0
    return stats


def update_corpus(binary: Path, corpus: Path, found: Path, work: Path) -> None:
    """Replace ``corpus`` by a smallest set of its inputs and ``found`` with the same coverage."""
    merged = work / "merged"
    merged.mkdir()
    subprocess.run([str(binary), "-set_cover_merge=1", str(merged), str(corpus), str(found)], capture_output=True)
    if any(merged.iterdir()):
        for old in corpus.iterdir():
            old.unlink()
        for new in merged.iterdir():
            shutil.copy(new, corpus / new.name)


def line_coverage(binary: Path, work: Path) -> dict[str, float]:
    """Line coverage [%] of the harness files from the profiles of a coverage run."""
    profdata, cov = find_tool("llvm-profdata"), find_tool("llvm-cov")
    profiles = sorted(work.glob("profile-*.profraw"))
    if profdata is None or cov is None or not profiles:
        return {}
    merged = work / "merged.profdata"
    _run([profdata, "merge", "-sparse", *map(str, profiles), "-o", str(merged)])
    report = subprocess.run([cov, "report", str(binary), f"-instr-profile={merged}"], capture_output=True,
                            text=True).stdout
    result = {}
    for line in report.splitlines():
        name = line.split()[0] if line.split() else ""
        if Path(name).name in ("instance.c", "fmi2.c", "fmi3.c", "integrators.c"):
            percents = re.findall(r"([\d.]+)%", line)
            if len(percents) >= 3:
                result[Path(name).name] = float(percents[2])  # regions, functions, lines
    return result


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=30.0, help="time per target (default 30)")
    parser.add_argument("--target", choices=TARGETS, action="append", help="only this target (repeatable)")
    parser.add_argument("--coverage", action="store_true", help="also measure line coverage (llvm-cov)")
    parser.add_argument("--update-corpus", action="store_true", help="merge new inputs into tests/fuzz/corpus")
    parser.add_argument("--build", type=Path, default=None, help="build folder (default: a temporary one)")
    parser.add_argument("--artifacts", type=Path, default=Path(tempfile.gettempdir()) / "ehsfmu-fuzz-artifacts",
                        help="where the inputs of findings go (default: ehsfmu-fuzz-artifacts in the temp folder)")
    args = parser.parse_args(argv)
    clang = find_tool("clang")
    if clang is None:
        print("clang is not installed: the fuzz targets need clang (libFuzzer)", file=sys.stderr)
        return 2
    if not args.seconds > 0:
        parser.error(f"--seconds {args.seconds} is invalid: allowed > 0")
    failures = 0
    with tempfile.TemporaryDirectory(prefix="ehsfmu_fuzz_") as tmp:
        out = args.build or Path(tmp) / "build"
        out.mkdir(parents=True, exist_ok=True)
        for stale in out.glob("common_*.o"):  # objects of an earlier run may be of other sources or flags
            stale.unlink()
        for target in args.target or TARGETS:
            binary = build(target, out, clang, args.coverage)
            work = Path(tmp) / target
            corpus = HERE / "corpus" / target
            corpus.mkdir(parents=True, exist_ok=True)
            regressions = HERE / "regressions" / target
            stats = fuzz(binary, [corpus, *([regressions] if regressions.is_dir() else [])], args.seconds,
                         args.artifacts.resolve(), work)
            coverage = line_coverage(binary, work) if args.coverage else {}
            lines = ", ".join(f"{name} {percent:.1f} %" for name, percent in sorted(coverage.items()))
            replayed = stats["replayed"]
            print(f"{target}: {stats['executions']} executions in {args.seconds:g} s, cov {stats['cov']}, "
                  f"ft {stats['ft']}; replayed {replayed.get(target, 0)} corpus inputs and "
                  f"{replayed.get('regressions', 0)} reproducers, cov {stats['replay_cov']} after the replay"
                  + (f"; lines: {lines}" if lines else ""), flush=True)
            if stats["status"] != 0:
                failures += 1
                print(f"{target}: FOUND (exit status {stats['status']}), input kept in {args.artifacts}/\n"
                      + "\n".join(stats["log"].splitlines()[-40:]), flush=True)
            elif args.update_corpus:
                update_corpus(binary, corpus, stats["found"], work)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())

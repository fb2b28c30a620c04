"""Tier 3: the native FMUs on every platform they carry — x86-64 Linux, x86-64 Windows, aarch64 Linux.

The Windows DLLs and aarch64 libraries are taken out of the built FMUs and run, in the
closed loop of the paper's fig3 (reference + HOSMC + plant + disturbance), by the C host
``tests/c_host/fmi_loop_host.c`` cross-compiled for their platform: under Wine and under
qemu-user. The results must equal the Linux run bit for bit, the error of a bad parameter
must read the same, and the FMI 3.0 ``sources/buildDescription.xml`` must compile with each
cross compiler from the FMU's files alone to the same results.

A missing tool (cross compiler, Wine, qemu-aarch64) skips its tests with a message naming it.
"""
from __future__ import annotations

import re
import shutil
import subprocess
import warnings
import zipfile
from pathlib import Path

import pytest

fmpy = pytest.importorskip("fmpy")
lxml_etree = pytest.importorskip("lxml.etree")

from fmpy import read_model_description  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

from ehsfmu.cosim.master import gauss_seidel_order, simulate_ssp  # noqa: E402
from ehsfmu.cosim.ssp import read_ssp  # noqa: E402
from ehsfmu.fmi import toolchains  # noqa: E402
from ehsfmu.fmi.native_edition import CFLAGS, build_native_editions, compile_line, fmi_headers  # noqa: E402
from ehsfmu.fmi.toolchains import HOST, TOOLCHAINS, library_path  # noqa: E402
from ehsfmu.models.interfaces import INTERFACES  # noqa: E402

pytestmark = pytest.mark.fmu

EDITIONS = {2: "native", 3: "fmi3"}
PLATFORMS = {t.name: t for t in TOOLCHAINS}
CROSS = [t.name for t in TOOLCHAINS if t is not HOST]
HOST_SOURCE = Path(__file__).parent / "c_host" / "fmi_loop_host.c"
FIG3_STOP, ERROR_AFTER = 2.0, 1.0


def _runner(toolchain) -> list[str]:
    """The command prefix that runs a program of ``toolchain``'s platform here; skips if it is missing."""
    if not toolchain.runner:
        return []
    program = toolchain.runner[0]
    if program == "wine":
        found = shutil.which("wine") or shutil.which("wine64")
        if found is None:
            pytest.skip("needs wine (Debian package wine) to run the Windows binaries")
        return [found]
    if shutil.which(program) is None:
        pytest.skip(f"needs {program} (Debian package qemu-user) to run the {toolchain.name} binaries")
    return list(toolchain.runner)


def _compiler(toolchain) -> str:
    compiler = toolchain.find()
    if compiler is None:
        pytest.skip(f"needs {toolchain.compiler or 'a C compiler'} (Debian package {toolchain.package})")
    return compiler


def _environment(toolchain) -> dict:
    import os

    env = dict(os.environ, WINEDEBUG="-all")
    if toolchain.name == "x86_64-windows":
        env.setdefault("WINEPREFIX", str(Path.home() / ".wine"))
    return env


@pytest.fixture(scope="module")
def hosts(tmp_path_factory):
    """``hosts(platform)``: the loop host compiled for that platform (skips if its compiler is missing)."""
    folder = tmp_path_factory.mktemp("loop_hosts")
    headers = fmi_headers(2)[0].parent
    cache = {}

    def get(platform: str) -> Path:
        if platform not in cache:
            toolchain = PLATFORMS[platform]
            compiler = _compiler(toolchain)
            windows = platform.endswith("-windows")
            target = folder / (platform + (".exe" if windows else ""))
            flags = ["-std=c99", "-O1", "-Wall", "-Wextra", "-Werror", "-pedantic", f"-I{headers}"]
            flags += ["-D__USE_MINGW_ANSI_STDIO=1", "-static"] if windows else ["-D_POSIX_C_SOURCE=200809L"]
            subprocess.run([compiler, *flags, str(HOST_SOURCE), "-o", str(target), *([] if windows else ["-ldl"])],
                           check=True, capture_output=True, text=True)
            cache[platform] = target
        return cache[platform]

    return get


def _host_path(path: Path, platform: str) -> str:
    """``path`` as the program of ``platform`` sees it (Wine maps / to drive Z:)."""
    return "Z:" + str(path).replace("/", "\\") if platform.endswith("-windows") else str(path)


def _unpacked_package(built, version: int, folder: Path, stem: str = "EHSForceControl") -> Path:
    package = built / "ssp" / EDITIONS[version] / f"{stem}.ssp"
    zipfile.ZipFile(package).extractall(folder)
    for fmu in (folder / "resources").glob("*.fmu"):
        zipfile.ZipFile(fmu).extractall(folder / fmu.stem)
    return package


def _plan(package: Path, unpacked: Path, version: int, platform: str, parameters: dict | None = None,
          libraries: dict | None = None, scenario: str = "fig3", stop: float = FIG3_STOP, step: float = 1e-4,
          strict: bool = False) -> str:
    """The loop host's plan of one scenario of the package for one platform's binaries (``strict``: the host
    ends the run at any status but OK)."""
    system = read_ssp(package, scenario)
    components = {c.name: c for c in system.components}
    kinds = {"Real": "r", "Integer": "i", "Boolean": "b"}
    lines, refs = [], {}
    for name in gauss_seidel_order(system):
        component = components[name]
        stem = Path(component.source).stem
        description = read_model_description(str(unpacked / stem))
        refs[name] = {v.name: v.valueReference for v in description.modelVariables}
        token = description.guid if version == 2 else description.instantiationToken
        library = (libraries or {}).get(stem) or library_path(unpacked / stem, stem, version, platform)
        resources = unpacked / stem / "resources"
        resource = resources.as_uri() if version == 2 else _host_path(resources, platform) + "/"
        lines.append(f"fmu {version} {name} {_host_path(library, platform)} {token} {resource}")
    for name, component in components.items():
        values = {k: v for k, v in component.parameters.items()}
        values.update((parameters or {}).get(name, {}))
        for parameter, (kind, value) in values.items():
            text = {"true": "1", "false": "0"}.get(str(value).lower(), str(value))
            lines.append(f"param {name} {kinds[kind]} {refs[name][parameter]} {text}")
    for c in system.connections:
        lines.append(f"connect {c.start_element} {refs[c.start_element][c.start_connector]} "
                     f"{c.end_element} {refs[c.end_element][c.end_connector]}")
    for name, outputs in WATCHED.items():
        lines += [f"watch {name} {refs[name][output]}" for output in outputs]
    lines.append(f"error reference {refs['reference']['F_ref']} plant {refs['plant']['F']} {ERROR_AFTER}")
    lines.append(f"run {step!r} {stop!r}")
    return "\n".join(lines) + ("\nstrict\n" if strict else "\n")


WATCHED = {"plant": ["F", "dF", "P1", "P2"], "controller": ["Vin", "xhat1", "xhat2", "xhat3", "s"],
           "reference": ["F_ref"]}


def _run_host(hosts, platform: str, plan: str) -> subprocess.CompletedProcess:
    toolchain = PLATFORMS[platform]
    command = [*_runner(toolchain), str(hosts(platform))]
    return subprocess.run(command, input=plan, capture_output=True, text=True, env=_environment(toolchain),
                          timeout=600)


def _results(run) -> dict:
    """``{label: (bits, decimal)}`` of the host's output lines."""
    assert run.returncode == 0, run.stderr
    rows = {}
    for line in run.stdout.splitlines():
        *label, bits, decimal = line.split()
        rows[" ".join(label)] = (bits, float(decimal))
    return rows


def _loop(version, built, hosts, tmp_path_factory):
    folder = tmp_path_factory.mktemp(f"loop_fmi{version}")
    package = _unpacked_package(built, version, folder)
    linux = _results(_run_host(hosts, HOST.name, _plan(package, folder, version, HOST.name)))
    return version, package, folder, linux


@pytest.fixture(scope="module", params=[2, 3], ids=["fmi2", "fmi3"])
def loop(request, built, hosts, tmp_path_factory):
    """``(version, package, unpacked folder, Linux results)`` of the fig3 loop."""
    return _loop(request.param, built, hosts, tmp_path_factory)


@pytest.fixture(scope="module")
def fmi3_loop(built, hosts, tmp_path_factory):
    """The same for FMI 3.0 alone (``buildDescription.xml`` is FMI 3.0's)."""
    return _loop(3, built, hosts, tmp_path_factory)


# --- what every FMU carries ------------------------------------------------------------------

@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("name", list(INTERFACES))
def test_every_native_fmu_carries_the_three_platforms_and_validates(built, name, version):
    fmu = built / "fmus" / EDITIONS[version] / f"{name}.fmu"
    with zipfile.ZipFile(fmu) as archive:
        binaries = sorted(n for n in archive.namelist() if n.startswith("binaries/"))
    found, missing = toolchains.available_toolchains()
    expected = sorted(f"binaries/{t.folder(version)}/{name}{t.extension}" for t in found)
    assert binaries == expected
    assert validate_fmu(str(fmu)) == []
    if missing:
        pytest.skip("built without " + ", ".join(f"{t.name} (needs {t.compiler}, Debian package {t.package})"
                                                 for t in missing))


def test_the_fmi2_folders_are_linux64_win64_and_aarch64_linux():
    assert [t.fmi2_folder for t in TOOLCHAINS] == ["linux64", "win64", "aarch64-linux"]
    assert [t.fmi3_folder for t in TOOLCHAINS] == ["x86_64-linux", "x86_64-windows", "aarch64-linux"]


def test_library_path_names_the_binary_of_each_platform_and_refuses_an_unknown_one(tmp_path):
    assert library_path(tmp_path, "EHSPlant", 2, "aarch64-linux") == tmp_path / "binaries/aarch64-linux/EHSPlant.so"
    assert library_path(tmp_path, "EHSPlant", 2, "x86_64-windows") == tmp_path / "binaries/win64/EHSPlant.dll"
    assert library_path(tmp_path, "EHSPlant", 3) == tmp_path / f"binaries/{toolchains.host_platform()}/EHSPlant.so"
    with pytest.raises(ValueError, match="no binary for platform 'aarch64-darwin'.*sources/README.txt"):
        library_path(tmp_path, "EHSPlant", 3, "aarch64-darwin")


def test_the_windows_dll_needs_only_kernel32_and_msvcrt_and_exports_only_fmi_functions(built, tmp_path):
    objdump = shutil.which("x86_64-w64-mingw32-objdump")
    if objdump is None:
        pytest.skip("needs x86_64-w64-mingw32-objdump (Debian package binutils-mingw-w64-x86-64)")
    for version, prefix in ((2, "fmi2"), (3, "fmi3")):
        for name in INTERFACES:
            with zipfile.ZipFile(built / "fmus" / EDITIONS[version] / f"{name}.fmu") as archive:
                member = f"binaries/{PLATFORMS['x86_64-windows'].folder(version)}/{name}.dll"
                if member not in archive.namelist():
                    pytest.skip("the FMUs were built without x86-64 Windows binaries (no mingw-w64 gcc)")
                dll = tmp_path / f"{name}.{version}.dll"
                dll.write_bytes(archive.read(member))
            table = subprocess.run([objdump, "-p", str(dll)], capture_output=True, text=True, check=True).stdout
            imports = sorted(line.split(":", 1)[1].strip() for line in table.splitlines() if "DLL Name" in line)
            assert imports == ["KERNEL32.dll", "msvcrt.dll"], (name, version)
            names = table.split("[Ordinal/Name Pointer] Table", 1)[1].split("\n\n", 1)[0]
            exports = re.findall(r"\[\s*\d+\] (\S+)", names)
            assert exports and all(e.startswith(prefix) for e in exports), (name, version, exports)


def test_the_aarch64_library_exports_only_fmi_functions_and_needs_only_libc_and_libm(built, tmp_path):
    nm, readelf = shutil.which("aarch64-linux-gnu-nm"), shutil.which("aarch64-linux-gnu-readelf")
    if nm is None or readelf is None:
        pytest.skip("needs aarch64-linux-gnu-nm and -readelf (Debian package binutils-aarch64-linux-gnu)")
    for version, prefix in ((2, "fmi2"), (3, "fmi3")):
        with zipfile.ZipFile(built / "fmus" / EDITIONS[version] / "HOSMCController.fmu") as archive:
            member = "binaries/aarch64-linux/HOSMCController.so"
            if member not in archive.namelist():
                pytest.skip("the FMUs were built without aarch64 Linux binaries (no aarch64-linux-gnu-gcc)")
            library = tmp_path / f"lib{version}.so"
            library.write_bytes(archive.read(member))
        symbols = subprocess.run([nm, "-D", "--defined-only", str(library)], capture_output=True, text=True,
                                 check=True).stdout.split()[2::3]
        assert symbols and all(s.startswith(prefix) for s in symbols), symbols
        dynamic = subprocess.run([readelf, "-d", str(library)], capture_output=True, text=True, check=True).stdout
        needed = sorted(line.split("[")[1].rstrip("]") for line in dynamic.splitlines() if "NEEDED" in line)
        assert needed == ["libc.so.6", "libm.so.6"]
        header = subprocess.run([readelf, "-h", str(library)], capture_output=True, text=True, check=True).stdout
        assert "AArch64" in header


# --- a missing cross compiler -----------------------------------------------------------------

def test_a_missing_cross_compiler_warns_once_naming_it_and_the_fmus_carry_the_rest(tmp_path):
    from dataclasses import replace

    missing = replace(PLATFORMS["aarch64-linux"], compiler="aarch64-no-such-gcc")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fmus = build_native_editions({2: tmp_path / "fmi2", 3: tmp_path / "fmi3"}, toolchains=(HOST, missing),
                                     names=["ForceReference", "DisturbanceSource"])
    messages = [str(w.message) for w in caught]
    assert messages == ["no aarch64-linux compiler (aarch64-no-such-gcc, Debian package gcc-aarch64-linux-gnu):"
                        " the native FMUs are built without aarch64-linux binaries"]
    assert len(fmus) == 4
    for fmu in fmus:
        with zipfile.ZipFile(fmu) as archive:
            names = archive.namelist()
        assert [n for n in names if n.startswith("binaries/")] == [
            f"binaries/{'linux64' if 'fmi2' in str(fmu) else 'x86_64-linux'}/{fmu.stem}.so"]
        assert "sources/README.txt" in names
        assert validate_fmu(str(fmu)) == []
    assert not list(tmp_path.rglob("*.part"))


def test_a_cross_compiler_that_fails_leaves_its_platform_out_with_its_message(tmp_path):
    from dataclasses import replace

    broken = replace(PLATFORMS["aarch64-linux"], compiler="false")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        (fmu,) = build_native_editions({3: tmp_path}, toolchains=(HOST, broken), names=["ForceReference"])
    assert len(caught) == 1
    assert str(caught[0].message).startswith("the aarch64-linux binaries did not compile, the native FMUs are "
                                             "built without them:")
    with zipfile.ZipFile(fmu) as archive:
        assert [n for n in archive.namelist() if n.startswith("binaries/")] == [
            "binaries/x86_64-linux/ForceReference.so"]


# --- the fig3 loop on every platform ----------------------------------------------------------

def test_the_linux_loop_host_reproduces_the_projects_master(loop):
    version, package, folder, linux = loop
    run = simulate_ssp(package, "fig3", stop=FIG3_STOP)
    after = run["time"] >= ERROR_AFTER - 1e-12
    error = abs(run["reference.F_ref"] - run["plant.F"])[after].max()
    assert linux["max_error"][1] == error  # the same FMUs in the same order: bit for bit (%.17g reads back exactly)
    assert 1.0 < linux["max_error"][1] < 5.0
    stems = {c.name: Path(c.source).stem for c in read_ssp(package, "fig3").components}
    for component, outputs in WATCHED.items():
        description = read_model_description(str(folder / stems[component]))
        refs = {v.name: v.valueReference for v in description.modelVariables}
        for output in outputs:
            final = run[f"{component}.{output}"][-1]
            assert linux[f"{component} {refs[output]}"][1] == final, output


@pytest.mark.parametrize("platform", CROSS)
def test_the_cross_platform_binaries_run_fig3_bit_for_bit_as_on_linux(loop, hosts, platform):
    version, package, folder, linux = loop
    theirs = _results(_run_host(hosts, platform, _plan(package, folder, version, platform)))
    assert set(theirs) == set(linux) and "max_error" in theirs
    differences = {label: (linux[label], theirs[label]) for label in linux if linux[label][0] != theirs[label][0]}
    assert not differences, f"{platform} differs from x86_64-linux: {differences}"


@pytest.mark.parametrize("platform", CROSS)
def test_the_realistic_actuators_loop_runs_as_on_linux_to_the_last_bits_of_tanh(built, hosts, tmp_path, platform):
    """The HF plant calls tanh (Coulomb friction), the one libm function the Windows DLL takes from msvcrt.dll.

    aarch64 (glibc) gives the Linux results bit for bit. On Windows the result is the host's
    ``tanh`` (Wine's under Wine, Microsoft's on Windows), which may differ from glibc's in the
    last bit; the loop then carries rounding-size differences, and nothing larger.
    """
    package = _unpacked_package(built, 2, tmp_path, "EHSForceControlHF")
    linux, theirs = (_results(_run_host(hosts, p, _plan(package, tmp_path, 2, p))) for p in (HOST.name, platform))
    assert 10.0 < linux["max_error"][1] < 100.0
    assert set(theirs) == set(linux)
    if platform == "aarch64-linux":
        assert theirs == linux
    relative = max(abs(theirs[k][1] - linux[k][1]) / max(abs(linux[k][1]), 1e-300) for k in linux)
    print(f"{platform}: largest relative difference from x86_64-linux on the HF loop: {relative:.3g}")
    assert relative < 1e-9


@pytest.mark.parametrize("platform", CROSS)
def test_a_bad_parameter_gives_the_same_status_and_message_as_on_linux(loop, hosts, platform):
    version, package, folder, _ = loop
    bad = {"controller": {"eps": ("Real", "-0.01")}}
    linux, theirs = (_run_host(hosts, p, _plan(package, folder, version, p, bad)) for p in (HOST.name, platform))
    call = "fmi2ExitInitializationMode" if version == 2 else "fmi3ExitInitializationMode"
    assert linux.returncode == theirs.returncode == 5
    assert f"controller: {call} returned 3" in linux.stderr
    assert "eps = -0.01 is invalid: allowed range > 0, finite" in linux.stderr
    assert theirs.stderr == linux.stderr and theirs.stdout == linux.stdout == ""


# --- rebuilt from sources/ --------------------------------------------------------------------

def _build_description_command(sources: Path, compiler: str, name: str, toolchain) -> list[str]:
    """The compile command of ``sources/buildDescription.xml`` for ``toolchain`` (files, options, libraries)."""
    root = lxml_etree.parse(str(sources / "buildDescription.xml")).getroot()
    configuration = root.find("BuildConfiguration")
    (files,) = configuration.findall("SourceFileSet")
    return [compiler, "-shared", *files.get("compilerOptions").split(), *toolchain.link_flags,
            *(f"-I{d.get('name')}" for d in files.findall("IncludeDirectory")),
            *(f.get("name") for f in files.findall("SourceFile")), "-o", name + toolchain.extension,
            *(f"-l{lib.get('name')}" for lib in configuration.findall("Library"))]


@pytest.mark.parametrize("platform", [HOST.name, *CROSS])
def test_the_fmi3_build_description_compiles_with_each_compiler_from_the_fmus_files_alone(fmi3_loop, hosts,
                                                                                          tmp_path, platform):
    version, package, folder, linux = fmi3_loop
    toolchain = PLATFORMS[platform]
    compiler = _compiler(toolchain)
    _runner(toolchain)
    libraries = {}
    for stem in ("ForceReference", "HOSMCController", "EHSPlant", "DisturbanceSource"):
        sources = tmp_path / stem
        shutil.copytree(folder / stem / "sources", sources)  # the FMU's files and nothing else
        run = subprocess.run(_build_description_command(sources, compiler, stem, toolchain), cwd=sources,
                             capture_output=True, text=True)
        assert run.returncode == 0, run.stderr
        libraries[stem] = sources / (stem + toolchain.extension)
    rebuilt = _results(_run_host(hosts, platform, _plan(package, folder, version, platform, libraries=libraries)))
    assert rebuilt == linux


def test_the_documented_rebuild_command_for_this_platform_runs_from_sources(loop, hosts, tmp_path):
    """The ``sources/README.txt`` line for this machine's platform builds a binary that gives the same loop."""
    import shlex

    version, package, folder, linux = loop
    platform = toolchains.host_platform()
    sources = tmp_path / "HOSMCController"
    shutil.copytree(folder / "HOSMCController" / "sources", sources)
    line = compile_line("HOSMCController", version, platform)
    assert line in (sources / "README.txt").read_text()
    command = shlex.split(line)
    command[0] = shutil.which(command[0]) or HOST.find()
    run = subprocess.run(command, cwd=sources, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert all(flag in command for flag in CFLAGS)
    binary = sources / Path(command[command.index("-o") + 1])
    rebuilt = _run_host(hosts, HOST.name, _plan(package, folder, version, HOST.name,
                                                libraries={"HOSMCController": binary}))
    assert _results(rebuilt) == linux


# --- the platforms' C math libraries ----------------------------------------------------------

LIBM_PROBE = Path(__file__).parent / "c_host" / "libm_probe.c"


def _probe_calls(count: int = 4000) -> list[str]:
    """Calls of the libm functions the models use, on arguments of the ranges they meet."""
    import random
    import struct

    def bits(x: float) -> str:
        return format(struct.unpack("<Q", struct.pack("<d", x))[0], "x")

    draw = random.Random(20261217)
    calls = []
    for _ in range(count):
        calls += [f"sin {bits(draw.uniform(-1e3, 1e3))}", f"cos {bits(draw.uniform(-1e3, 1e3))}",
                  f"exp {bits(draw.uniform(-700.0, 700.0))}", f"expm1 {bits(draw.uniform(-40.0, 40.0))}",
                  f"log {bits(draw.uniform(0.0, 1e9))}", f"tanh {bits(draw.uniform(-20.0, 20.0))}",
                  f"sqrt {bits(draw.uniform(0.0, 1e12))}",
                  f"pow {bits(draw.uniform(0.0, 1e7))} {bits(draw.choice([2.0, 3.0, 0.5, draw.uniform(-3, 3)]))}"]
    return calls


def _probe(platform: str, tmp_path: Path, calls: list[str]) -> list[int]:
    toolchain = PLATFORMS[platform]
    compiler, runner = _compiler(toolchain), _runner(toolchain)
    windows = platform.endswith("-windows")
    program = tmp_path / (platform + (".exe" if windows else ""))
    flags = ["-std=c99", "-O2", "-fno-fast-math", "-ffp-contract=off", "-Wall", "-Wextra", "-Werror", "-pedantic"]
    flags += ["-D__USE_MINGW_ANSI_STDIO=1", "-static"] if windows else []
    subprocess.run([compiler, *flags, str(LIBM_PROBE), "-o", str(program), "-lm"], check=True)
    run = subprocess.run([*runner, str(program)], input="\n".join(calls) + "\n", capture_output=True, text=True,
                         env=_environment(toolchain), timeout=600, check=True)
    return [int(word, 16) for word in run.stdout.split()]


def _libm_differences(platform: str, tmp_path: Path) -> dict:
    """``{function: (calls that differ from glibc x86-64, largest relative difference)}``."""
    import struct

    calls = _probe_calls()
    ours, theirs = _probe(HOST.name, tmp_path, calls), _probe(platform, tmp_path, calls)
    assert len(ours) == len(theirs) == len(calls)
    value = lambda b: struct.unpack("<d", struct.pack("<Q", b))[0]  # noqa: E731
    found: dict = {}
    for call, a, b in zip(calls, ours, theirs):
        if a != b:
            name = call.split()[0]
            count, largest = found.get(name, (0, 0.0))
            found[name] = (count + 1, max(largest, abs(value(a) - value(b)) / abs(value(a))))
    return found


def test_aarch64_glibc_computes_every_libm_function_of_the_models_as_x86_64_glibc(tmp_path):
    assert _libm_differences("aarch64-linux", tmp_path) == {}


def test_windows_libm_differs_from_glibc_only_in_the_last_bits_and_in_the_functions_documented(tmp_path):
    differences = _libm_differences("x86_64-windows", tmp_path)
    print("x86_64-windows libm vs glibc (calls of 4000 that differ, largest relative difference):", differences)
    # MinGW-w64's libm (x87 code, double rounding) is not glibc's: docs/platforms.md lists these.
    assert set(differences) <= {"sin", "cos", "exp", "expm1", "log", "tanh", "sqrt", "pow"}
    assert {"pow", "sin", "cos", "expm1"} <= set(differences)  # MinGW-w64's own, linked into the DLL
    assert all(largest < 1e-12 for _, largest in differences.values()), differences


# --- a strict host -----------------------------------------------------------------------------

@pytest.mark.parametrize("version", [2, 3])
def test_a_strict_host_stops_at_the_paper_laws_step_warning_and_runs_the_sampled_design(built, hosts,
                                                                                           tmp_path, version):
    """The step warning is a Warning status (docs/reliability.md): a host that ends a run at any status but OK
    (the FMI project's reference host does) stops the paper's law at 1 ms at its first step, with the
    message naming the range; the sampled-data design, made for that step, and the paper's law at its own
    1e-4 s run to the end in the same host. Without strictness the host runs the paper's law at 1 ms too."""
    package = _unpacked_package(built, version, tmp_path / "paper")
    paper = _run_host(hosts, HOST.name, _plan(package, tmp_path / "paper", version, HOST.name, step=1e-3,
                                              stop=0.01, strict=True))
    call = "fmi2DoStep" if version == 2 else "fmi3DoStep"
    assert paper.returncode == 5, paper.stderr
    assert paper.stderr.splitlines()[-1] == f"controller: {call} returned 1"
    assert "communication step size = 0.001 s lies outside the range where this controller form (paper) was " \
           "shown to hold: up to 0.0001 s" in paper.stderr
    lenient = _run_host(hosts, HOST.name, _plan(package, tmp_path / "paper", version, HOST.name, step=1e-3,
                                                stop=0.01))
    assert lenient.returncode == 0, lenient.stderr
    at_its_step = _run_host(hosts, HOST.name, _plan(package, tmp_path / "paper", version, HOST.name, stop=0.01,
                                                    strict=True))
    assert at_its_step.returncode == 0, at_its_step.stderr
    sampled = _unpacked_package(built, version, tmp_path / "sampled", "EHSForceControl_Sampled")
    run = _run_host(hosts, HOST.name, _plan(sampled, tmp_path / "sampled", version, HOST.name, step=1e-3,
                                            stop=2.5, strict=True))
    rows = _results(run)
    assert rows["max_error"][1] < 1.0  # it tracks the fig3 reference after 1 s (ERROR_AFTER) to within 1 N

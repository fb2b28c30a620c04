"""The native edition: C FMUs of every model, generated tables, compilation, model descriptions.

The model code is C99 in ``native/models/`` (one file per model, mirroring its Python
module in :mod:`ehsfmu.models`), behind the model interface of ``native/models/model.h``.
The FMI side is a harness that knows no model (``native/harness/``): the variable
table, life cycle, statuses, logging and FMU state are written once, for FMI 2.0
(``fmi2.c``) and FMI 3.0 (``fmi3.c``).

What the C code needs to know of a model's variables is generated here from the same
tables as the pythonfmu edition (:mod:`ehsfmu.models.interfaces` and the parameter
dataclasses of :mod:`ehsfmu.models.parameters`):

``parameters.h``
    one C struct per parameter dataclass, fields in dataclass order
    (``float`` → ``double``, ``int`` and ``bool`` → ``int``, nested sets nested);
``signals.h``
    one struct ``<Model>Signals`` per FMU: its inputs, then its outputs;
``<Model>_model.c``
    the FMU's variable table (name, value reference, type, causality, place in the
    instance, start value, allowed range and its text) and its model descriptor.

Every FMU carries a binary for each platform of :mod:`ehsfmu.fmi.toolchains` (x86-64
Linux with the system's compiler, ``$CC``, ``cc`` or ``gcc``; x86-64 Windows and aarch64
Linux with the distribution's cross compilers), all compiled from the same sources with
the same strict flags and no value-changing optimisation (:data:`CFLAGS`): no fast-math
and no contraction of ``a*b + c`` into one rounding, so the C models compute what the
Python models compute, operation by operation, on every platform.
"""
from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
import sys
import warnings
from dataclasses import fields, is_dataclass
from pathlib import Path

from ..models import parameters as parameter_module
from ..models.interfaces import INTERFACES, Interface, Variable
from .toolchains import HOST, TOOLCHAINS, Toolchain

__all__ = ["NATIVE_DIR", "MODEL_MODULES", "CFLAGS", "NativeBuildError", "find_compiler", "generate_sources",
           "compile_shared", "model_sources", "harness_sources", "parameter_structs", "build_model_library",
           "ctypes_structure", "to_ctypes", "guid_of", "model_table", "build_native_fmu", "build_native_edition",
           "compile_line", "fmi_headers", "PLATFORM", "build_native_editions", "fmu_sources", "fmu_model_sources",
           "fmu_headers"]

#: The C sources of the native edition.
NATIVE_DIR = Path(__file__).resolve().parent / "native"
#: The C model file (``native/models/<module>.c``) that implements each FMU.
MODEL_MODULES = {"EHSPlant": "plant", "EHSPlantHF": "plant_hf", "HOSMCController": "control",
                 "PIOBCController": "backstepping", "PIController": "pi_control",
                 "ForceReference": "reference", "DisturbanceSource": "disturbance",
                 "LoadCell": "sensor"}
#: Compiler flags of every native build: C99, every warning an error, IEEE arithmetic as written.
CFLAGS = ("-std=c99", "-O2", "-fPIC", "-Wall", "-Wextra", "-Werror", "-pedantic", "-fno-fast-math",
          "-ffp-contract=off", "-fvisibility=hidden")


class NativeBuildError(RuntimeError):
    """The native sources did not compile (the message holds the compiler's output)."""


def find_compiler() -> str | None:
    """The system C compiler: ``$CC``, else ``cc``, else ``gcc``; None if there is none."""
    return os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")


def parameter_classes() -> list[type]:
    """Every parameter dataclass, each after the sets nested in it."""
    ordered: list[type] = []

    def visit(cls):
        for f in fields(cls):
            default = f.default_factory() if callable(f.default_factory) else None
            if is_dataclass(default):
                visit(type(default))
        if cls not in ordered:
            ordered.append(cls)

    for name in parameter_module.__all__:
        item = getattr(parameter_module, name)
        if isinstance(item, type) and is_dataclass(item):
            visit(item)
    return ordered


def _c_field(cls, f) -> str:
    default = f.default_factory() if callable(f.default_factory) else f.default
    if is_dataclass(default):
        return f"    {type(default).__name__} {f.name};"
    kind = "int" if isinstance(default, (bool, int)) else "double"
    meta = f.metadata
    unit = f" [{meta['unit']}]" if meta.get("unit") else ""
    return f"    {kind} {f.name}; /* {meta['description']}{unit} */"


def parameter_structs() -> str:
    """``parameters.h``: the parameter dataclasses as C structs."""
    lines = ["/* Generated from ehsfmu.models.parameters by ehsfmu.fmi.native_edition: do not edit. */",
             "#ifndef EHSFMU_PARAMETERS_H", "#define EHSFMU_PARAMETERS_H", ""]
    for cls in parameter_classes():
        summary = (cls.__doc__ or "").strip().splitlines()[0]
        lines += [f"/* {summary} */", "typedef struct {"]
        lines += [_c_field(cls, f) for f in fields(cls)]
        lines += [f"}} {cls.__name__};", ""]
    lines += ["#endif", ""]
    return "\n".join(lines)


def signal_structs() -> str:
    """``signals.h``: per FMU, its inputs then its outputs."""
    lines = ["/* Generated from ehsfmu.models.interfaces by ehsfmu.fmi.native_edition: do not edit. */",
             "#ifndef EHSFMU_SIGNALS_H", "#define EHSFMU_SIGNALS_H", ""]
    for interface in INTERFACES.values():
        lines += [f"/* {interface.name}: inputs, then outputs */", "typedef struct {"]
        lines += [f"    double {name}; /* {causality}: {description} [{unit}] */"
                  for name, causality, unit, description in interface.signals]
        if not interface.signals:
            lines.append("    double unused;")
        lines += [f"}} {interface.name}Signals;", ""]
    lines += ["#endif", ""]
    return "\n".join(lines)


def _c_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _c_double(value: float) -> str:
    if math.isinf(value):
        return "HUGE_VAL" if value > 0 else "-HUGE_VAL"
    return repr(float(value))


def _member(variable: Variable) -> str:
    return "params." + ".".join(variable.path) if variable.causality == "parameter" else f"io.{variable.name}"


def _range_fields(variable: Variable) -> str:
    meta = variable.meta or {}
    if variable.type == "Boolean" or variable.causality != "parameter":
        return "0, 0.0, 0, 0, 0.0, 0, NULL, 0, NULL"
    choices = meta.get("choices")
    low, high = meta.get("low"), meta.get("high")
    from ..models.parameters import describe_range

    choice_list = f"choices_{variable.name}" if choices else "NULL"
    return (f"{int(low is not None)}, {_c_double(low or 0.0)}, {int(meta.get('low_open', True))}, "
            f"{int(high is not None)}, {_c_double(high or 0.0)}, {int(meta.get('finite', True))}, "
            f"{choice_list}, {len(choices or ())}, {_c_string(describe_range(meta))}")


def model_table(interface: Interface, guid: str) -> str:
    """``<Model>_model.c``: the variable table and model descriptor of one FMU."""
    module = MODEL_MODULES[interface.name]
    name = interface.name
    variables = interface.variables()
    lines = [f"/* Generated from ehsfmu.models.interfaces.INTERFACES[{name!r}] by ehsfmu.fmi.native_edition:",
             " * do not edit. The variables of the FMU in value-reference order. */",
             "#include <math.h>", "#include <stddef.h>", "", '#include "harness.h"', f'#include "{module}.h"', ""]
    for variable in variables:
        choices = (variable.meta or {}).get("choices")
        if choices:
            lines.append(f"static const int choices_{variable.name}[] = {{{', '.join(str(k) for k in choices)}}};")
    lines += ["", "static const Variable variables[] = {"]
    kinds = {"Real": "TYPE_REAL", "Integer": "TYPE_INTEGER", "Boolean": "TYPE_BOOLEAN"}
    causalities = {"input": "CAUSALITY_INPUT", "output": "CAUSALITY_OUTPUT", "parameter": "CAUSALITY_PARAMETER"}
    for reference, variable in enumerate(variables):
        start = _c_double(float(variable.start))
        lines.append(f"    {{{_c_string(variable.name)}, {reference}, {kinds[variable.type]}, "
                     f"{causalities[variable.causality]}, offsetof({name}Instance, {_member(variable)}), {start}, "
                     f"{_range_fields(variable)}}},")
    lines += ["};", "",
              f"static ModelStatus initialize(void *instance, double start_time, char *message, size_t size)",
              "{", f"    return {name}_initialize(({name}Instance *)instance, start_time, message, size);", "}", "",
              f"static ModelStatus step(void *instance, double time, double step_size, char *message, size_t size)",
              "{", f"    return {name}_step(({name}Instance *)instance, time, step_size, message, size);", "}", "",
              *_step_warning_function(name),
              "const ModelDescriptor ehsfmu_model = {",
              f"    {_c_string(name)}, {_c_string(guid)}, sizeof({name}Instance),",
              f"    variables, sizeof variables / sizeof variables[0], initialize, step,",
              f"    {'warn_of_step' if name in STEP_WARNINGS else 'NULL'}",
              "};", ""]
    return "\n".join(lines)


#: The models that warn about a communication step outside the range they were shown to hold at.
STEP_WARNINGS = ("HOSMCController",)


def _step_warning_function(name: str) -> list[str]:
    """The descriptor's ``step_warning`` for a model of :data:`STEP_WARNINGS` (none for the others)."""
    if name not in STEP_WARNINGS:
        return []
    return ["static int warn_of_step(const void *instance, double step_size, char *message, size_t size)", "{",
            f"    return {name}_step_warning((const {name}Instance *)instance, step_size, message, size);", "}", ""]


def guid_of(interface: Interface) -> str:
    """A GUID / instantiation token that changes whenever the FMU's variables change."""
    import hashlib
    import uuid

    text = repr([(v.name, v.causality, v.type, v.unit, v.start) for v in interface.variables()])
    return "{" + str(uuid.UUID(hashlib.sha256(text.encode()).hexdigest()[:32])) + "}"


def generate_sources(dest: Path) -> Path:
    """Write ``parameters.h``, ``signals.h`` and every ``<Model>_model.c`` into ``dest``."""
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    (dest / "parameters.h").write_text(parameter_structs())
    (dest / "signals.h").write_text(signal_structs())
    for interface in INTERFACES.values():
        (dest / f"{interface.name}_model.c").write_text(model_table(interface, guid_of(interface)))
    return dest


def model_sources() -> list[Path]:
    """The model files (FMI-free): ``native/models/*.c``."""
    return sorted((NATIVE_DIR / "models").glob("*.c"))


def harness_sources(fmi_version: int = 2) -> list[Path]:
    """The harness files of one FMI version: the shared core and ``fmi<version>.c``."""
    harness = NATIVE_DIR / "harness"
    return [harness / "instance.c", harness / f"fmi{fmi_version}.c"]


def fmi_headers(fmi_version: int) -> list[Path]:
    """The standard's C headers of one FMI version (fmpy ships them in ``c-code/``)."""
    import fmpy

    names = {2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
             3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")}[fmi_version]
    return [Path(fmpy.__file__).parent / "c-code" / name for name in names]


#: The platform folder of binaries in an FMU of the build machine's platform, by FMI version.
PLATFORM = {2: HOST.fmi2_folder, 3: HOST.fmi3_folder}


_INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"', re.M)


def _included(names, folders) -> list[Path]:
    """Every project file reached from the file names ``names`` by ``#include "..."``, transitively.

    A header of ``native/models/`` with a C file of the same name brings that C file (it is the
    header's implementation); names not found in ``folders`` (generated, FMI and system
    headers) are not followed.
    """
    reached: list[Path] = []
    pending = list(names)
    while pending:
        name = pending.pop(0)
        path = next((Path(folder) / name for folder in folders if (Path(folder) / name).is_file()), None)
        if path is None or path in reached:
            continue
        reached.append(path)
        pending += _INCLUDE.findall(path.read_text())
        implementation = path.with_suffix(".c")
        if path.suffix == ".h" and path.parent == NATIVE_DIR / "models" and implementation.is_file():
            pending.append(implementation.name)
    return reached


def _closure(name: str, fmi_version: int) -> list[Path]:
    """The project files one FMU is built from: its harness, its variable table's includes, and theirs."""
    # the generated table includes harness.h and its model's header (see model_table)
    entry = [p.name for p in harness_sources(fmi_version)] + ["harness.h", f"{MODEL_MODULES[name]}.h"]
    return _included(entry, [NATIVE_DIR / "harness", NATIVE_DIR / "models"])


def fmu_model_sources(name: str) -> list[Path]:
    """The model files one FMU's binary links: its model's file and those its headers need, sorted."""
    return sorted(p for p in _closure(name, 2) if p.suffix == ".c" and p.parent == NATIVE_DIR / "models")


def fmu_sources(name: str, fmi_version: int, generated: Path) -> list[Path]:
    """Every C file of one FMU: its model files, the harness of its FMI version, its variable table."""
    return [*fmu_model_sources(name), *harness_sources(fmi_version), Path(generated) / f"{name}_model.c"]


def fmu_headers(name: str, fmi_version: int, generated: Path) -> list[Path]:
    """The headers one FMU's C files include: the project's, the generated ones, the FMI standard's."""
    project = [p for p in _closure(name, fmi_version) if p.suffix == ".h"]
    return [*project, Path(generated) / "parameters.h", Path(generated) / "signals.h", *fmi_headers(fmi_version)]


def compile_line(name: str, fmi_version: int, platform: str = "x86_64-linux") -> str:
    """The command that builds the FMU's binary for ``platform`` in its ``sources/`` folder.

    ``platform`` is an FMI 3.0 platform tuple: ``*-linux`` (and any other ELF system) gives
    the ``cc -shared`` line, ``*-darwin`` the ``cc -dynamiclib`` line of macOS,
    ``x86_64-windows`` the MinGW-w64 line.
    """
    files = " ".join(p.name for p in fmu_sources(name, fmi_version, Path(".")))
    flags = " ".join(CFLAGS)
    if platform.endswith("-darwin"):
        return f"cc -dynamiclib {flags} -I. {files} -o {name}.dylib -lm"
    if platform.endswith("-windows"):
        return f"x86_64-w64-mingw32-gcc -shared {flags} -static-libgcc -s -I. {files} -o {name}.dll -lm"
    return f"cc -shared {flags} -I. {files} -o {name}.so -lm"


def _sources_readme(name: str, fmi_version: int, platforms) -> str:
    carried = ", ".join(f"{t.name} (binaries/{t.folder(fmi_version)})" for t in platforms)
    darwin = "darwin64" if fmi_version == 2 else "aarch64-darwin or x86_64-darwin"
    return (f"C99 sources of the native FMI {fmi_version}.0 FMU {name} (ehsfmu). The FMU carries the binaries "
            f"of {carried}.\n"
            "For another platform, build the binary in this folder with the line for it and put it into "
            "binaries/<platform>/ of the FMU:\n\n"
            f"  Linux and other ELF systems:\n    {compile_line(name, fmi_version)}\n"
            f"  macOS (binaries/{darwin}):\n    {compile_line(name, fmi_version, 'aarch64-darwin')}\n"
            f"  Windows with MinGW-w64 (binaries/{'win64' if fmi_version == 2 else 'x86_64-windows'}):\n"
            f"    {compile_line(name, fmi_version, 'x86_64-windows')}\n"
            f"  Windows with MSVC: cl /LD /O2 /fp:precise *.c /Fe{name}.dll\n\n"
            "The flags keep IEEE arithmetic as written (no fast-math, no fused multiply-add), so the binary "
            "computes what the Python models compute.\n")


def _write_sources(archive, name: str, fmi_version: int, generated: Path, platforms) -> None:
    """``sources/``: the C files and headers the FMU's binary is built from (no other model's), the README."""
    for path in [*fmu_sources(name, fmi_version, generated), *fmu_headers(name, fmi_version, generated)]:
        archive.write(path, f"sources/{path.name}")
    archive.writestr("sources/README.txt", _sources_readme(name, fmi_version, platforms))


def _run(command: list[str]) -> None:
    try:
        run = subprocess.run(command, capture_output=True, text=True)
    except OSError as error:
        raise NativeBuildError(f"{command[0]}: {error}") from None
    if run.returncode != 0:
        raise NativeBuildError(f"{' '.join(command)}\n{run.stderr.strip()}")


class _PlatformBuild:
    """The objects of one platform, each C file compiled once, and the FMU binaries linked from them."""

    def __init__(self, toolchain: Toolchain, compiler: str, folder: Path, include: list[Path], extra_flags):
        self.toolchain, self.compiler, self.folder = toolchain, compiler, folder
        self.include, self.extra_flags = include, tuple(extra_flags)
        folder.mkdir(parents=True, exist_ok=True)

    def object_of(self, source: Path) -> Path:
        return self.folder / (Path(source).stem + ".o")

    def compile(self, source: Path) -> None:
        _run([self.compiler, "-c", *CFLAGS, *self.extra_flags,
              *(f"-I{p}" for p in self.include), str(source), "-o", str(self.object_of(source))])

    def link(self, name: str, sources) -> Path:
        target = self.folder / (name + self.toolchain.extension)
        _run([self.compiler, "-shared", *self.toolchain.link_flags, *self.extra_flags,
              *(str(self.object_of(s)) for s in sources), "-o", str(target), "-lm"])
        return target


def _parallel(function, items) -> list:
    """``function`` on every item, as many at once as the machine has cores (compilers are processes)."""
    from concurrent.futures import ThreadPoolExecutor

    items = list(items)
    with ThreadPoolExecutor(max_workers=max(1, min(len(items), os.cpu_count() or 1))) as pool:
        return list(pool.map(function, items))


def _usable_toolchains(toolchains, warn: bool) -> list[tuple[Toolchain, str]]:
    """The toolchains whose compiler is installed, with its path; a warning names each missing one."""
    usable = []
    for toolchain in toolchains:
        compiler = toolchain.find()
        if compiler:
            usable.append((toolchain, compiler))
        elif toolchain is HOST:
            raise NativeBuildError("no C compiler (cc, gcc or $CC)")
        elif warn:
            warnings.warn(f"no {toolchain.name} compiler ({toolchain.compiler}, Debian package {toolchain.package}):"
                          f" the native FMUs are built without {toolchain.name} binaries", stacklevel=4)
    return usable


def build_native_editions(folders: dict, extra_flags=(), toolchains=TOOLCHAINS, names=None,
                          work: Path | None = None) -> list[Path]:
    """Every native FMU of the FMI versions of ``folders`` (``{2: dir, 3: dir}``), for every platform.

    Each C file is compiled once per platform (the model files and ``instance.c`` serve both
    FMI versions and every FMU), the compilers run in parallel, and each FMU's binaries are
    linked from those objects. A platform whose cross compiler is missing is left out with
    one warning naming the compiler and its package; a platform whose compiler fails is
    left out with a warning holding the compiler's message. An FMU is written only once all
    its binaries are built.

    Parameters
    ----------
    folders : dict
        The destination folder of each FMI version to build (2 and/or 3).
    extra_flags : sequence of str
        More compiler flags (sanitizers, for tests), given to every platform.
    toolchains : sequence of Toolchain
        The platforms to build for; the host's (:data:`~ehsfmu.fmi.toolchains.HOST`) must be one.
    names : sequence of str, optional
        The FMUs to build (default: all of them).

    Raises
    ------
    NativeBuildError
        If there is no host C compiler or the sources do not compile with it.
    """
    import tempfile

    names = list(INTERFACES) if names is None else list(names)
    versions = sorted(folders)
    usable = _usable_toolchains(toolchains, warn=True)
    with tempfile.TemporaryDirectory(prefix="ehsfmu_native_", dir=work) as tmp:
        generated = generate_sources(Path(tmp) / "generated")
        include = [NATIVE_DIR / "models", NATIVE_DIR / "harness", generated, fmi_headers(2)[0].parent]
        builds = [_PlatformBuild(t, compiler, Path(tmp) / t.name, include, extra_flags) for t, compiler in usable]
        sources = sorted({s for name in names for v in versions for s in fmu_sources(name, v, generated)})
        failed = _compile_everywhere(builds, sources)
        builds = [b for b in builds if b.toolchain.name not in failed]
        jobs = [(b, name, v) for b in builds for name in names for v in versions]
        binaries = dict(zip(((b.toolchain, n, v) for b, n, v in jobs),
                            _parallel(lambda job: job[0].link(f"{job[1]}.fmi{job[2]}",
                                                              fmu_sources(job[1], job[2], generated)), jobs)))
        platforms = [b.toolchain for b in builds]
        return [_write_fmu(name, Path(folders[v]), v, generated,
                           {t: binaries[(t, name, v)] for t in platforms}) for v in versions for name in names]


def _compile_everywhere(builds, sources) -> set[str]:
    """Compile ``sources`` for every platform; the names of the cross platforms that failed (warned)."""
    def attempt(job):
        build, source = job
        try:
            build.compile(source)
        except NativeBuildError as error:
            return build.toolchain.name, error
        return None

    failures = {}
    for outcome in _parallel(attempt, [(b, s) for b in builds for s in sources]):
        if outcome and outcome[0] not in failures:
            failures[outcome[0]] = outcome[1]
    if HOST.name in failures:
        raise failures[HOST.name]
    for platform, error in failures.items():
        warnings.warn(f"the {platform} binaries did not compile, the native FMUs are built without them: {error}",
                      stacklevel=4)
    return set(failures)


def _write_fmu(name: str, dest: Path, fmi_version: int, generated: Path, binaries: dict) -> Path:
    """Write ``dest/<name>.fmu``: description, one binary per platform, ``sources/``."""
    import zipfile

    from .. import __version__
    from .model_description import fmi2_model_description, fmi3_build_description, fmi3_model_description

    interface = INTERFACES[name]
    tool = f"ehsfmu {__version__} (native edition)"
    describe = fmi2_model_description if fmi_version == 2 else fmi3_model_description
    description = describe(interface, guid_of(interface), tool)
    dest.mkdir(parents=True, exist_ok=True)
    target = dest / f"{name}.fmu"
    partial = dest / f".{name}.fmu.part"
    with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("modelDescription.xml", description)
        for toolchain, binary in binaries.items():
            archive.write(binary, f"binaries/{toolchain.folder(fmi_version)}/{name}{toolchain.extension}")
        _write_sources(archive, name, fmi_version, generated, list(binaries))
        if fmi_version == 3:
            archive.writestr("sources/buildDescription.xml",
                             fmi3_build_description(name, [p.name for p in fmu_sources(name, 3, generated)]))
    os.replace(partial, target)
    return target


def build_native_fmu(name: str, dest: Path, fmi_version: int = 2, extra_flags=(), work: Path | None = None,
                     toolchains=(HOST,)) -> Path:
    """Build the native FMU ``dest/<name>.fmu`` (FMI ``fmi_version``) with its binaries and ``sources/``.

    By default only for the build machine's platform; ``toolchains=TOOLCHAINS`` for every platform
    (as :func:`build_native_edition` does).

    Raises
    ------
    NativeBuildError
        If there is no C compiler or the sources do not compile.
    """
    (target,) = build_native_editions({fmi_version: dest}, extra_flags, toolchains, names=[name], work=work)
    return target


def build_native_edition(dest: Path, fmi_version: int = 2, extra_flags=(), toolchains=TOOLCHAINS) -> list[Path]:
    """Every native FMU of one FMI version into ``dest``, for every platform whose compiler is installed."""
    return build_native_editions({fmi_version: dest}, extra_flags, toolchains)


def compile_shared(sources, target: Path, include: list[Path], extra_flags=(), defines=(),
                   compiler: str | None = None) -> Path:
    """Compile C ``sources`` into the shared library ``target`` with :data:`CFLAGS`.

    Raises
    ------
    NativeBuildError
        With the compiler's messages, if there is no compiler or the sources do not compile.
    """
    compiler = compiler or find_compiler()
    if compiler is None:
        raise NativeBuildError("no C compiler (cc, gcc or $CC)")
    _run([compiler, "-shared", *CFLAGS, *extra_flags, *(f"-I{p}" for p in include),
          *(f"-D{d}" for d in defines), *map(str, sources), "-o", str(target), "-lm"])
    return Path(target)


def build_model_library(dest: Path, extra_flags=(), modules=None) -> Path:
    """The model files in one shared library with every function visible, for tests against Python.

    ``modules`` restricts the build to ``native/models/<module>.c`` for those names (default: all).
    """
    generated = generate_sources(Path(dest) / "generated")
    flags = [f for f in CFLAGS if f != "-fvisibility=hidden"]
    target = Path(dest) / "libehsfmu_models.so"
    compiler = find_compiler()
    if compiler is None:
        raise NativeBuildError("no C compiler (cc, gcc or $CC)")
    command = [compiler, "-shared", *flags, *extra_flags, f"-I{NATIVE_DIR / 'models'}", f"-I{generated}",
               *map(str, model_sources() if modules is None else
                    [NATIVE_DIR / "models" / f"{m}.c" for m in modules]), "-o", str(target), "-lm"]
    run = subprocess.run(command, capture_output=True, text=True)
    if run.returncode != 0:
        raise NativeBuildError(f"{' '.join(command)}\n{run.stderr.strip()}")
    return target


def ctypes_structure(cls):
    """A ctypes Structure with the layout of the C struct generated from dataclass ``cls``."""
    import ctypes

    cache = ctypes_structure.__dict__.setdefault("cache", {})
    if cls in cache:
        return cache[cls]
    members = []
    for f in fields(cls):
        default = f.default_factory() if callable(f.default_factory) else f.default
        if is_dataclass(default):
            members.append((f.name, ctypes_structure(type(default))))
        else:
            members.append((f.name, ctypes.c_int if isinstance(default, (bool, int)) else ctypes.c_double))
    structure = type(cls.__name__, (ctypes.Structure,), {"_fields_": members})
    cache[cls] = structure
    return structure


def to_ctypes(params):
    """A ctypes Structure holding the values of the parameter set ``params``."""
    structure = ctypes_structure(type(params))()
    for f in fields(params):
        value = getattr(params, f.name)
        setattr(structure, f.name, to_ctypes(value) if is_dataclass(value) else value)
    return structure


if __name__ == "__main__":  # pragma: no cover - manual use: python -m ehsfmu.fmi.native_edition DIR
    print(generate_sources(Path(sys.argv[1] if len(sys.argv) > 1 else "generated")))

"""The master's step loop compiled: ``stepper.c`` run a block of steps at a time from Python.

With native FMUs the Python loop of :meth:`ehsfmu.cosim.master.CoSimulation._step_loop`
costs about ten times the FMUs' own work (one ctypes call per FMI call, the interpreter
between them). ``stepper.c`` is the same loop in C; the master hands it a block of
steps and the sinks take the block as before. It is compiled on first use with the
system C compiler (``$CC``, ``cc`` or ``gcc``) into a per-user cache; without a compiler
the master keeps its Python loop. Where there is a compiler the library must build: sources
that do not compile (or a library that does not load) raise :class:`CompileError` with the
compiler's message, never a silent fall-back to the Python loop.

The compiled loop stops at a call that returns Discard, Error or Fatal; logged messages
are read after each block. FMUs that report a failure only through their log (pythonfmu's
binary without the project's status layer) need the Python loop, which reads the log
after every call: :func:`suits` says whether a set of FMUs may use this one.
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

__all__ = ["CompiledLoop", "CompileError", "find_compiler", "library", "suits"]

SOURCE = Path(__file__).resolve().parent / "stepper.c"
#: Compiled into the same library: the CSV text of rows (:mod:`ehsfmu.cosim.results`).
SOURCES = (SOURCE, SOURCE.parent / "rowtext.c")
FLAGS = ("-shared", "-fPIC", "-O2", "-std=c99", "-Wall", "-Wextra", "-Werror", "-ffp-contract=off",
         "-fno-fast-math")
_LIBRARY: list = []


class _Feed(ctypes.Structure):
    _fields_ = [("target", ctypes.c_size_t), ("source", ctypes.c_size_t), ("factor", ctypes.c_double),
                ("offset", ctypes.c_double)]


class _Instance(ctypes.Structure):
    _fields_ = [("fmi_version", ctypes.c_int), ("component", ctypes.c_void_p), ("do_step", ctypes.c_void_p),
                ("set_values", ctypes.c_void_p), ("get_values", ctypes.c_void_p),
                ("input_refs", ctypes.c_void_p), ("n_inputs", ctypes.c_size_t), ("first_input", ctypes.c_size_t),
                ("output_refs", ctypes.c_void_p), ("n_outputs", ctypes.c_size_t), ("first_output", ctypes.c_size_t),
                ("feeds", ctypes.POINTER(_Feed)), ("n_feeds", ctypes.c_size_t)]


class _Failure(ctypes.Structure):
    _fields_ = [("step", ctypes.c_long), ("instance", ctypes.c_int), ("call", ctypes.c_int),
                ("status", ctypes.c_int)]


CALLS = ("setReal", "doStep", "getReal")


def suits(descriptions) -> bool:
    """Whether FMUs with these model descriptions may run in the compiled loop (module docstring)."""
    return not any(str(d.generationTool or "").startswith("PythonFMU") for d in descriptions)


def find_compiler() -> str | None:
    """The system C compiler: ``$CC``, else ``cc``, else ``gcc``; None if there is none."""
    return os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")


class CompileError(RuntimeError):
    """The compiled loop did not build or load though a C compiler exists (the message holds the compiler's)."""


def library():
    """The compiled loop (compiled on first use), or None where there is no C compiler.

    ``EHSFMU_PYTHON_LOOP`` set also gives None (the Python loop, as asked).

    Raises
    ------
    CompileError
        Where a compiler exists but the sources do not compile with it, it cannot be run, or the
        library built does not load. The failure is kept: later calls raise it again.
    """
    if _LIBRARY:
        if isinstance(_LIBRARY[0], CompileError):
            raise _LIBRARY[0]
        return _LIBRARY[0]
    compiler = find_compiler()
    if compiler is None or os.environ.get("EHSFMU_PYTHON_LOOP") is not None:
        _LIBRARY.append(None)
        return None
    try:
        lib = _load(compiler)
    except CompileError as error:
        _LIBRARY.append(error)
        raise
    _LIBRARY.append(lib)
    return lib


def _load(compiler: str):
    """The library of :data:`SOURCES` built with ``compiler`` (from the cache if built before), loaded."""
    source = b"".join(path.read_bytes() for path in SOURCES)
    digest = hashlib.sha256(source + " ".join((compiler, *FLAGS)).encode()).hexdigest()[:16]
    cache = Path(tempfile.gettempdir()) / f"ehsfmu-{os.getuid() if hasattr(os, 'getuid') else 'user'}"
    path = cache / f"stepper-{digest}.so"
    if not path.is_file():
        _compile(compiler, cache, path, SOURCES)
    try:
        lib = ctypes.CDLL(str(path))
    except OSError as error:
        raise CompileError(f"the compiled step loop {path} does not load: {error}") from None
    lib.ehsfmu_step_block.restype = ctypes.c_long
    lib.ehsfmu_step_block.argtypes = [ctypes.POINTER(_Instance), ctypes.c_size_t, ctypes.c_int,
                                      ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p, ctypes.c_double,
                                      ctypes.c_double, ctypes.c_long, ctypes.c_long, ctypes.POINTER(_Failure)]
    lib.ehsfmu_rows_capacity.restype = ctypes.c_size_t
    lib.ehsfmu_rows_capacity.argtypes = [ctypes.c_size_t, ctypes.c_size_t]
    lib.ehsfmu_format_rows.restype = ctypes.c_size_t
    lib.ehsfmu_format_rows.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_size_t, ctypes.c_void_p,
                                       ctypes.c_void_p]
    return lib


def _compile(compiler: str, cache: Path, path: Path, sources) -> Path:
    """Compile ``sources`` with ``compiler`` into ``path``; :class:`CompileError` with its message if it fails."""
    cache.mkdir(parents=True, exist_ok=True)
    partial = path.with_suffix(f".{os.getpid()}.tmp")
    command = [compiler, *FLAGS, *map(str, sources), "-o", str(partial), "-lm"]
    try:
        run = subprocess.run(command, capture_output=True, text=True)
    except OSError as error:
        raise CompileError(f"the C compiler {compiler!r} cannot be run for the compiled step loop: {error}") from None
    if run.returncode != 0:
        partial.unlink(missing_ok=True)
        raise CompileError(f"the compiled step loop did not compile ({' '.join(command)}):\n"
                           f"{(run.stderr or run.stdout).strip()}")
    os.replace(partial, path)  # atomic: processes compiling at once all end with one good file
    return path


class CompiledLoop:
    """The loop's plan as C structs: instances in stepping order, their connections, the row and block.

    Parameters
    ----------
    plans : list of (instance, direct, scaled)
        As :meth:`ehsfmu.cosim.master.CoSimulation._initialize` returns them.
    """

    def __init__(self, lib, plans, gauss_seidel: bool, row, block):
        self.lib, self.row, self.block = lib, row, block
        self.instances = [instance for instance, _, _ in plans]
        self._keep = []  # every ctypes object the structs point to
        structs = (_Instance * len(plans))()
        for struct, (instance, direct, scaled) in zip(structs, plans):
            feeds = (_Feed * max(1, len(direct) + len(scaled)))(
                *[_Feed(t, s, 1.0, 0.0) for t, s in direct], *[_Feed(t, s, f, o) for t, s, f, o in scaled])
            self._keep += [feeds, instance]
            struct.fmi_version = 3 if instance.COUNTS_VALUES else 2
            struct.component = instance.component
            for field, function in (("do_step", instance._do_step), ("set_values", instance._set),
                                    ("get_values", instance._get)):
                setattr(struct, field, ctypes.cast(function, ctypes.c_void_p).value)
            struct.input_refs = ctypes.addressof(instance._input_refs)
            struct.n_inputs, struct.first_input = instance.n_in, instance.first_input
            struct.output_refs = ctypes.addressof(instance._output_refs)
            struct.n_outputs, struct.first_output = instance.n_out, instance.first_output
            struct.feeds, struct.n_feeds = feeds, len(direct) + len(scaled)
        self.structs = structs
        self.gauss_seidel = int(gauss_seidel)
        self.failure = _Failure()

    def run(self, t0: float, h: float, k_first: int, n_steps: int, first_row: int) -> int:
        """Steps ``k_first .. k_first + n_steps - 1`` into the block from row ``first_row``; the number done."""
        start = self.block.ctypes.data + first_row * self.block.strides[0]
        return self.lib.ehsfmu_step_block(self.structs, len(self.structs), self.gauss_seidel,
                                          self.row.ctypes.data, len(self.row), start, t0, h,
                                          k_first, n_steps, ctypes.byref(self.failure))

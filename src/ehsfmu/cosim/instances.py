"""FMU instances for the master: FMI 2.0 and 3.0 co-simulation behind one small interface.

The master moves values through one row buffer (a float64 numpy array): every
instance holds ctypes views of its inputs and outputs in that row, so that
``fmi2GetReal``/``fmi3GetFloat64`` write into it directly and the setters read from
it. In the step loop the FMI functions are called with every argument built once as a
ctypes object (the step's time and size are objects whose value is set per step),
through function pointers that declare no argument types: fmpy's wrappers, and even
its raw functions with their declared ``argtypes``, cost more per call than a native
FMU's own work.

Process-wide matters live here too: one extraction per FMU content (libraries are
never unloaded, see :func:`extracted`), the FMI 2.0 logger callbacks shared by all
instances, and :func:`exit_process`, the quick normal exit of a command.
"""
from __future__ import annotations

import ctypes
import os
import shutil
import sys
import tempfile
from pathlib import Path

__all__ = ["FmuInstance", "create_instance", "extracted", "exit_process", "fmus_loaded", "log_for",
           "shared_callbacks"]


class FmuInstance:
    """One FMU instance with ctypes views of its inputs and outputs in the master's row buffer.

    Subclasses give the FMI version's :meth:`create` (instantiate), :meth:`enter_initialization`
    and the loop's functions; :meth:`bind` prepares the loop's calls :meth:`set_inputs`,
    :meth:`get_outputs` and :meth:`do_step`, which return the FMI status.
    """

    #: Setter of a parameter by the FMI type of its variable, as an fmpy method name.
    SETTERS: dict[str, str] = {}
    #: The FMI functions of the step loop: doStep, the float setter and getter.
    LOOP_FUNCTIONS: tuple[str, str, str] = ()
    #: Whether the float setter and getter take the number of values after the values (FMI 3.0).
    COUNTS_VALUES = False

    def __init__(self, name, description, unzipped, input_refs, output_refs, row, first_input, first_output):
        self.name, self.description, self.unzipped = name, description, unzipped
        self.log = log_for(name)
        self.n_in, self.n_out = len(input_refs), len(output_refs)
        self.first_input, self.first_output = first_input, first_output
        self._input_refs = (ctypes.c_uint * self.n_in)(*input_refs)
        self._output_refs = (ctypes.c_uint * self.n_out)(*output_refs)
        # views into the row buffer: the getters write there, the setters read there
        self._inputs = (ctypes.c_double * self.n_in).from_buffer(row, first_input * 8)
        self._outputs = (ctypes.c_double * self.n_out).from_buffer(row, first_output * 8)
        self.fmu = None

    def _loop_functions(self, *names):
        """The FMU library's functions ``names`` without argument conversion (arguments are pre-built)."""
        library = ctypes.CDLL(self.fmu.dll._name)  # the loaded library again: a handle of our own
        return [getattr(library, name) for name in names]

    def bind(self) -> None:
        """Build the loop's calls: the functions and every argument as ctypes objects (once per instantiation)."""
        if getattr(self, "component", None) == self.fmu.component:
            return
        self.component = self.fmu.component
        component = ctypes.c_void_p(self.component)
        self._do_step, self._set, self._get = self._loop_functions(*self.LOOP_FUNCTIONS)
        self._time, self._step = ctypes.c_double(), ctypes.c_double()
        self._step_args = (component, self._time, self._step, *self._step_flags())

        def arguments(references, n, values):
            count = ctypes.c_size_t(n)
            return (component, references, count, values) + ((count,) if self.COUNTS_VALUES else ())

        self._set_args = arguments(self._input_refs, self.n_in, self._inputs)  # getting the inputs: the same
        self._get_args = arguments(self._output_refs, self.n_out, self._outputs)

    def set_inputs(self) -> int:
        return self._set(*self._set_args)

    def get_inputs(self) -> int:
        return self._get(*self._set_args)

    def get_outputs(self) -> int:
        return self._get(*self._get_args) if self.n_out else 0

    def do_step(self, t: float, h: float) -> int:
        self._time.value, self._step.value = t, h
        return self._do_step(*self._step_args)

    def set_parameter(self, variable, value) -> None:
        getattr(self.fmu, self.SETTERS[variable.type])([variable.valueReference], [value])

    def terminate_and_free(self) -> None:
        """End the instance; the library stays loaded (see :func:`extracted`)."""
        for call in (self.fmu.terminate, self._free):
            try:
                call()
            except Exception:
                pass

    def terminate(self) -> None:
        """End the run (fmi2Terminate / fmi3Terminate); the instance may be reset for another (raises on failure)."""
        self.fmu.terminate()

    def reset(self, t0: float, t_end: float) -> None:
        """Back to the state right after :meth:`create` (fmi2Reset / fmi3Reset) for a run from ``t0`` to ``t_end``.

        The logger callbacks route messages by instance name, and another system of the same
        process may have used the name since: this instance takes it back.
        """
        _LOGS[self.name] = self.log
        self.log.clear()
        path_before = list(sys.path)
        self.fmu.reset()
        sys.path[:] = [entry for entry in sys.path if entry in path_before]  # as in create (pythonfmu)
        self._set_up(t0, t_end)

    def _set_up(self, t0: float, t_end: float) -> None:
        """What follows instantiation before initialization mode (FMI 2.0: the experiment)."""


class Fmi2Instance(FmuInstance):
    SETTERS = {"Real": "setReal", "Integer": "setInteger", "Boolean": "setBoolean", "Enumeration": "setInteger"}
    LOOP_FUNCTIONS = ("fmi2DoStep", "fmi2SetReal", "fmi2GetReal")

    def _step_flags(self) -> tuple:
        return (ctypes.c_int(1),)  # noSetFMUStatePriorToCurrentPoint

    def create(self, t0: float, t_end: float) -> None:
        from fmpy.fmi2 import FMU2Slave

        description = self.description
        self.fmu = FMU2Slave(guid=description.guid, unzipDirectory=self.unzipped,
                             modelIdentifier=description.coSimulation.modelIdentifier, instanceName=self.name)
        path_before = list(sys.path)
        self.fmu.instantiate(loggingOn=True, callbacks=shared_callbacks())
        # pythonfmu puts the FMU's resources first on sys.path; left there, its embedded copy of
        # ehsfmu would shadow the installed package for every later import in this process
        # (and in processes spawned from it).
        sys.path[:] = [entry for entry in sys.path if entry in path_before]
        self._set_up(t0, t_end)

    def _set_up(self, t0: float, t_end: float) -> None:
        self.fmu.setupExperiment(startTime=t0, stopTime=t_end)

    def enter_initialization(self, t0: float, t_end: float) -> None:
        self.fmu.enterInitializationMode()

    def exit_initialization(self) -> None:
        self.fmu.exitInitializationMode()

    def _free(self) -> None:
        # not freeInstance(): that also unloads the library, see extracted()
        self.fmu.fmi2FreeInstance(self.fmu.component)


class Fmi3Instance(FmuInstance):
    SETTERS = {"Float64": "setFloat64", "Int32": "setInt32", "Boolean": "setBoolean", "Enumeration": "setInt64"}
    LOOP_FUNCTIONS = ("fmi3DoStep", "fmi3SetFloat64", "fmi3GetFloat64")
    COUNTS_VALUES = True

    def _step_flags(self) -> tuple:
        """noSetFMUStatePriorToCurrentPoint, then where doStep writes eventHandlingNeeded,
        terminateSimulation, earlyReturn and lastSuccessfulTime."""
        from fmpy.fmi3 import fmi3Boolean, fmi3Float64

        self._flags = [fmi3Boolean() for _ in range(3)]
        self._last = fmi3Float64()
        return (fmi3Boolean(True), *(ctypes.byref(f) for f in self._flags), ctypes.byref(self._last))

    def create(self, t0: float, t_end: float) -> None:
        from fmpy.fmi3 import FMU3Slave

        description = self.description
        self.fmu = FMU3Slave(guid=description.guid, unzipDirectory=self.unzipped,
                             modelIdentifier=description.coSimulation.modelIdentifier, instanceName=self.name)
        log = self.log

        def log_message(environment, status, category, message):
            log.append((status, category.decode(errors="replace") if category else "",
                        message.decode(errors="replace") if message else ""))

        self.fmu.instantiate(loggingOn=True, logMessage=log_message)

    def enter_initialization(self, t0: float, t_end: float) -> None:
        self.fmu.enterInitializationMode(startTime=t0, stopTime=t_end)

    def exit_initialization(self) -> None:
        self.fmu.exitInitializationMode()

    def _free(self) -> None:
        self.fmu.fmi3FreeInstance(self.fmu.component)


def create_instance(description, *args) -> FmuInstance:
    """The instance class of the FMU's FMI version."""
    major = str(description.fmiVersion).split(".")[0]
    return (Fmi3Instance if major == "3" else Fmi2Instance)(*args)


_LOGS: dict[str, list] = {}
_EXTRACTED: dict[str, str] = {}
_EXTRACT_ROOT: list[Path] = []
_CALLBACKS = None


def extracted(fmu_path: Path) -> str:
    """One extraction per FMU content for the whole process.

    The master never unloads an FMU's library: pythonfmu 0.7.0's binary leaves Python
    objects behind whose code lives in the library, so unloading it can corrupt the
    interpreter later. Reusing one path per FMU makes every instance share the one
    loaded copy. The folder is removed at the process's exit.
    """
    import atexit
    import hashlib

    from fmpy import extract

    digest = hashlib.sha256(Path(fmu_path).read_bytes()).hexdigest()
    if digest not in _EXTRACTED:
        if not _EXTRACT_ROOT or _EXTRACT_ROOT[0][0] != os.getpid():
            # a process of its own (a forked worker too): workers extracting into one folder at once
            # would overwrite a library another worker has loaded
            _EXTRACT_ROOT[:] = [(os.getpid(), Path(tempfile.mkdtemp(prefix="ehsfmu_fmus_")))]
            atexit.register(_remove_extracted, *_EXTRACT_ROOT[0])
        target = _EXTRACT_ROOT[0][1] / digest[:16]
        _EXTRACTED[digest] = extract(str(fmu_path), unzipdir=str(target))
    return _EXTRACTED[digest]


def _remove_extracted(owner: int, folder: Path) -> None:
    """At exit, the extraction folder of ``owner``: a forked child inherits the handler, not the folder."""
    if os.getpid() == owner:
        shutil.rmtree(folder, ignore_errors=True)


def log_for(instance_name: str) -> list:
    """A fresh message list for ``instance_name``, filled by the logger callbacks."""
    _LOGS[instance_name] = []
    return _LOGS[instance_name]


def fmus_loaded() -> bool:
    """Whether this process has loaded an FMU through the master."""
    return bool(_EXTRACTED)


def exit_process(status: int) -> None:
    """End the process with ``status``: the interpreter's normal exit, without its last garbage collection.

    Everything of a normal exit runs: the ``atexit`` handlers (the extracted FMUs are
    removed), the interpreter's finalization, the FMU libraries' exit handlers. Left out
    is the final collection of the objects still alive (frozen with ``gc.freeze``): the
    finalizers of those in reference cycles do not run (with ``os._exit`` none did), and
    that collection is most of the time a plain exit takes after a co-simulation. From
    the end of ``ehsfmu simulate`` (0.05 s of fig3 on the native package) to the end of
    its process, minimum and median of 16-24 runs in each of three sittings on a shared
    2-core machine: 0.03-0.05 and 0.07-0.08 s, against 0.13-0.17 and 0.22-0.26 s for a plain
    exit and 0.01-0.02 and 0.04-0.06 s for ``os._exit``, which skips every handler.
    Raises :class:`SystemExit`.
    """
    import gc

    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:  # a closed or broken stream: the exit goes on
            pass
    gc.freeze()
    sys.exit(status)


def shared_callbacks():
    """One set of FMI 2.0 callbacks for every instance: fmpy's native logger proxy keeps a
    single Python logger per process, so messages are routed by instance name."""
    global _CALLBACKS
    if _CALLBACKS is None:
        from ctypes import byref

        from fmpy import calloc, free
        from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
        from fmpy.logging import addLoggerProxy

        def logger(environment, instance_name, status, category, message):
            name = instance_name.decode(errors="replace") if instance_name else ""
            _LOGS.setdefault(name, []).append(
                (status, category.decode(errors="replace") if category else "",
                 message.decode(errors="replace") if message else ""))

        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(byref(callbacks))
        _CALLBACKS = callbacks
    return _CALLBACKS

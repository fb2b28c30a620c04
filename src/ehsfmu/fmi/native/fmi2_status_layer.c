/*
 * FMI 2.0 co-simulation layer between an importer and pythonfmu's binary.
 *
 * pythonfmu 0.7.0's binary cannot return fmi2Error or fmi2Discard on the slave's
 * request: a Python exception becomes fmi2Fatal (and leaves the interpreter's GIL
 * state unbalanced), everything else is fmi2OK, and a refused doStep is fmi2Discard
 * without a way to say why in the status. This layer is the FMU's binary
 * (binaries/linux64/<modelIdentifier>.so); it loads pythonfmu's binary from the same
 * folder (pythonfmu-export.so) and forwards every call to it, with three additions:
 *
 * 1. Status by log level. The slave logs through this layer, which records the
 *    worst status logged during a call; the call returns
 *        max(status returned by pythonfmu, worst status logged)
 *    which is what FMI 2.0 describes: fmi2Warning/fmi2Error/fmi2Discard are returned
 *    together with a message that says why. An adapter that logs at error level in
 *    exit_initialization_mode makes fmi2ExitInitializationMode return fmi2Error.
 * 2. Logging. Messages of status fmi2Warning or worse always reach the importer's
 *    logger; fmi2OK messages only with debug logging on (fmi2Instantiate's loggingOn,
 *    fmi2SetDebugLogging with its categories). pythonfmu itself runs with logging
 *    on so that nothing is lost before this filter.
 * 3. Hosts without Python. When no Python runtime is loaded in the process, the
 *    layer loads the libpython the FMU was built against (or $EHSFMU_LIBPYTHON; if
 *    the build's file is gone, the system's libpython of that version by its soname)
 *    and initializes it as the build environment's interpreter (or $EHSFMU_PYTHON;
 *    if that is gone too, Python's own prefix and PYTHONPATH apply), so that its
 *    site-packages (numpy) are found. No LD_PRELOAD, no PYTHONPATH.
 *
 * 4. Process exit. pythonfmu's binary keeps its interpreter state in a static
 *    std::shared_ptr that two of its own exit routines release: its C++ static
 *    destructor (registered with __cxa_atexit when the library loads) and an ELF
 *    destructor, onLibraryUnload, that assigns nullptr to it. dlclose would run the
 *    ELF destructor first and the static one after it (crtstuff's destructor, the first
 *    of the array and so the last run, calls __cxa_finalize): a safe order. But the
 *    library is never unloaded (its STB_GNU_UNIQUE symbols make it NODELETE), so both
 *    run at exit(), where glibc runs every __cxa_atexit handler first and the ELF
 *    destructors afterwards from _dl_fini: onLibraryUnload then releases a shared_ptr
 *    already destroyed, decrementing a use count inside the control block the
 *    destructor freed, i.e. malloc's free-list link of that chunk. A later free() that
 *    walks the list aborts ("free(): corrupted unsorted chunks"): in practice the
 *    close_units of numpy's bundled libgfortran, so only the FMUs that import numpy
 *    abort, but every pythonfmu FMU corrupts the heap this way. Right after loading
 *    pythonfmu's binary this layer therefore registers an exit handler that runs that
 *    binary's ELF destructors in the loader's order. Exit handlers run last registered
 *    first, so it runs before pythonfmu's static destructor: onLibraryUnload releases
 *    the live shared_ptr, then __cxa_finalize runs the static destructor on the empty
 *    one and unregisters it. When _dl_fini runs the same destructors again they find
 *    nothing left to do (onLibraryUnload assigns nullptr to an empty shared_ptr,
 *    crtstuff's destructor runs once). A host that unloads this layer runs the handler
 *    at its dlclose instead.
 *
 * The interpreter this layer starts in a host without Python is never finalized:
 * numpy cannot be initialized a second time in a process (a later instantiation would
 * fail), and at exit finalizing would only release memory the process gives back.
 *
 * After a discarded doStep, fmi2GetRealStatus(fmi2LastSuccessfulTime) returns the
 * step's start (nothing of the step was kept) and fmi2GetBooleanStatus(fmi2Terminated)
 * returns fmi2True, as the native harness does after every discard: the adapters
 * discard a step only when the model failed numerically (a chamber volume that vanishes,
 * which a shorter step only approaches; an overflow), so the FMU asks the importer to
 * end at the step's start (FMI 2.0 section 4.2.3) rather than to retry. A host that
 * retries anyway gets fmi2Error from the adapter for the same step from the same state.
 * The request holds until a step succeeds, an FMU state is set, or the instance is reset
 * or terminated.
 *
 * Build-time definitions: EHSFMU_LIBPYTHON (path of libpython), EHSFMU_LIBPYTHON_SONAME
 * (its soname), EHSFMU_PYTHON (path of the interpreter whose environment the FMU uses).
 * Compiled by ehsfmu.fmi.pythonfmu_edition.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <link.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <wchar.h>

#include "fmi2Functions.h"

#ifndef EHSFMU_LIBPYTHON
#define EHSFMU_LIBPYTHON "libpython3.11.so.1.0"
#endif
#ifndef EHSFMU_LIBPYTHON_SONAME
#define EHSFMU_LIBPYTHON_SONAME "libpython3.11.so.1.0"
#endif
#ifndef EHSFMU_PYTHON
#define EHSFMU_PYTHON ""
#endif
#define INNER_LIBRARY "pythonfmu-export.so"

/* The functions of pythonfmu's binary, resolved once per process. */
static struct {
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *freeInstance;
    fmi2SetDebugLoggingTYPE *setDebugLogging;
    fmi2SetupExperimentTYPE *setupExperiment;
    fmi2EnterInitializationModeTYPE *enterInitializationMode;
    fmi2ExitInitializationModeTYPE *exitInitializationMode;
    fmi2TerminateTYPE *terminate;
    fmi2ResetTYPE *reset;
    fmi2GetRealTYPE *getReal;
    fmi2GetIntegerTYPE *getInteger;
    fmi2GetBooleanTYPE *getBoolean;
    fmi2GetStringTYPE *getString;
    fmi2SetRealTYPE *setReal;
    fmi2SetIntegerTYPE *setInteger;
    fmi2SetBooleanTYPE *setBoolean;
    fmi2SetStringTYPE *setString;
    fmi2GetFMUstateTYPE *getFMUstate;
    fmi2SetFMUstateTYPE *setFMUstate;
    fmi2FreeFMUstateTYPE *freeFMUstate;
    fmi2SerializedFMUstateSizeTYPE *serializedFMUstateSize;
    fmi2SerializeFMUstateTYPE *serializeFMUstate;
    fmi2DeSerializeFMUstateTYPE *deSerializeFMUstate;
    fmi2GetDirectionalDerivativeTYPE *getDirectionalDerivative;
    fmi2SetRealInputDerivativesTYPE *setRealInputDerivatives;
    fmi2GetRealOutputDerivativesTYPE *getRealOutputDerivatives;
    fmi2DoStepTYPE *doStep;
    fmi2CancelStepTYPE *cancelStep;
    fmi2GetStatusTYPE *getStatus;
    fmi2GetRealStatusTYPE *getRealStatus;
    fmi2GetIntegerStatusTYPE *getIntegerStatus;
    fmi2GetBooleanStatusTYPE *getBooleanStatus;
    fmi2GetStringStatusTYPE *getStringStatus;
} inner;

static pthread_once_t load_once = PTHREAD_ONCE_INIT;
static char load_error[8192];

typedef struct {
    fmi2Component component;        /* pythonfmu's instance */
    fmi2CallbackFunctions host;     /* the importer's callbacks */
    fmi2CallbackFunctions own;      /* ours, handed to pythonfmu */
    fmi2Boolean logging_on;
    size_t n_categories;
    char **categories;              /* NULL: every category */
    fmi2Status worst_logged;        /* during the current call */
    fmi2Real last_successful_time;
    fmi2Boolean terminate_requested; /* since the last discarded doStep */
} Layer;

static void *resolve(void *library, const char *name)
{
    void *symbol = dlsym(library, name);
    if (symbol == NULL && load_error[0] == '\0') {
        snprintf(load_error, sizeof load_error, "%s not found in %s", name, INNER_LIBRARY);
    }
    return symbol;
}

/* Start the build environment's interpreter when the host has no Python (a C host). */
static int start_python(void)
{
    if (dlsym(RTLD_DEFAULT, "Py_IsInitialized") != NULL) {
        return 1;
    }
    const char *path = getenv("EHSFMU_LIBPYTHON");
    int chosen = path != NULL && path[0] != '\0';
    if (!chosen) {
        path = EHSFMU_LIBPYTHON;
    }
    void *runtime = dlopen(path, RTLD_NOW | RTLD_GLOBAL);
    if (runtime == NULL && !chosen) {
        /* The FMU moved to another machine: the system's libpython of the same version. */
        char first_error[2048];
        snprintf(first_error, sizeof first_error, "%s", dlerror());
        runtime = dlopen(EHSFMU_LIBPYTHON_SONAME, RTLD_NOW | RTLD_GLOBAL);
        if (runtime == NULL) {
            snprintf(load_error, sizeof load_error,
                     "no Python runtime in this process, and neither %s (%s) nor %s (%s) can be loaded; set "
                     "EHSFMU_LIBPYTHON to the path of a libpython3.11.so", path, first_error,
                     EHSFMU_LIBPYTHON_SONAME, dlerror());
            return 0;
        }
        path = EHSFMU_LIBPYTHON_SONAME;
    }
    if (runtime == NULL) {
        snprintf(load_error, sizeof load_error,
                 "no Python runtime in this process and %s cannot be loaded (%s); set EHSFMU_LIBPYTHON "
                 "to the path of a libpython3.11.so", path, dlerror());
        return 0;
    }
    int (*is_initialized)(void) = (int (*)(void))dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    void (*set_program_name)(const wchar_t *) = (void (*)(const wchar_t *))dlsym(RTLD_DEFAULT, "Py_SetProgramName");
    void (*initialize)(void) = (void (*)(void))dlsym(RTLD_DEFAULT, "Py_Initialize");
    void *(*save_thread)(void) = (void *(*)(void))dlsym(RTLD_DEFAULT, "PyEval_SaveThread");
    if (!is_initialized || !set_program_name || !initialize || !save_thread) {
        snprintf(load_error, sizeof load_error, "%s is not a Python 3 runtime", path);
        return 0;
    }
    if (!is_initialized()) {
        const char *python = getenv("EHSFMU_PYTHON");
        if (python == NULL || python[0] == '\0') {
            /* The build's interpreter, if it is still there; else Python's own prefix. */
            python = access(EHSFMU_PYTHON, X_OK) == 0 ? EHSFMU_PYTHON : "";
        }
        if (python[0] != '\0') {
            /* The interpreter finds its prefix (and a virtual environment's pyvenv.cfg)
               from the program name; it keeps a pointer to it, hence static. */
            static wchar_t program[4096];
            if (mbstowcs(program, python, sizeof program / sizeof program[0] - 1) != (size_t)-1) {
                set_program_name(program);
            }
        }
        initialize();
        /* pythonfmu takes the GIL with PyGILState_Ensure on every call. */
        save_thread();
    }
    return 1;
}

/* pythonfmu's binary, loaded once per process and never unloaded. */
static void *inner_library;

/* Runs pythonfmu's ELF destructors as dlclose would (the array from its end, then
   DT_FINI), before exit() reaches pythonfmu's C++ static destructor (point 4 above). */
static void finalize_inner(void)
{
    struct link_map *map = NULL;
    if (inner_library == NULL || dlinfo(inner_library, RTLD_DI_LINKMAP, &map) != 0 || map == NULL) {
        return;
    }
    ElfW(Addr) array = 0, fini = 0;
    size_t size = 0;
    for (const ElfW(Dyn) *entry = map->l_ld; entry->d_tag != DT_NULL; entry++) {
        /* the loader keeps these two unrelocated: it adds l_addr when it calls them */
        if (entry->d_tag == DT_FINI_ARRAY) {
            array = entry->d_un.d_ptr;
        } else if (entry->d_tag == DT_FINI_ARRAYSZ) {
            size = entry->d_un.d_val;
        } else if (entry->d_tag == DT_FINI) {
            fini = entry->d_un.d_ptr;
        }
    }
    if (array != 0) {
        void (*const *functions)(void) = (void (*const *)(void))(map->l_addr + array);
        for (size_t i = size / sizeof *functions; i-- > 0;) {
            functions[i]();
        }
    }
    if (fini != 0) {
        ((void (*)(void))(map->l_addr + fini))();
    }
}

static void load_inner(void)
{
    Dl_info self;
    if (!dladdr((void *)&load_inner, &self) || self.dli_fname == NULL) {
        snprintf(load_error, sizeof load_error, "cannot locate the FMU's binary folder");
        return;
    }
    if (!start_python()) {
        return;
    }
    char path[4096];
    const char *slash = strrchr(self.dli_fname, '/');
    int folder = slash ? (int)(slash - self.dli_fname) : 0;
    snprintf(path, sizeof path, "%.*s%s%s", folder, self.dli_fname, slash ? "/" : "", INNER_LIBRARY);
    /* RTLD_LOCAL: pythonfmu's binary exports the same fmi2* names as this layer;
       they are looked up in its handle only. */
    void *library = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (library == NULL) {
        snprintf(load_error, sizeof load_error, "cannot load %s: %s", path, dlerror());
        return;
    }
    /* after the dlopen, which registered pythonfmu's static destructor: ours runs first */
    inner_library = library;
    if (atexit(finalize_inner) != 0) {
        snprintf(load_error, sizeof load_error, "cannot register the exit handler of %s", path);
        return;
    }
    inner.instantiate = resolve(library, "fmi2Instantiate");
    inner.freeInstance = resolve(library, "fmi2FreeInstance");
    inner.setDebugLogging = resolve(library, "fmi2SetDebugLogging");
    inner.setupExperiment = resolve(library, "fmi2SetupExperiment");
    inner.enterInitializationMode = resolve(library, "fmi2EnterInitializationMode");
    inner.exitInitializationMode = resolve(library, "fmi2ExitInitializationMode");
    inner.terminate = resolve(library, "fmi2Terminate");
    inner.reset = resolve(library, "fmi2Reset");
    inner.getReal = resolve(library, "fmi2GetReal");
    inner.getInteger = resolve(library, "fmi2GetInteger");
    inner.getBoolean = resolve(library, "fmi2GetBoolean");
    inner.getString = resolve(library, "fmi2GetString");
    inner.setReal = resolve(library, "fmi2SetReal");
    inner.setInteger = resolve(library, "fmi2SetInteger");
    inner.setBoolean = resolve(library, "fmi2SetBoolean");
    inner.setString = resolve(library, "fmi2SetString");
    inner.getFMUstate = resolve(library, "fmi2GetFMUstate");
    inner.setFMUstate = resolve(library, "fmi2SetFMUstate");
    inner.freeFMUstate = resolve(library, "fmi2FreeFMUstate");
    inner.serializedFMUstateSize = resolve(library, "fmi2SerializedFMUstateSize");
    inner.serializeFMUstate = resolve(library, "fmi2SerializeFMUstate");
    inner.deSerializeFMUstate = resolve(library, "fmi2DeSerializeFMUstate");
    inner.getDirectionalDerivative = resolve(library, "fmi2GetDirectionalDerivative");
    inner.setRealInputDerivatives = resolve(library, "fmi2SetRealInputDerivatives");
    inner.getRealOutputDerivatives = resolve(library, "fmi2GetRealOutputDerivatives");
    inner.doStep = resolve(library, "fmi2DoStep");
    inner.cancelStep = resolve(library, "fmi2CancelStep");
    inner.getStatus = resolve(library, "fmi2GetStatus");
    inner.getRealStatus = resolve(library, "fmi2GetRealStatus");
    inner.getIntegerStatus = resolve(library, "fmi2GetIntegerStatus");
    inner.getBooleanStatus = resolve(library, "fmi2GetBooleanStatus");
    inner.getStringStatus = resolve(library, "fmi2GetStringStatus");
}

static int category_enabled(const Layer *layer, fmi2String category)
{
    if (!layer->logging_on) {
        return 0;
    }
    if (layer->categories == NULL) {
        return 1;
    }
    for (size_t i = 0; i < layer->n_categories; i++) {
        if (category != NULL && strcmp(layer->categories[i], category) == 0) {
            return 1;
        }
    }
    return 0;
}

static void layer_logger(fmi2ComponentEnvironment environment, fmi2String instance_name, fmi2Status status,
                         fmi2String category, fmi2String message, ...)
{
    Layer *layer = (Layer *)environment;
    if (status > layer->worst_logged) {
        layer->worst_logged = status;
    }
    if (layer->host.logger == NULL || (status < fmi2Warning && !category_enabled(layer, category))) {
        return;
    }
    char text[8192], escaped[2 * sizeof text];
    va_list args;
    va_start(args, message);
    vsnprintf(text, sizeof text, message ? message : "", args);
    va_end(args);
    /* FMI 2.0 lets the importer read the message as a printf format: '%' is doubled. */
    size_t n = 0;
    for (const char *c = text; *c; c++) {
        if (*c == '%') {
            escaped[n++] = '%';
        }
        escaped[n++] = *c;
    }
    escaped[n] = '\0';
    layer->host.logger(layer->host.componentEnvironment, instance_name, status, category, escaped);
}

static void host_error(const fmi2CallbackFunctions *functions, fmi2String instance_name, const char *message)
{
    if (functions != NULL && functions->logger != NULL) {
        functions->logger(functions->componentEnvironment, instance_name, fmi2Error, "logStatusError", message);
    }
}

/* Runs one forwarded call: status = max(returned, worst logged during the call). */
#define FORWARD(c, call)                                                        \
    do {                                                                        \
        Layer *layer_ = (Layer *)(c);                                           \
        if (layer_ == NULL) {                                                   \
            return fmi2Error;                                                   \
        }                                                                       \
        layer_->worst_logged = fmi2OK;                                          \
        fmi2Status status_ = (call);                                            \
        return status_ > layer_->worst_logged ? status_ : layer_->worst_logged; \
    } while (0)

#define INNER(c) (((Layer *)(c))->component)

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instance_name, fmi2Type type, fmi2String guid,
                              fmi2String resource_location, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean logging_on)
{
    pthread_once(&load_once, load_inner);
    if (load_error[0] != '\0') {
        host_error(functions, instance_name, load_error);
        return NULL;
    }
    if (functions == NULL) {
        return NULL;
    }
    Layer *layer = calloc(1, sizeof *layer);
    if (layer == NULL) {
        host_error(functions, instance_name, "out of memory");
        return NULL;
    }
    layer->host = *functions;
    layer->own = *functions;
    layer->own.logger = layer_logger;
    layer->own.componentEnvironment = layer;
    layer->logging_on = logging_on;
    layer->component = inner.instantiate(instance_name, type, guid, resource_location, &layer->own, visible,
                                         fmi2True);
    if (layer->component == NULL) {
        free(layer);
        return NULL;
    }
    return layer;
}

static void free_categories(Layer *layer)
{
    for (size_t i = 0; i < layer->n_categories; i++) {
        free(layer->categories[i]);
    }
    free(layer->categories);
    layer->categories = NULL;
    layer->n_categories = 0;
}

void fmi2FreeInstance(fmi2Component c)
{
    Layer *layer = (Layer *)c;
    if (layer == NULL) {
        return;
    }
    inner.freeInstance(layer->component);
    free_categories(layer);
    free(layer);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean logging_on, size_t n_categories,
                               const fmi2String categories[])
{
    Layer *layer = (Layer *)c;
    if (layer == NULL) {
        return fmi2Error;
    }
    free_categories(layer);
    layer->logging_on = logging_on;
    if (logging_on && n_categories > 0 && categories != NULL) {
        layer->categories = calloc(n_categories, sizeof *layer->categories);
        if (layer->categories == NULL) {
            return fmi2Error;
        }
        layer->n_categories = n_categories;
        for (size_t i = 0; i < n_categories; i++) {
            layer->categories[i] = strdup(categories[i] ? categories[i] : "");
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolerance_defined, fmi2Real tolerance,
                               fmi2Real start_time, fmi2Boolean stop_time_defined, fmi2Real stop_time)
{
    if (c != NULL) {
        ((Layer *)c)->last_successful_time = start_time;
    }
    FORWARD(c, inner.setupExperiment(INNER(c), tolerance_defined, tolerance, start_time, stop_time_defined,
                                     stop_time));
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { FORWARD(c, inner.enterInitializationMode(INNER(c))); }

fmi2Status fmi2ExitInitializationMode(fmi2Component c) { FORWARD(c, inner.exitInitializationMode(INNER(c))); }

fmi2Status fmi2Terminate(fmi2Component c)
{
    if (c != NULL) {
        ((Layer *)c)->terminate_requested = fmi2False;
    }
    FORWARD(c, inner.terminate(INNER(c)));
}

fmi2Status fmi2Reset(fmi2Component c)
{
    if (c != NULL) {
        ((Layer *)c)->terminate_requested = fmi2False;
        ((Layer *)c)->last_successful_time = 0.0;
    }
    FORWARD(c, inner.reset(INNER(c)));
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    FORWARD(c, inner.getReal(INNER(c), vr, nvr, value));
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    FORWARD(c, inner.getInteger(INNER(c), vr, nvr, value));
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    FORWARD(c, inner.getBoolean(INNER(c), vr, nvr, value));
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    FORWARD(c, inner.getString(INNER(c), vr, nvr, value));
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    FORWARD(c, inner.setReal(INNER(c), vr, nvr, value));
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    FORWARD(c, inner.setInteger(INNER(c), vr, nvr, value));
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    FORWARD(c, inner.setBoolean(INNER(c), vr, nvr, value));
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    FORWARD(c, inner.setString(INNER(c), vr, nvr, value));
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) { FORWARD(c, inner.getFMUstate(INNER(c), state)); }

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    /* another state: the step that failed from the former one may succeed from it */
    if (c != NULL) {
        ((Layer *)c)->terminate_requested = fmi2False;
    }
    FORWARD(c, inner.setFMUstate(INNER(c), state));
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) { FORWARD(c, inner.freeFMUstate(INNER(c), state)); }

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    FORWARD(c, inner.serializedFMUstateSize(INNER(c), state, size));
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size)
{
    FORWARD(c, inner.serializeFMUstate(INNER(c), state, bytes, size));
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state)
{
    FORWARD(c, inner.deSerializeFMUstate(INNER(c), bytes, size, state));
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference unknowns[], size_t n_unknowns,
                                        const fmi2ValueReference knowns[], size_t n_knowns,
                                        const fmi2Real seed[], fmi2Real sensitivity[])
{
    FORWARD(c, inner.getDirectionalDerivative(INNER(c), unknowns, n_unknowns, knowns, n_knowns, seed,
                                              sensitivity));
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    FORWARD(c, inner.setRealInputDerivatives(INNER(c), vr, nvr, order, value));
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    FORWARD(c, inner.getRealOutputDerivatives(INNER(c), vr, nvr, order, value));
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real current_communication_point, fmi2Real communication_step_size,
                      fmi2Boolean no_set_fmu_state_prior_to_current_point)
{
    Layer *layer = (Layer *)c;
    if (layer == NULL) {
        return fmi2Error;
    }
    layer->worst_logged = fmi2OK;
    fmi2Status status = inner.doStep(layer->component, current_communication_point, communication_step_size,
                                     no_set_fmu_state_prior_to_current_point);
    if (layer->worst_logged > status) {
        status = layer->worst_logged;
    }
    if (status <= fmi2Warning) {
        layer->last_successful_time = current_communication_point + communication_step_size;
        layer->terminate_requested = fmi2False;
    } else if (status == fmi2Discard) {
        /* the adapter discards only a step that starts at the FMU's time, and keeps nothing of it */
        layer->last_successful_time = current_communication_point;
        layer->terminate_requested = fmi2True;
    }
    /* fmi2Error: a refused step (the FMU's time is unchanged) or a failed one: as they were */
    return status;
}

fmi2Status fmi2CancelStep(fmi2Component c) { FORWARD(c, inner.cancelStep(INNER(c))); }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind kind, fmi2Status *value)
{
    FORWARD(c, inner.getStatus(INNER(c), kind, value));
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind kind, fmi2Real *value)
{
    Layer *layer = (Layer *)c;
    if (layer != NULL && kind == fmi2LastSuccessfulTime && value != NULL) {
        *value = layer->last_successful_time;
        return fmi2OK;
    }
    FORWARD(c, inner.getRealStatus(INNER(c), kind, value));
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind kind, fmi2Integer *value)
{
    FORWARD(c, inner.getIntegerStatus(INNER(c), kind, value));
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind kind, fmi2Boolean *value)
{
    Layer *layer = (Layer *)c;
    if (layer != NULL && kind == fmi2Terminated && value != NULL) {
        *value = layer->terminate_requested;
        return fmi2OK;
    }
    FORWARD(c, inner.getBooleanStatus(INNER(c), kind, value));
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind kind, fmi2String *value)
{
    FORWARD(c, inner.getStringStatus(INNER(c), kind, value));
}

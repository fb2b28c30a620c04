/* An FMI 2.0 host that ends as most importers do: it returns from main, so that the C runtime's
 * exit() runs every exit handler and every library destructor of the process, with or without
 * unloading the FMU's library first.
 *
 * usage: exit_host RUNS LIBRARY GUID RESOURCE_URI [dlclose]
 *   RUNS = 0: one run in this process: dlopen, instantiate, set up, initialize, 200 steps of 1e-4 s,
 *     terminate, free, dlclose with "dlclose", return from main. Exit status 0 only if every FMI call
 *     returned fmi2OK; a process that aborts in its exit (heap corruption) ends on a signal instead.
 *   RUNS > 0: that many runs, each in a fresh process (this program executed again with RUNS = 0),
 *     one after the other. Prints "runs R clean C" and, for every run that was not clean, how it
 *     ended; exit status 0 when all were clean. One program for many runs keeps a test fast: no
 *     Python process is started per run.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "fmi2Functions.h"

#define STEPS 200
#define STEP 1e-4

static void logger(fmi2ComponentEnvironment environment, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    (void)environment;
    (void)category;
    /* the message is not expanded as a format: only its text matters here */
    if (status > fmi2OK) fprintf(stderr, "[%s %d] %s\n", instance ? instance : "", (int)status, message);
}

/* dlsym returns an object pointer; POSIX guarantees it holds a function's address (copied, as ISO C
   has no conversion between the two) */
#define LOAD(name)                                                      \
    name##TYPE *name = NULL;                                            \
    {                                                                   \
        void *address = dlsym(library, #name);                          \
        if (address == NULL) {                                          \
            fprintf(stderr, "missing symbol %s\n", #name);              \
            return 3;                                                   \
        }                                                               \
        memcpy(&name, &address, sizeof name);                           \
    }

#define CHECK(call)                                                     \
    if ((call) != fmi2OK) {                                             \
        fprintf(stderr, "%s did not return fmi2OK\n", #call);           \
        return 5;                                                       \
    }

static int one_run(const char *path, const char *guid, const char *resources, int unload)
{
    void *library = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (library == NULL) {
        fprintf(stderr, "dlopen failed: %s\n", dlerror());
        return 3;
    }
    LOAD(fmi2Instantiate) LOAD(fmi2SetupExperiment) LOAD(fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationMode) LOAD(fmi2DoStep) LOAD(fmi2Terminate) LOAD(fmi2FreeInstance)
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("exit_host", fmi2CoSimulation, guid, resources, &callbacks, fmi2False,
                                      fmi2False);
    if (c == NULL) {
        fprintf(stderr, "fmi2Instantiate failed\n");
        return 4;
    }
    CHECK(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0))
    CHECK(fmi2EnterInitializationMode(c))
    CHECK(fmi2ExitInitializationMode(c))
    for (int k = 0; k < STEPS; k++) CHECK(fmi2DoStep(c, k * STEP, STEP, fmi2True))
    CHECK(fmi2Terminate(c))
    fmi2FreeInstance(c);
    if (unload && dlclose(library) != 0) {
        fprintf(stderr, "dlclose failed: %s\n", dlerror());
        return 6;
    }
    return 0; /* from main: exit() runs the exit handlers and the destructors */
}

static int many_runs(long runs, char **argv, int argc)
{
    long clean = 0;
    for (long r = 0; r < runs; r++) {
        fflush(stdout);
        pid_t child = fork();
        if (child < 0) {
            perror("fork");
            return 2;
        }
        if (child == 0) {
            char *args[7] = {argv[0], "0", argv[2], argv[3], argv[4], argc > 5 ? argv[5] : NULL, NULL};
            execv("/proc/self/exe", args);
            perror("execv");
            _exit(127); /* the forked copy of this process must not run its parent's exit */
        }
        int status = 0;
        if (waitpid(child, &status, 0) < 0) {
            perror("waitpid");
            return 2;
        }
        if (WIFEXITED(status) && WEXITSTATUS(status) == 0) {
            clean++;
        } else if (WIFSIGNALED(status)) {
            printf("run %ld: signal %d (%s)\n", r + 1, WTERMSIG(status), strsignal(WTERMSIG(status)));
        } else {
            printf("run %ld: exit status %d\n", r + 1, WEXITSTATUS(status));
        }
    }
    printf("runs %ld clean %ld\n", runs, clean);
    return clean == runs ? 0 : 1;
}

int main(int argc, char **argv)
{
    if (argc != 5 && !(argc == 6 && strcmp(argv[5], "dlclose") == 0)) {
        fprintf(stderr, "usage: %s RUNS LIBRARY GUID RESOURCE_URI [dlclose]\n", argv[0]);
        return 2;
    }
    long runs = strtol(argv[1], NULL, 10);
    if (runs > 0) return many_runs(runs, argv, argc);
    return one_run(argv[2], argv[3], argv[4], argc == 6);
}

/* A host without Python that frees its instance from its own exit handler, registered before it
 * loads the FMU, so that handler runs after the status shim's (atexit handlers run last
 * registered first): the shim has released pythonfmu's Python state by then.
 * Usage: late_free <shim .so> <resource URI> <GUID> <value reference of a real output>. */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi2Functions.h"

static void *lib;
#define F(name) ((name##TYPE *)dlsym(lib, #name))

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    va_list args;
    va_start(args, message);
    fprintf(stdout, "log %d: ", (int)status);
    vfprintf(stdout, message, args);
    fputc('\n', stdout);
    va_end(args);
    (void)env, (void)name, (void)category;
}

static fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
static fmi2Component instance;
static fmi2ValueReference output;
static const char *uri, *guid;

static void free_late(void) {
    double value = 0.0;
    int get = F(fmi2GetReal)(instance, &output, 1, &value);
    int step = F(fmi2DoStep)(instance, 0.1, 1e-3, fmi2True);
    int reset = F(fmi2Reset)(instance);
    fmi2Component again = F(fmi2Instantiate)("again", fmi2CoSimulation, guid, uri, &callbacks,
                                             fmi2False, fmi2False);
    printf("after the shim's exit handler: getReal %d doStep %d reset %d instantiate %s\n", get,
           step, reset, again ? "made" : "refused");
    F(fmi2FreeInstance)(instance);
    printf("freed\n");
    fflush(stdout);
}

int main(int argc, char **argv) {
    if (argc != 5) return 2;
    uri = argv[2];
    guid = argv[3];
    output = (fmi2ValueReference)strtoul(argv[4], NULL, 10);
    atexit(free_late);
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        printf("%s\n", dlerror());
        return 2;
    }
    instance = F(fmi2Instantiate)("late", fmi2CoSimulation, guid, uri, &callbacks, fmi2False,
                                  fmi2False);
    if (instance == NULL) return 2;
    F(fmi2SetupExperiment)(instance, fmi2False, 0.0, 0.0, fmi2False, 0.0);
    F(fmi2EnterInitializationMode)(instance);
    F(fmi2ExitInitializationMode)(instance);
    int errors = 0;
    double value = 0.0;
    for (int k = 0; k < 100; k++) {
        errors += F(fmi2GetReal)(instance, &output, 1, &value) != fmi2OK;
        errors += F(fmi2DoStep)(instance, k * 1e-3, 1e-3, fmi2True) != fmi2OK;
    }
    unsigned long (*direct_calls)(fmi2Component) =
        (unsigned long (*)(fmi2Component))dlsym(lib, "ehssDirectPathCalls");
    printf("stepped: errors %d, direct calls %lu\n", errors, direct_calls(instance));
    fflush(stdout);
    return 0;
}

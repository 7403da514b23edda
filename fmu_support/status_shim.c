/*
 * Status shim: the FMI 2.0 binary of every FMU of this project (Linux).
 *
 * pythonfmu's binary maps a Python exception to fmi2Fatal and frees the Python instance, so a
 * later call on that instance crashes the host; a Python slave can report nothing between OK
 * and Discard. This shim sits in front of it: it exports the FMI 2.0 functions, forwards each
 * to pythonfmu's binary (shipped beside it as <modelIdentifier>_pythonfmu.so), and returns the
 * worse of pythonfmu's status and the one the slave reported during the call through
 * ehss_report_status() (called from Python with ctypes, only when something is wrong). An
 * instance whose Python side died (fmi2Fatal) is not called again: every later call returns
 * fmi2Error, and freeing it does not touch the dead Python object.
 *
 * Logging: warnings and errors reach the host's logger whether or not it switched logging on
 * (as in the Modelica Reference-FMUs); other messages only when it did. pythonfmu is always
 * instantiated with logging on, and the shim filters.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2FunctionTypes.h"

#define EXPORT __attribute__((visibility("default")))

typedef struct {
    fmi2Component inner;
    int dead;
    int logging_on;                       /* what the host asked for */
    fmi2CallbackFunctions host;           /* the host's callbacks */
    fmi2CallbackFunctions to_pythonfmu;   /* ours, handed to pythonfmu */
} Instance;

/* A KeyboardInterrupt that the slave caught (it must not reach pythonfmu, which would make it
 * fmi2Fatal) is raised again in the host: the slave reports it during the call, and the shim
 * sets Python's interrupt flag once the call has returned, so the next Python code to run, the
 * host's own after this FMI call, sees it. Setting it from Python would raise it at once, in the
 * slave's own code. A host without a Python interpreter in the process has nothing to tell. */
static __thread int interrupt_reported = 0;

static void filter_log(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                       fmi2String category, fmi2String message, ...) {
    Instance *inst = (Instance *)env;
    char text[4096];
    va_list args;
    va_start(args, message);
    vsnprintf(text, sizeof text, message ? message : "", args);
    va_end(args);
    /* a KeyboardInterrupt that reached pythonfmu (at the entry of a Python method, before the
     * slave's own handler is active) is fmi2Fatal there: the instance dies, the interrupt is
     * still passed on */
    if (status == fmi2Fatal && strstr(text, "KeyboardInterrupt") != NULL) interrupt_reported = 1;
    if (inst == NULL || inst->host.logger == NULL) return;
    if (status < fmi2Warning && !inst->logging_on) return;
    inst->host.logger(inst->host.componentEnvironment, name, status, category, "%s", text);
}

static void *real_lib = NULL;
static __thread int *current_status = NULL;

EXPORT void ehss_report_status(int status) {
    if (current_status != NULL && status > *current_status) *current_status = status;
}

EXPORT void ehss_report_interrupt(void) {
    if (current_status != NULL) interrupt_reported = 1;
}

typedef void SetInterruptFn(void);

static void pass_on_interrupt(void) {
    if (!interrupt_reported) return;
    interrupt_reported = 0;
    SetInterruptFn *set_interrupt = (SetInterruptFn *)dlsym(RTLD_DEFAULT, "PyErr_SetInterrupt");
    if (set_interrupt != NULL) set_interrupt();
}

/* pythonfmu's binary (0.7) releases its global Python state twice at process exit: first the C++
 * static destructor of its shared_ptr, run by exit()'s handlers, then its destructor function
 * finalizePythonInterpreter, run later by the loader, which reads the pointer the first left
 * behind and decrements a reference count in the memory it freed (valgrind: "Invalid read ... in
 * finalizePythonInterpreter ... inside a block of size 128 free'd"). When that memory sits in one
 * of malloc's bins the write corrupts its list, and the process aborts with "corrupted
 * double-linked list" (exit status 134) after a successful run, now and then. Unloading cannot
 * reorder the two: the library has STB_GNU_UNIQUE symbols, so dlclose never unloads it. So the
 * shim calls finalizePythonInterpreter itself, from an atexit handler registered right after
 * loading the library: exit() runs it before that static destructor (handlers run last
 * registered first), and it also runs when the host unloads this shim. It empties the
 * shared_ptr, after which both the static destructor and the loader's second call find nothing
 * to release; an instance still alive keeps its own reference. */
typedef void FinalizeFn(void);

static void release_real(void) {
    void *lib = real_lib;
    real_lib = NULL;
    if (lib == NULL) return;
    FinalizeFn *finalize = (FinalizeFn *)dlsym(lib, "finalizePythonInterpreter");
    if (finalize != NULL) finalize();
    dlclose(lib);
}

static void *load_real(void) {
    if (real_lib != NULL) return real_lib;
    Dl_info info;
    if (!dladdr((void *)&load_real, &info) || info.dli_fname == NULL) return NULL;
    char path[4096];
    size_t n = strlen(info.dli_fname);
    if (n < 3 || n + 16 >= sizeof path) return NULL;
    memcpy(path, info.dli_fname, n - 3); /* strip ".so" */
    strcpy(path + n - 3, "_pythonfmu.so");
    real_lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (real_lib != NULL) atexit(release_real);
    return real_lib;
}

static void *sym(const char *name) {
    void *lib = load_real();
    return lib ? dlsym(lib, name) : NULL;
}

#define REAL(type, name) static type##TYPE *p_##name = NULL; \
    if (p_##name == NULL) p_##name = (type##TYPE *)sym(#name);

static fmi2Status worst(fmi2Status a, int b) { return b > (int)a ? (fmi2Status)b : a; }

/* Forward a status-returning call on an instance, merging the reported status. */
#define FORWARD(type, name, ...)                                          \
    Instance *inst = (Instance *)c;                                       \
    if (inst == NULL || inst->dead) return fmi2Error;                     \
    REAL(type, name)                                                      \
    if (p_##name == NULL) return fmi2Error;                               \
    int reported = fmi2OK;                                                \
    current_status = &reported;                                           \
    fmi2Status s = p_##name(inst->inner, __VA_ARGS__);                    \
    current_status = NULL;                                                \
    pass_on_interrupt();                                                  \
    if (s == fmi2Fatal) { inst->dead = 1; return fmi2Error; }             \
    return worst(s, reported);

#define FORWARD0(type, name)                                              \
    Instance *inst = (Instance *)c;                                       \
    if (inst == NULL || inst->dead) return fmi2Error;                     \
    REAL(type, name)                                                      \
    if (p_##name == NULL) return fmi2Error;                               \
    int reported = fmi2OK;                                                \
    current_status = &reported;                                           \
    fmi2Status s = p_##name(inst->inner);                                 \
    current_status = NULL;                                                \
    pass_on_interrupt();                                                  \
    if (s == fmi2Fatal) { inst->dead = 1; return fmi2Error; }             \
    return worst(s, reported);

EXPORT const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

EXPORT fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                                     fmi2String resources,
                                     const fmi2CallbackFunctions *callbacks,
                                     fmi2Boolean visible, fmi2Boolean loggingOn) {
    REAL(fmi2Instantiate, fmi2Instantiate)
    if (p_fmi2Instantiate == NULL) {
        if (callbacks && callbacks->logger)
            callbacks->logger(NULL, name, fmi2Error, "logStatusError",
                              "status shim: cannot load the pythonfmu binary beside it");
        return NULL;
    }
    if (callbacks == NULL) return NULL;
    Instance *inst = (Instance *)calloc(1, sizeof(Instance));
    if (inst == NULL) return NULL;
    inst->logging_on = loggingOn;
    inst->host = *callbacks;
    inst->to_pythonfmu = *callbacks;
    inst->to_pythonfmu.logger = filter_log;
    inst->to_pythonfmu.componentEnvironment = inst;
    inst->inner = p_fmi2Instantiate(name, type, guid, resources, &inst->to_pythonfmu, visible,
                                    fmi2True);
    if (inst->inner == NULL) {
        free(inst);
        return NULL;
    }
    return inst;
}

EXPORT void fmi2FreeInstance(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (inst == NULL) return;
    if (!inst->dead) {
        REAL(fmi2FreeInstance, fmi2FreeInstance)
        if (p_fmi2FreeInstance) p_fmi2FreeInstance(inst->inner);
    }
    free(inst);
}

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n,
                                      const fmi2String cats[]) {
    if (c != NULL) ((Instance *)c)->logging_on = on;
    fmi2Boolean always = fmi2True; /* pythonfmu keeps logging; filter_log applies `on` */
    FORWARD(fmi2SetDebugLogging, fmi2SetDebugLogging, always, n, cats)
}
EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol,
                                      fmi2Real start, fmi2Boolean stopDefined, fmi2Real stop) {
    FORWARD(fmi2SetupExperiment, fmi2SetupExperiment, tolDefined, tol, start, stopDefined, stop)
}
EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    FORWARD0(fmi2EnterInitializationMode, fmi2EnterInitializationMode)
}
EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    FORWARD0(fmi2ExitInitializationMode, fmi2ExitInitializationMode)
}
EXPORT fmi2Status fmi2Terminate(fmi2Component c) { FORWARD0(fmi2Terminate, fmi2Terminate) }
EXPORT fmi2Status fmi2Reset(fmi2Component c) { FORWARD0(fmi2Reset, fmi2Reset) }

EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                              fmi2Real v[]) {
    FORWARD(fmi2GetReal, fmi2GetReal, vr, n, v)
}
EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                 fmi2Integer v[]) {
    FORWARD(fmi2GetInteger, fmi2GetInteger, vr, n, v)
}
EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                 fmi2Boolean v[]) {
    FORWARD(fmi2GetBoolean, fmi2GetBoolean, vr, n, v)
}
EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                fmi2String v[]) {
    FORWARD(fmi2GetString, fmi2GetString, vr, n, v)
}
EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                              const fmi2Real v[]) {
    FORWARD(fmi2SetReal, fmi2SetReal, vr, n, v)
}
EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                 const fmi2Integer v[]) {
    FORWARD(fmi2SetInteger, fmi2SetInteger, vr, n, v)
}
EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                 const fmi2Boolean v[]) {
    FORWARD(fmi2SetBoolean, fmi2SetBoolean, vr, n, v)
}
EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                const fmi2String v[]) {
    FORWARD(fmi2SetString, fmi2SetString, vr, n, v)
}

EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    FORWARD(fmi2GetFMUstate, fmi2GetFMUstate, state)
}
EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    FORWARD(fmi2SetFMUstate, fmi2SetFMUstate, state)
}
EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    FORWARD(fmi2FreeFMUstate, fmi2FreeFMUstate, state)
}
EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    FORWARD(fmi2SerializedFMUstateSize, fmi2SerializedFMUstateSize, state, size)
}
EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[],
                                        size_t size) {
    FORWARD(fmi2SerializeFMUstate, fmi2SerializeFMUstate, state, bytes, size)
}
EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                          fmi2FMUstate *state) {
    FORWARD(fmi2DeSerializeFMUstate, fmi2DeSerializeFMUstate, bytes, size, state)
}
EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[],
                                               size_t nu, const fmi2ValueReference z[],
                                               size_t nz, const fmi2Real dv[], fmi2Real dz[]) {
    FORWARD(fmi2GetDirectionalDerivative, fmi2GetDirectionalDerivative, u, nu, z, nz, dv, dz)
}

EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                              size_t n, const fmi2Integer order[],
                                              const fmi2Real v[]) {
    FORWARD(fmi2SetRealInputDerivatives, fmi2SetRealInputDerivatives, vr, n, order, v)
}
EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                               size_t n, const fmi2Integer order[],
                                               fmi2Real v[]) {
    FORWARD(fmi2GetRealOutputDerivatives, fmi2GetRealOutputDerivatives, vr, n, order, v)
}
EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    FORWARD(fmi2DoStep, fmi2DoStep, t, h, noSetPrior)
}
EXPORT fmi2Status fmi2CancelStep(fmi2Component c) { FORWARD0(fmi2CancelStep, fmi2CancelStep) }
EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) {
    FORWARD(fmi2GetStatus, fmi2GetStatus, k, v)
}
EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) {
    FORWARD(fmi2GetRealStatus, fmi2GetRealStatus, k, v)
}
EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k,
                                       fmi2Integer *v) {
    FORWARD(fmi2GetIntegerStatus, fmi2GetIntegerStatus, k, v)
}
EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k,
                                       fmi2Boolean *v) {
    FORWARD(fmi2GetBooleanStatus, fmi2GetBooleanStatus, k, v)
}
EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) {
    FORWARD(fmi2GetStringStatus, fmi2GetStringStatus, k, v)
}

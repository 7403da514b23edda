/*
 * Status shim: the FMI 2.0 binary of every FMU of this project (Linux).
 *
 * pythonfmu's binary maps a Python exception to fmi2Fatal and frees the Python instance, so a
 * later call on that instance crashes the host; a Python slave can report nothing between OK
 * and Discard. This shim sits in front of it: it exports the FMI 2.0 functions, forwards each
 * to pythonfmu's binary (shipped beside it as <modelIdentifier>_pythonfmu.so), and returns the
 * worse of pythonfmu's status and the worst status the slave logged during the call (the slave
 * logs a sentence with fmi2Error when something is wrong; pythonfmu hands every message of a
 * call to the logger callback before the call returns, and the shim's callback is the one
 * pythonfmu holds, so the status reaches the shim copy and the instance that made the call). An
 * instance whose Python side died (fmi2Fatal) is not called again: every later call returns
 * fmi2Error, and freeing it does not touch the dead Python object.
 *
 * Before pythonfmu sees them, fmi2Instantiate checks what pythonfmu would crash on or ignore:
 * the resource location (every file URI form FMI 2.0 allows, decoded; anything else refused
 * with a message), the fmuGUID against the model description's GUID (resources/guid.txt,
 * written by ehss build), and the fmuType (Co-Simulation only). Serialized FMU states carry a header with their length
 * and a CRC-32, so a truncated or corrupted state is refused by fmi2DeSerializeFMUstate.
 *
 * The three calls of every communication step, fmi2SetReal, fmi2GetReal and fmi2DoStep, take a
 * direct path once the slave has named itself (direct_path.c): the shim calls the slave's
 * methods through the Python C API as pythonfmu would, with the same arguments, the same
 * statuses and the same messages, without pythonfmu's generic call path. Every other call, and
 * these three on an instance whose slave did not name itself, is forwarded.
 *
 * Logging: warnings and errors reach the host's logger whether or not it switched logging on
 * (as in the Modelica Reference-FMUs); other messages only when it did, and only in the
 * categories it asked for. pythonfmu is always instantiated with logging on for every
 * category, and the shim filters.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>

#include "direct_path.h"
#include "fmi2FunctionTypes.h"
#include "shim_checks.h"

#define EXPORT __attribute__((visibility("default")))
#define PATH_CAP 4096

typedef struct {
    fmi2Component inner;
    int dead;
    int in_call;                          /* a forwarded call runs: logged statuses count */
    int reported;                         /* the worst status logged during that call */
    int logging_on;                       /* what the host asked for */
    size_t n_categories;                  /* 0: every category */
    char **categories;
    char *name;
    fmi2CallbackFunctions host;           /* the host's callbacks */
    fmi2CallbackFunctions to_pythonfmu;   /* ours, handed to pythonfmu */
    DirectSlave direct;                   /* the direct path, once the slave named itself */
    int naming_open;                      /* the flush after fmi2Instantiate / fmi2Reset runs
                                             and no naming message came yet */
    int direct_stepped;                   /* a step ran on the direct path: the two below
                                             answer fmi2GetRealStatus / fmi2GetBooleanStatus */
    fmi2Real last_successful_time;        /* as pythonfmu keeps them (NaN before a step) */
    int wants_to_terminate;
} Instance;

static void vlog_to(const fmi2CallbackFunctions *cb, fmi2String name, fmi2Status status,
                    fmi2String category, const char *format, va_list args) {
    if (cb == NULL || cb->logger == NULL) return;
    char text[4096];
    vsnprintf(text, sizeof text, format ? format : "", args);
    cb->logger(cb->componentEnvironment, name ? name : "", status, category, "%s", text);
}

/* A message of the shim itself (always shown: it is an error or a warning). */
static void shim_log(const fmi2CallbackFunctions *cb, fmi2String name, fmi2Status status,
                     const char *format, ...) {
    va_list args;
    va_start(args, format);
    vlog_to(cb, name, status, status >= fmi2Error ? "logStatusError" : "logStatusWarning",
            format, args);
    va_end(args);
}

static int category_on(const Instance *inst, fmi2String category) {
    if (inst->n_categories == 0) return 1;
    for (size_t i = 0; i < inst->n_categories; i++)
        if (category != NULL && strcmp(inst->categories[i], category) == 0) return 1;
    return 0;
}

/* A KeyboardInterrupt that the slave caught (it must not reach pythonfmu, which would make it
 * fmi2Fatal) is raised again in the host: the slave logs it in the category INTERRUPT_CATEGORY
 * during the call, and the shim sets Python's interrupt flag once the call has returned, so the
 * next Python code to run, the host's own after this FMI call, sees it. Setting it from Python
 * would raise it at once, in the slave's own code. A host without a Python interpreter in the
 * process has nothing to tell. */
#define INTERRUPT_CATEGORY "ehssKeyboardInterrupt"
static __thread int interrupt_reported = 0;

typedef void SetInterruptFn(void);
static void *real_lib = NULL;

static void pass_on_interrupt(void) {
    if (!interrupt_reported) return;
    interrupt_reported = 0;
    SetInterruptFn *set_interrupt = (SetInterruptFn *)python_symbol(real_lib, "PyErr_SetInterrupt");
    if (set_interrupt != NULL) set_interrupt();
}

static void *load_real(void);
static void attach_direct(Instance *inst, const char *text);

/* A message of the slave, as plain text: pythonfmu passes the slave's message as the logger's
 * format with no arguments, so a '%' in it is text (as a format it would read arguments that
 * are not there); the direct path hands its messages on here too. */
static void filter_text(Instance *inst, fmi2String name, fmi2Status status,
                        fmi2String category, const char *text) {
    if (category != NULL && strcmp(category, DIRECT_PATH_CATEGORY) == 0) {
        if (inst != NULL) attach_direct(inst, text); /* the shim's own: never shown */
        return;
    }
    if (category != NULL && strcmp(category, INTERRUPT_CATEGORY) == 0) interrupt_reported = 1;
    /* a KeyboardInterrupt that reached pythonfmu (at the entry of a Python method, before the
     * slave's own handler is active) is fmi2Fatal there: the instance dies, the interrupt is
     * still passed on */
    if (status == fmi2Fatal && strstr(text, "KeyboardInterrupt") != NULL) interrupt_reported = 1;
    if (inst == NULL) return;
    if (inst->in_call && (int)status > inst->reported) inst->reported = (int)status;
    if (inst->host.logger == NULL) return;
    if (status < fmi2Warning && !(inst->logging_on && category_on(inst, category))) return;
    inst->host.logger(inst->host.componentEnvironment, name, status, category, "%s", text);
}

/* pythonfmu's logger callback. */
static void filter_log(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                       fmi2String category, fmi2String message, ...) {
    filter_text((Instance *)env, name, status, category, message ? message : "");
}

/* The direct path (direct_path.c). The slave names itself in DIRECT_PATH_CATEGORY when it is
 * created (fmu_support/slave.py: its id(), CPython's address of the object); pythonfmu hands
 * that message on at the call that flushes the slave's log right after fmi2Instantiate or
 * fmi2Reset (flush_slave_log), while it holds the slave, and from then on fmi2SetReal,
 * fmi2GetReal and fmi2DoStep call the slave's methods from here. Only the first naming message
 * of that flush is taken: one at any other time (the slave's code, or whatever it runs, logging
 * in that category) is dropped, so what the shim calls is the slave pythonfmu made. The
 * environment variable EHSS_DIRECT_PATH=0 keeps every call on pythonfmu's path. */
static void attach_direct(Instance *inst, const char *text) {
    if (!inst->naming_open) return;
    inst->naming_open = 0;
    const char *off = getenv("EHSS_DIRECT_PATH");
    if (off != NULL && strcmp(off, "0") == 0) return;
    char *end = NULL;
    unsigned long long address = strtoull(text, &end, 10);
    if (end == text || *end != '\0') return;
    if (direct_attach(&inst->direct, load_real(), address) != 0) direct_detach(&inst->direct);
}

/* A message of the slave's log queue, flushed by the direct path, as pythonfmu's logger hands
 * it on (the shim's own callback; the instance name is the one pythonfmu was given). */
static void direct_log(void *env, int status, const char *category, const char *message) {
    Instance *inst = (Instance *)env;
    filter_text(inst, inst->name, (fmi2Status)status, category, message);
}

/* The Python call of the direct path raised: what pythonfmu does then (the message logged with
 * fmi2Fatal, the instance's Python objects released), and the instance is dead for the host. */
static fmi2Status direct_fatal(Instance *inst, const char *message);

static void set_categories(Instance *inst, size_t n, const fmi2String cats[]) {
    for (size_t i = 0; i < inst->n_categories; i++) free(inst->categories[i]);
    free(inst->categories);
    inst->categories = NULL;
    inst->n_categories = 0;
    if (n == 0 || cats == NULL) return;
    inst->categories = (char **)calloc(n, sizeof(char *));
    if (inst->categories == NULL) return; /* out of memory: every category */
    for (size_t i = 0; i < n; i++)
        if (cats[i] != NULL) inst->categories[inst->n_categories++] = strdup(cats[i]);
}

static int python_released = 0; /* release_real ran: pythonfmu's Python state is gone */

/* An instance the shim may call pythonfmu (and Python) for. */
static int callable(const Instance *inst) {
    return inst != NULL && !inst->dead && !python_released;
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
 * to release. It also finalizes the interpreter, and an instance still alive does not keep it:
 * pythonfmu's fmi2Instantiate copies that shared_ptr's pointer, not the shared_ptr. So once the
 * handler has run, the shim calls neither pythonfmu nor Python again: fmi2FreeInstance (a host
 * that frees its instances from its own exit handler, registered before this one) frees only
 * the shim's memory, every other call returns fmi2Error and fmi2Instantiate refuses. */
typedef void FinalizeFn(void);

static void release_real(void) {
    void *lib = real_lib;
    real_lib = NULL;
    if (lib == NULL) return;
    FinalizeFn *finalize = (FinalizeFn *)dlsym(lib, "finalizePythonInterpreter");
    python_released = 1;
    if (finalize != NULL) finalize();
    dlclose(lib);
}

static void *load_real(void) {
    if (real_lib != NULL) return real_lib;
    if (python_released) return NULL;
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

/* Forward a status-returning call on an instance, merging the status logged during it. */
#define FORWARD_CALL(type, name, ...)                                     \
    Instance *inst = (Instance *)c;                                       \
    if (!callable(inst)) return fmi2Error;                                \
    REAL(type, name)                                                      \
    if (p_##name == NULL) return fmi2Error;                               \
    inst->reported = fmi2OK;                                              \
    inst->in_call = 1;                                                    \
    fmi2Status s = p_##name(__VA_ARGS__);                                 \
    inst->in_call = 0;                                                    \
    pass_on_interrupt();                                                  \
    if (s == fmi2Fatal) {                                                 \
        direct_detach(&inst->direct);                                     \
        inst->dead = 1;                                                   \
        return fmi2Error;                                                 \
    }                                                                     \
    return worst(s, inst->reported);

#define FORWARD(type, name, ...) FORWARD_CALL(type, name, inst->inner, __VA_ARGS__)
#define FORWARD0(type, name) FORWARD_CALL(type, name, inst->inner)

EXPORT const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

/* A call that only flushes the slave's log queue: fmi2GetReal of no variable (pythonfmu builds
 * an empty list, the slave returns one, nothing is set). The slave names itself while it is
 * created, a call that flushes nothing (fmi2Instantiate, fmi2Reset): flushing right after it
 * hands the name to the shim at once. It also keeps the queue empty when the host frees the
 * instance: pythonfmu frees its logger before the slave, whose destructor flushes the queue
 * into that freed logger (a crash when the queue holds a message). */
static fmi2Status flush_slave_log(Instance *inst) {
    REAL(fmi2GetReal, fmi2GetReal)
    if (p_fmi2GetReal == NULL) return fmi2Error;
    fmi2ValueReference none = 0;
    fmi2Real nothing = 0.0;
    return p_fmi2GetReal(inst->inner, &none, 0, &nothing);
}

static void free_instance(Instance *inst) {
    set_categories(inst, 0, NULL);
    free(inst->name);
    free(inst);
}

EXPORT fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                                     fmi2String resources,
                                     const fmi2CallbackFunctions *callbacks,
                                     fmi2Boolean visible, fmi2Boolean loggingOn) {
    if (callbacks == NULL) return NULL;
    if (name == NULL) {
        shim_log(callbacks, "", fmi2Error, "fmi2Instantiate: no instanceName was given");
        return NULL;
    }
    if (type != fmi2CoSimulation) {
        shim_log(callbacks, name, fmi2Error,
                 "fmi2Instantiate: fmuType %s refused: this FMU supports Co-Simulation only",
                 type == fmi2ModelExchange ? "fmi2ModelExchange" : "(unknown)");
        return NULL;
    }
    char folder[PATH_CAP], why[PATH_CAP + 256];
    if (resource_folder(resources, folder, sizeof folder, why, sizeof why) != 0) {
        shim_log(callbacks, name, fmi2Error, "fmi2Instantiate: resource location '%.1024s' "
                 "cannot be used: %s", resources ? resources : "(null)", why);
        return NULL;
    }
    if (check_guid(folder, guid, why, sizeof why) != 0) {
        shim_log(callbacks, name, fmi2Error, "fmi2Instantiate: %s", why);
        return NULL;
    }
    if (python_released) {
        shim_log(callbacks, name, fmi2Error, "fmi2Instantiate: refused: the process is exiting "
                 "(pythonfmu's Python interpreter has been finalized)");
        return NULL;
    }
    REAL(fmi2Instantiate, fmi2Instantiate)
    if (p_fmi2Instantiate == NULL) {
        shim_log(callbacks, name, fmi2Error,
                 "fmi2Instantiate: status shim: cannot load the pythonfmu binary beside it");
        return NULL;
    }
    Instance *inst = (Instance *)calloc(1, sizeof(Instance));
    if (inst == NULL) return NULL;
    inst->name = strdup(name);
    inst->logging_on = loggingOn;
    inst->last_successful_time = NAN;
    inst->host = *callbacks;
    inst->to_pythonfmu = *callbacks;
    inst->to_pythonfmu.logger = filter_log;
    inst->to_pythonfmu.componentEnvironment = inst;
    char location[PATH_CAP + 8];
    snprintf(location, sizeof location, "file://%s", folder); /* pythonfmu strips "file://" */
    inst->in_call = 1;
    inst->inner = p_fmi2Instantiate(name, type, guid, location, &inst->to_pythonfmu, visible,
                                    fmi2True);
    inst->naming_open = 1;
    fmi2Status flushed = inst->inner != NULL ? flush_slave_log(inst) : fmi2OK;
    inst->naming_open = 0;
    inst->in_call = 0;
    pass_on_interrupt();
    if (inst->inner == NULL) {
        free_instance(inst);
        return NULL;
    }
    if (flushed == fmi2Fatal) { /* the slave died at once: as a failed instantiation */
        direct_detach(&inst->direct);
        free_instance(inst);
        return NULL;
    }
    return inst;
}

EXPORT void fmi2FreeInstance(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (inst == NULL) return;
    if (!inst->dead && !python_released) {
        direct_detach(&inst->direct);
        REAL(fmi2FreeInstance, fmi2FreeInstance)
        if (p_fmi2FreeInstance) p_fmi2FreeInstance(inst->inner);
    }
    free_instance(inst);
}

static fmi2Status direct_fatal(Instance *inst, const char *message) {
    inst->in_call = 0;
    filter_text(inst, inst->name, fmi2Fatal, NULL, message);
    pass_on_interrupt();
    inst->dead = 1;
    /* pythonfmu releases the slave when its call raises; here it has not run, so freeing its
     * instance does it (the shim never calls a dead instance again) */
    REAL(fmi2FreeInstance, fmi2FreeInstance)
    if (p_fmi2FreeInstance) p_fmi2FreeInstance(inst->inner);
    return fmi2Error;
}

/* How many calls the direct path made on this instance (for tests; 0 when it is not taken). */
EXPORT unsigned long ehssDirectPathCalls(fmi2Component c) {
    return c == NULL ? 0 : ((Instance *)c)->direct.calls;
}

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n,
                                      const fmi2String cats[]) {
    if (c != NULL) {
        ((Instance *)c)->logging_on = on;
        set_categories((Instance *)c, n, cats);
    }
    /* pythonfmu logs everything, so the slave's statuses reach filter_text, which applies these */
    fmi2Boolean always = fmi2True;
    FORWARD(fmi2SetDebugLogging, fmi2SetDebugLogging, always, 0, NULL)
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
static fmi2Status forward_reset(fmi2Component c) { FORWARD0(fmi2Reset, fmi2Reset) }

EXPORT fmi2Status fmi2Reset(fmi2Component c) {
    /* pythonfmu makes a new slave, which names itself: flushed at once */
    Instance *inst = (Instance *)c;
    if (!callable(inst)) return fmi2Error;
    direct_detach(&inst->direct);
    fmi2Status s = forward_reset(c);
    if (inst->dead) return s;
    inst->in_call = 1;
    inst->naming_open = 1;
    fmi2Status flushed = flush_slave_log(inst);
    inst->naming_open = 0;
    inst->in_call = 0;
    pass_on_interrupt();
    if (flushed == fmi2Fatal) {
        direct_detach(&inst->direct);
        inst->dead = 1;
        return fmi2Error;
    }
    return worst(s, inst->reported);
}

/* The hot calls on the direct path: the same bracket as FORWARD_CALL around the slave's
 * method (status merged, interrupt passed on, a Python exception fatal). */
#define DIRECT_CALL(call)                                                              \
    char fatal[4096];                                                                  \
    inst->reported = fmi2OK;                                                           \
    inst->in_call = 1;                                                                 \
    int raised = call;                                                                 \
    if (raised) return direct_fatal(inst, fatal);                                      \
    inst->in_call = 0;                                                                 \
    pass_on_interrupt();

static fmi2Status forward_get_real(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                   fmi2Real v[]) {
    FORWARD(fmi2GetReal, fmi2GetReal, vr, n, v)
}
EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                              fmi2Real v[]) {
    Instance *inst = (Instance *)c;
    if (callable(inst) && inst->direct.self != NULL) {
        DIRECT_CALL(direct_get_real(&inst->direct, vr, n, v, direct_log, inst, fatal,
                                    sizeof fatal))
        return worst(fmi2OK, inst->reported);
    }
    return forward_get_real(c, vr, n, v);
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
static fmi2Status forward_set_real(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                   const fmi2Real v[]) {
    FORWARD(fmi2SetReal, fmi2SetReal, vr, n, v)
}
EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                              const fmi2Real v[]) {
    Instance *inst = (Instance *)c;
    if (callable(inst) && inst->direct.self != NULL) {
        DIRECT_CALL(direct_set_real(&inst->direct, vr, n, v, direct_log, inst, fatal,
                                    sizeof fatal))
        return worst(fmi2OK, inst->reported);
    }
    return forward_set_real(c, vr, n, v);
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
/* A serialized FMU state: an 8-byte magic, the length of pythonfmu's serialized bytes (8 bytes,
 * little-endian) and their CRC-32 (4 bytes, little-endian), then those bytes. */
#define STATE_MAGIC "ehss-st1"
#define STATE_HEADER 20

static void put_le(unsigned char *p, uint64_t v, int n) {
    for (int i = 0; i < n; i++) p[i] = (unsigned char)(v >> (8 * i));
}
static uint64_t get_le(const unsigned char *p, int n) {
    uint64_t v = 0;
    for (int i = n - 1; i >= 0; i--) v = (v << 8) | p[i];
    return v;
}

static fmi2Status inner_state_size(fmi2Component c, fmi2FMUstate state, size_t *size) {
    FORWARD(fmi2SerializedFMUstateSize, fmi2SerializedFMUstateSize, state, size)
}
static fmi2Status inner_serialize(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[],
                                  size_t size) {
    FORWARD(fmi2SerializeFMUstate, fmi2SerializeFMUstate, state, bytes, size)
}
static fmi2Status inner_deserialize(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                    fmi2FMUstate *state) {
    FORWARD(fmi2DeSerializeFMUstate, fmi2DeSerializeFMUstate, bytes, size, state)
}

EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    if (size == NULL) return fmi2Error;
    fmi2Status s = inner_state_size(c, state, size);
    if (s <= fmi2Warning) *size += STATE_HEADER;
    return s;
}

EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[],
                                        size_t size) {
    Instance *inst = (Instance *)c;
    size_t inner = 0;
    fmi2Status s = inner_state_size(c, state, &inner);
    if (s > fmi2Warning) return s;
    if (bytes == NULL || size < inner + STATE_HEADER) {
        shim_log(&inst->host, inst->name, fmi2Error,
                 "fmi2SerializeFMUstate: the buffer of %zu bytes is smaller than the state "
                 "(%zu bytes, as fmi2SerializedFMUstateSize says)", size, inner + STATE_HEADER);
        return fmi2Error;
    }
    unsigned char *out = (unsigned char *)bytes;
    fmi2Status t = inner_serialize(c, state, bytes + STATE_HEADER, inner);
    if (t > fmi2Warning) return t;
    memcpy(out, STATE_MAGIC, 8);
    put_le(out + 8, inner, 8);
    put_le(out + 16, crc32_of(out + STATE_HEADER, inner), 4);
    return worst(s, t);
}

EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                          fmi2FMUstate *state) {
    Instance *inst = (Instance *)c;
    if (!callable(inst)) return fmi2Error;
    const unsigned char *in = (const unsigned char *)bytes;
    const char *why = NULL;
    uint64_t inner = 0;
    if (in == NULL || size < STATE_HEADER || memcmp(in, STATE_MAGIC, 8) != 0)
        why = "it is not a serialized state of this FMU (no ehss-st1 header)";
    else if ((inner = get_le(in + 8, 8)) > size - STATE_HEADER)
        why = "it is shorter than its header says (truncated)";
    else if (get_le(in + 16, 4) != crc32_of(in + STATE_HEADER, (size_t)inner))
        why = "its CRC-32 does not match its content (corrupted)";
    if (why != NULL) {
        shim_log(&inst->host, inst->name, fmi2Error, "fmi2DeSerializeFMUstate: refused: %s", why);
        return fmi2Error;
    }
    return inner_deserialize(c, bytes + STATE_HEADER, (size_t)inner, state);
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
/* pythonfmu's bookkeeping of a step, for fmi2GetRealStatus / fmi2GetBooleanStatus */
static void track_step(Instance *inst, fmi2Status pythonfmu_status, fmi2Real t, fmi2Real h) {
    if (pythonfmu_status == fmi2OK) {
        inst->last_successful_time = t + h;
    } else if (pythonfmu_status == fmi2Discard) {
        inst->last_successful_time = t;
        inst->wants_to_terminate = 1;
    }
}

static fmi2Status forward_do_step(Instance *inst, fmi2Real t, fmi2Real h, fmi2Boolean prior) {
    REAL(fmi2DoStep, fmi2DoStep)
    if (p_fmi2DoStep == NULL) return fmi2Error;
    inst->reported = fmi2OK;
    inst->in_call = 1;
    fmi2Status s = p_fmi2DoStep(inst->inner, t, h, prior);
    inst->in_call = 0;
    pass_on_interrupt();
    if (s == fmi2Fatal) {
        direct_detach(&inst->direct);
        inst->dead = 1;
        return fmi2Error;
    }
    track_step(inst, s, t, h);
    return worst(s, inst->reported);
}

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Instance *inst = (Instance *)c;
    if (!callable(inst)) return fmi2Error;
    if (inst->direct.self == NULL) return forward_do_step(inst, t, h, noSetPrior);
    int ok = 0;
    DIRECT_CALL(direct_do_step(&inst->direct, t, h, &ok, direct_log, inst, fatal, sizeof fatal))
    fmi2Status s = ok ? fmi2OK : fmi2Discard;
    track_step(inst, s, t, h);
    inst->direct_stepped = 1;
    return worst(s, inst->reported);
}
EXPORT fmi2Status fmi2CancelStep(fmi2Component c) { FORWARD0(fmi2CancelStep, fmi2CancelStep) }
EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) {
    FORWARD(fmi2GetStatus, fmi2GetStatus, k, v)
}
static fmi2Status forward_real_status(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) {
    FORWARD(fmi2GetRealStatus, fmi2GetRealStatus, k, v)
}
EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) {
    const Instance *inst = (const Instance *)c;
    if (callable(inst) && inst->direct_stepped && k == fmi2LastSuccessfulTime) {
        if (v == NULL) return fmi2Error;
        *v = inst->last_successful_time; /* pythonfmu's copy missed the direct steps */
        return fmi2OK;
    }
    return forward_real_status(c, k, v);
}
EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k,
                                       fmi2Integer *v) {
    FORWARD(fmi2GetIntegerStatus, fmi2GetIntegerStatus, k, v)
}
static fmi2Status forward_boolean_status(fmi2Component c, const fmi2StatusKind k,
                                         fmi2Boolean *v) {
    FORWARD(fmi2GetBooleanStatus, fmi2GetBooleanStatus, k, v)
}
EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k,
                                       fmi2Boolean *v) {
    const Instance *inst = (const Instance *)c;
    if (callable(inst) && inst->direct_stepped && k == fmi2Terminated) {
        if (v == NULL) return fmi2Error;
        *v = inst->wants_to_terminate ? fmi2True : fmi2False;
        return fmi2OK;
    }
    return forward_boolean_status(c, k, v);
}
EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) {
    FORWARD(fmi2GetStringStatus, fmi2GetStringStatus, k, v)
}

/* The status shim's direct path (direct_path.c): fmi2SetReal, fmi2GetReal and fmi2DoStep call
 * the Python slave's methods through the Python C API, as pythonfmu's binary does, without its
 * generic call path. Every Python object here is an opaque pointer: the C API is resolved at
 * run time (the shim is not linked against a libpython). */
#ifndef EHSS_DIRECT_PATH_H
#define EHSS_DIRECT_PATH_H

#include <stddef.h>

/* The log category in which the slave (fmu_support/slave.py) names itself to the shim. */
#define DIRECT_PATH_CATEGORY "ehssDirectPath"

/* A message of the slave's log queue, handed on as pythonfmu hands it on (category NULL when
 * the slave gave none). */
typedef void DirectLogFn(void *env, int status, const char *category, const char *message);

typedef struct {
    void *self;                       /* the slave: a strong reference, NULL when not attached */
    void *set_real, *get_real, *do_step; /* its bound methods */
    void *queue;                      /* its log queue (the list pythonfmu flushes) */
    unsigned *set_vr, *get_vr;        /* the last value references set and read ... */
    size_t set_n, get_n;
    void *set_list, *get_list;        /* ... and the Python lists of them */
    unsigned long calls;              /* calls taken by the direct path */
} DirectSlave;

/* The Python C API function `name`: from pythonfmu's library `lib` (and its dependencies) when
 * that has the C API, else from the process; every function from the same place. */
void *python_symbol(void *lib, const char *name);

/* 1 when every C API function the direct path calls is found (python_symbol); resolved once. */
int direct_api_available(void *lib);

/* Attach to the slave whose address (CPython's id()) is `address`: a reference to it, its
 * bound methods and its log queue. Must run while the slave is alive (during a call of
 * pythonfmu's that flushes its log). 0 on success; -1 leaves `d` detached. */
int direct_attach(DirectSlave *d, void *lib, unsigned long long address);

/* Drop every reference (taking the GIL); `d` is detached afterwards. */
void direct_detach(DirectSlave *d);

/* The three calls. Each returns 0, or -1 when the Python call raised: then, as pythonfmu does,
 * the log queue has been flushed, the exception's text is in `fatal` ("Fatal py exception
 * encountered: ..."), the references are dropped and the caller treats it as fmi2Fatal. */
int direct_set_real(DirectSlave *d, const unsigned vr[], size_t n, const double v[],
                    DirectLogFn *log, void *env, char *fatal, size_t cap);
int direct_get_real(DirectSlave *d, const unsigned vr[], size_t n, double v[],
                    DirectLogFn *log, void *env, char *fatal, size_t cap);
/* *ok: the truth of do_step's result (pythonfmu: fmi2OK when true, else fmi2Discard). */
int direct_do_step(DirectSlave *d, double t, double h, int *ok, DirectLogFn *log, void *env,
                   char *fatal, size_t cap);

#endif

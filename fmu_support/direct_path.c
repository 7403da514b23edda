/*
 * The status shim's direct path for the three calls of every communication step.
 *
 * pythonfmu 0.7's binary (PySlaveInstance.cpp) makes each FMI call on the Python slave the same
 * way: take the GIL (PyGILState_Ensure), build a Python list of the value references (one int
 * per value, `Py_BuildValue("i", vr)`) and of the values (`Py_BuildValue("d", v)`), look the
 * method up by name and call it (`PyObject_CallMethod`), read the result (PyFloat_AsDouble per
 * item of get_real's list; PyObject_IsTrue of do_step's), then flush the slave's log queue
 * (three attribute-name strings built per call, each queued message's msg / category / status
 * handed to the logger, the queue emptied with PyList_SetSlice) and release the GIL. A Python
 * exception is fatal: the queue is flushed, the message "Fatal py exception encountered:
 * <what>\n<repr of the exception>" is logged with fmi2Fatal and the call returns fmi2Fatal.
 *
 * The direct path makes the same Python calls with the same arguments (the same methods,
 * set_real / get_real / do_step, lists of Python ints and floats built from the same C values),
 * reads the results with the same functions and flushes the same queue into the same logger,
 * so the slave sees and does exactly what it does behind pythonfmu; it only skips what is the
 * same every call: the bound methods are looked up once, the list of value references is kept
 * while the host passes the same ones (a host sends the same list every step), and the queue
 * is only walked when it holds a message.
 *
 * The C API is looked up with dlsym in one place (python_symbol): pythonfmu's library (and so
 * the libpython it depends on) when it has the C API, else the process (a Python host, or a
 * host that preloads libpython, docs/hosts.md), never some functions from one and some from
 * the other; if any function is missing there is no direct path.
 */
#define _GNU_SOURCE
#include "direct_path.h"

#include <dlfcn.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void PyObj;

static struct {
    int (*GILState_Ensure)(void);
    void (*GILState_Release)(int);
    void (*IncRef)(PyObj *);
    void (*DecRef)(PyObj *);
    PyObj *(*GetAttrString)(PyObj *, const char *);
    PyObj *(*CallFunctionObjArgs)(PyObj *, ...);
    PyObj *(*List_New)(long);
    int (*List_SetItem)(PyObj *, long, PyObj *);
    PyObj *(*List_GetItem)(PyObj *, long);
    long (*List_Size)(PyObj *);
    int (*List_SetSlice)(PyObj *, long, long, PyObj *);
    PyObj *(*Long_FromLong)(long);
    long (*Long_AsLong)(PyObj *);
    PyObj *(*Float_FromDouble)(double);
    double (*Float_AsDouble)(PyObj *);
    int (*IsTrue)(PyObj *);
    PyObj *(*Err_Occurred)(void);
    void (*Err_Fetch)(PyObj **, PyObj **, PyObj **);
    void (*Err_Clear)(void);
    PyObj *(*Repr)(PyObj *);
    PyObj *(*Unicode_AsEncodedString)(PyObj *, const char *, const char *);
    char *(*Bytes_AsString)(PyObj *);
    PyObj *None;
} py;

static int api_state = 0; /* 0: not looked up yet, 1: complete, -1: something is missing */

void *python_symbol(void *lib, const char *name) {
    void *source = lib != NULL && dlsym(lib, "PyGILState_Ensure") != NULL ? lib : RTLD_DEFAULT;
    return dlsym(source, name);
}

int direct_api_available(void *lib) {
    if (api_state != 0) return api_state == 1;
    struct { void **slot; const char *name; } table[] = {
        {(void **)&py.GILState_Ensure, "PyGILState_Ensure"},
        {(void **)&py.GILState_Release, "PyGILState_Release"},
        {(void **)&py.IncRef, "Py_IncRef"},
        {(void **)&py.DecRef, "Py_DecRef"},
        {(void **)&py.GetAttrString, "PyObject_GetAttrString"},
        {(void **)&py.CallFunctionObjArgs, "PyObject_CallFunctionObjArgs"},
        {(void **)&py.List_New, "PyList_New"},
        {(void **)&py.List_SetItem, "PyList_SetItem"},
        {(void **)&py.List_GetItem, "PyList_GetItem"},
        {(void **)&py.List_Size, "PyList_Size"},
        {(void **)&py.List_SetSlice, "PyList_SetSlice"},
        {(void **)&py.Long_FromLong, "PyLong_FromLong"},
        {(void **)&py.Long_AsLong, "PyLong_AsLong"},
        {(void **)&py.Float_FromDouble, "PyFloat_FromDouble"},
        {(void **)&py.Float_AsDouble, "PyFloat_AsDouble"},
        {(void **)&py.IsTrue, "PyObject_IsTrue"},
        {(void **)&py.Err_Occurred, "PyErr_Occurred"},
        {(void **)&py.Err_Fetch, "PyErr_Fetch"},
        {(void **)&py.Err_Clear, "PyErr_Clear"},
        {(void **)&py.Repr, "PyObject_Repr"},
        {(void **)&py.Unicode_AsEncodedString, "PyUnicode_AsEncodedString"},
        {(void **)&py.Bytes_AsString, "PyBytes_AsString"},
        {(void **)&py.None, "_Py_NoneStruct"},
    };
    for (size_t i = 0; i < sizeof table / sizeof table[0]; i++) {
        *table[i].slot = python_symbol(lib, table[i].name);
        if (*table[i].slot == NULL) {
            api_state = -1;
            return 0;
        }
    }
    api_state = 1;
    return 1;
}

static void drop(PyObj **p) {
    if (*p != NULL) py.DecRef(*p);
    *p = NULL;
}

/* Under the GIL. */
static void release_all(DirectSlave *d) {
    drop(&d->set_real);
    drop(&d->get_real);
    drop(&d->do_step);
    drop(&d->queue);
    drop(&d->set_list);
    drop(&d->get_list);
    drop(&d->self);
    free(d->set_vr);
    free(d->get_vr);
    d->set_vr = d->get_vr = NULL;
    d->set_n = d->get_n = 0;
}

int direct_attach(DirectSlave *d, void *lib, unsigned long long address) {
    if (address == 0 || !direct_api_available(lib)) return -1;
    int gil = py.GILState_Ensure();
    release_all(d);
    PyObj *self = (PyObj *)(uintptr_t)address;
    py.IncRef(self);
    d->self = self;
    d->set_real = py.GetAttrString(self, "set_real");
    d->get_real = py.GetAttrString(self, "get_real");
    d->do_step = py.GetAttrString(self, "do_step");
    PyObj *get_queue = py.GetAttrString(self, "_get_log_queue");
    if (get_queue != NULL) {
        d->queue = py.CallFunctionObjArgs(get_queue, NULL);
        py.DecRef(get_queue);
    }
    int ok = d->set_real && d->get_real && d->do_step && d->queue;
    if (!ok) {
        py.Err_Clear();
        release_all(d);
    }
    py.GILState_Release(gil);
    return ok ? 0 : -1;
}

void direct_detach(DirectSlave *d) {
    if (d->self == NULL || api_state != 1) return;
    int gil = py.GILState_Ensure();
    release_all(d);
    py.GILState_Release(gil);
}

/* pythonfmu's clearLogBuffer: every queued message to the logger, then the queue emptied. */
static void flush(DirectSlave *d, DirectLogFn *log, void *env) {
    PyObj *queue = d->queue;
    long size = queue ? py.List_Size(queue) : 0;
    if (size <= 0) return;
    py.IncRef(queue); /* the logger may detach `d` */
    for (long i = 0; i < size; i++) {
        PyObj *msg = py.List_GetItem(queue, i);
        PyObj *text = py.GetAttrString(msg, "msg");
        PyObj *category = py.GetAttrString(msg, "category");
        PyObj *status = py.GetAttrString(msg, "status");
        int status_value = (int)py.Long_AsLong(status);
        PyObj *text_bytes = py.Unicode_AsEncodedString(text, "utf-8", NULL);
        PyObj *category_bytes = NULL;
        if (category != py.None) category_bytes = py.Unicode_AsEncodedString(category, "utf-8", NULL);
        const char *text_str = text_bytes ? py.Bytes_AsString(text_bytes) : NULL;
        const char *category_str = category_bytes ? py.Bytes_AsString(category_bytes) : NULL;
        /* pythonfmu passes an empty category as NULL */
        if (category_str != NULL && category_str[0] == '\0') category_str = NULL;
        log(env, status_value, category_str, text_str ? text_str : "");
        drop(&text_bytes);
        drop(&category_bytes);
        drop(&text);
        drop(&category);
        drop(&status);
    }
    py.List_SetSlice(queue, 0, size, NULL);
    py.DecRef(queue);
}

/* pythonfmu's handle_py_exception: the exception's text taken and the exception with its
 * traceback released before the queue is flushed (the host's logger then runs with no frame of
 * the failed call kept alive), the references dropped. Returns -1. */
static int fatal_exception(DirectSlave *d, const char *what, DirectLogFn *log, void *env,
                           char *fatal, size_t cap) {
    PyObj *type = NULL, *value = NULL, *traceback = NULL;
    py.Err_Fetch(&type, &value, &traceback);
    const char *repr = "unknown error";
    PyObj *repr_obj = NULL, *repr_bytes = NULL;
    if (value != NULL) {
        repr_obj = py.Repr(value);
        repr_bytes = repr_obj ? py.Unicode_AsEncodedString(repr_obj, "utf-8", NULL) : NULL;
        const char *s = repr_bytes ? py.Bytes_AsString(repr_bytes) : NULL;
        repr = s ? s : "";
    }
    snprintf(fatal, cap, "Fatal py exception encountered: %s\n%s", what, repr);
    drop(&repr_bytes);
    drop(&repr_obj);
    py.Err_Clear();
    drop(&type);
    drop(&value);
    drop(&traceback);
    flush(d, log, env);
    release_all(d);
    return -1;
}

/* The Python list of these value references: the one kept, if the host passes the same. */
static PyObj *vr_list(unsigned **kept, size_t *kept_n, PyObj **list, const unsigned vr[],
                      size_t n) {
    if (*list != NULL && *kept_n == n && (n == 0 || memcmp(*kept, vr, n * sizeof *vr) == 0))
        return *list;
    drop(list);
    free(*kept);
    *kept = NULL;
    *kept_n = 0;
    PyObj *fresh = py.List_New((long)n);
    if (fresh == NULL) return NULL;
    for (size_t i = 0; i < n; i++) /* as Py_BuildValue("i", vr[i]) */
        py.List_SetItem(fresh, (long)i, py.Long_FromLong((long)(int)vr[i]));
    unsigned *copy = n ? (unsigned *)malloc(n * sizeof *vr) : NULL;
    if (n && copy == NULL) return fresh; /* used once, not kept */
    if (n) memcpy(copy, vr, n * sizeof *vr);
    *kept = copy;
    *kept_n = n;
    *list = fresh;
    return fresh;
}

static void drop_unkept(PyObj *list, PyObj *kept) {
    if (list != NULL && list != kept) py.DecRef(list);
}

/* The end of every direct call, under the GIL it releases: a NULL result is pythonfmu's fatal
 * exception (returns -1), else the result is released and the slave's log flushed (returns 0). */
static int finish(DirectSlave *d, PyObj *result, int gil, const char *what, DirectLogFn *log,
                  void *env, char *fatal, size_t cap) {
    int r = 0;
    d->calls++;
    if (result == NULL) {
        r = fatal_exception(d, what, log, env, fatal, cap);
    } else {
        py.DecRef(result);
        flush(d, log, env);
    }
    py.GILState_Release(gil);
    return r;
}

int direct_set_real(DirectSlave *d, const unsigned vr[], size_t n, const double v[],
                    DirectLogFn *log, void *env, char *fatal, size_t cap) {
    int gil = py.GILState_Ensure();
    PyObj *vrs = vr_list(&d->set_vr, &d->set_n, &d->set_list, vr, n);
    PyObj *values = py.List_New((long)n);
    if (values != NULL)
        for (size_t i = 0; i < n; i++) py.List_SetItem(values, (long)i, py.Float_FromDouble(v[i]));
    PyObj *result = (vrs && values) ? py.CallFunctionObjArgs(d->set_real, vrs, values, NULL)
                                    : NULL;
    drop_unkept(vrs, d->set_list);
    if (values != NULL) py.DecRef(values);
    return finish(d, result, gil, "[setReal] PyObject_CallMethod", log, env, fatal, cap);
}

int direct_get_real(DirectSlave *d, const unsigned vr[], size_t n, double v[],
                    DirectLogFn *log, void *env, char *fatal, size_t cap) {
    int gil = py.GILState_Ensure();
    PyObj *vrs = vr_list(&d->get_vr, &d->get_n, &d->get_list, vr, n);
    PyObj *result = vrs ? py.CallFunctionObjArgs(d->get_real, vrs, NULL) : NULL;
    drop_unkept(vrs, d->get_list);
    if (result != NULL)
        for (size_t i = 0; i < n; i++) v[i] = py.Float_AsDouble(py.List_GetItem(result, (long)i));
    return finish(d, result, gil, "[getReal] PyObject_CallMethod", log, env, fatal, cap);
}

int direct_do_step(DirectSlave *d, double t, double h, int *ok, DirectLogFn *log, void *env,
                   char *fatal, size_t cap) {
    int gil = py.GILState_Ensure();
    PyObj *pt = py.Float_FromDouble(t), *ph = py.Float_FromDouble(h);
    PyObj *result = (pt && ph) ? py.CallFunctionObjArgs(d->do_step, pt, ph, NULL) : NULL;
    drop(&pt);
    drop(&ph);
    if (result != NULL) *ok = py.IsTrue(result) != 0; /* as static_cast<bool>: -1 counts as true */
    return finish(d, result, gil, "[doStep] PyObject_CallMethod", log, env, fatal, cap);
}

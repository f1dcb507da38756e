/* cruisefmu runtime: the FMI 2.0 Co-Simulation functions (see runtime.h).
 *
 * Each function that reaches an instance calls a method of the pythonfmu slave
 * (components/slaves) with the GIL taken (PyGILState_Ensure/Release, so any
 * thread of the host may call). The FMI state machine lives in the slave; the
 * runtime is a transport (docs/decisions.md; the contract with the slaves):
 *  - a Python exception raised by a slave method is fmi2Error, logged as one
 *    line "<instance>: <fmi2 call>: <Type>: <message>" (category
 *    logStatusError), and the runtime's own bookkeeping (last successful
 *    time, last step status) stays as it was. An exception class with the
 *    attribute fmi_status = "discard" or "warning" gives that status instead,
 *    logged as "<instance>: <fmi2 call>: <message>";
 *  - the calls answered in C (status inquiries, derivatives, cancel, debug
 *    logging, FMU state) first call slave.check_call("<fmi2 name>") when the
 *    slave has that method; an exception there is the rule above;
 *  - fmi2Reset builds a fresh slave object; fmi2FreeInstance is always allowed;
 *  - a call on a component this copy did not make, or has freed, is refused (live.c).
 * No call raises into the host; fmi2Instantiate returns NULL with one logged
 * message (fmi2Fatal, category logStatusFatal) naming what is missing.
 *
 * The runtime unpacks nothing: it reads resources/ where the host unzipped it.
 */
#define _GNU_SOURCE 1
#include "runtime.h"

#include <ctype.h>
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ------------------------------------------------------------------ instances */
typedef struct {
    char *name, *resources;
    fmi2CallbackFunctions cb;
    int logging_on, visible;
    char **categories;
    size_t n_categories;
    Record rec;
    PyObject *cls, *slave, *queue, *get_real, *set_real, *do_step, *check_call;
    PyObject *strings; /* the bytes behind the pointers fmi2GetString returned */
    fmi2Real last_successful_time;
    fmi2Status last_step_status;
    int wants_to_terminate;
} Instance;

#define STATE_MAGIC 0x43465354u
typedef struct {
    uint32_t magic;
    PyObject *value, *bytes; /* the slave's state; its serialization, once asked for */
} State;

static char *dup_text(const char *s)
{
    size_t n = strlen(s) + 1;
    char *d = malloc(n);
    if (d)
        memcpy(d, s, n);
    return d;
}

/* The instance behind c; NULL for a component this copy did not make or has freed
 * (live.c), which every call refuses. */
static Instance *live_instance(fmi2Component c)
{
    return cf_live(c) ? c : NULL;
}

/* ------------------------------------------------------------------ logging */
static const char *category_of(fmi2Status s)
{
    static const char *names[] = {"logStatusOK", "logStatusWarning", "logStatusDiscard",
                                  "logStatusError", "logStatusFatal", "logStatusPending"};
    return (unsigned)s < 6 ? names[s] : "logAll";
}

/* The message for the host's logger, a printf format: every % doubled, newlines to spaces. */
static void as_format(char *dst, size_t size, const char *msg)
{
    size_t n = 0;
    for (const char *p = msg; *p && n + 3 < size; p++) {
        if (*p == '%') {
            dst[n++] = '%';
            dst[n++] = '%';
        } else {
            dst[n++] = (*p == '\n' || *p == '\r') ? ' ' : *p;
        }
    }
    while (n > 0 && dst[n - 1] == ' ')
        n--;
    dst[n] = '\0';
}

__attribute__((format(printf, 5, 6)))
static void log_to(const fmi2CallbackFunctions *cb, const char *instance, fmi2Status status,
                   const char *category, const char *fmt, ...)
{
    char text[2048], safe[4200];
    va_list args;
    if (!cb || !cb->logger)
        return;
    va_start(args, fmt);
    vsnprintf(text, sizeof text, fmt, args);
    va_end(args);
    as_format(safe, sizeof safe, text);
    cb->logger(cb->componentEnvironment, instance ? instance : "", status, category, safe);
}

static int category_on(const Instance *in, fmi2Status status, const char *category)
{
    if (status >= fmi2Error)
        return 1; /* errors are always reported */
    if (!in->logging_on)
        return 0;
    if (in->n_categories == 0)
        return 1;
    for (size_t i = 0; i < in->n_categories; i++)
        if (!strcmp(in->categories[i], "logAll") || (category && !strcmp(in->categories[i], category)))
            return 1;
    return 0;
}

__attribute__((format(printf, 4, 5)))
static void log_msg(const Instance *in, fmi2Status status, const char *category, const char *fmt, ...)
{
    char text[2048];
    va_list args;
    if (!category_on(in, status, category))
        return;
    va_start(args, fmt);
    vsnprintf(text, sizeof text, fmt, args);
    va_end(args);
    log_to(&in->cb, in->name, status, category, "%s", text);
}

/* ------------------------------------------------------------------ Python helpers */
static void decref(PyObject *o)
{
    if (o)
        py.DecRef(o);
}

/* f(a) or f(a, b): b may be NULL; a new reference or NULL with an exception */
static PyObject *call(PyObject *f, PyObject *a, PyObject *b)
{
    if (py.Vectorcall) {
        PyObject *argv[2] = {a, b};
        return py.Vectorcall(f, argv, b ? 2 : 1, NULL);
    }
    return py.Object_CallFunctionObjArgs(f, a, b, NULL);
}

/* UTF-8 text of a str object into dst; 0, or -1 with an exception */
static int utf8_of(PyObject *str, char *dst, size_t size)
{
    PyObject *bytes = str ? py.Unicode_AsUTF8String(str) : NULL;
    const char *s = bytes ? py.Bytes_AsString(bytes) : NULL;
    if (s)
        cf_copy(dst, size, s);
    decref(bytes);
    return s ? 0 : -1;
}

/* The pending exception, cleared: its text ("Type: message", or the message alone
 * for an exception that names its status) and status (fmi2Error, or the class's
 * fmi_status "discard"/"warning"). With the GIL. */
static fmi2Status take_exception(char *dst, size_t size)
{
    PyObject *type = NULL, *value = NULL, *tb = NULL;
    py.Err_Fetch(&type, &value, &tb);
    if (!type) {
        cf_copy(dst, size, "unknown error");
        return fmi2Error;
    }
    py.Err_NormalizeException(&type, &value, &tb);
    char tname[128] = "Exception", text[1536] = "", wanted[16] = "";
    PyObject *name = py.Object_GetAttrString(type, "__name__");
    if (!name || utf8_of(name, tname, sizeof tname) != 0)
        py.Err_Clear();
    PyObject *str = value ? py.Object_Str(value) : NULL;
    if (!str || utf8_of(str, text, sizeof text) != 0)
        py.Err_Clear();
    PyObject *status = py.Object_HasAttrString(type, "fmi_status") ?
        py.Object_GetAttrString(type, "fmi_status") : NULL;
    PyObject *status_str = status ? py.Object_Str(status) : NULL;
    if (status && (!status_str || utf8_of(status_str, wanted, sizeof wanted) != 0))
        wanted[0] = '\0';
    py.Err_Clear();
    fmi2Status s = !strcmp(wanted, "discard") ? fmi2Discard : !strcmp(wanted, "warning") ? fmi2Warning
                 : fmi2Error;
    if (s == fmi2Error)
        snprintf(dst, size, "%s%s%s", tname, text[0] ? ": " : "", text);
    else
        cf_copy(dst, size, text[0] ? text : tname);
    decref(status_str);
    decref(status);
    decref(name);
    decref(str);
    decref(type);
    decref(value);
    decref(tb);
    return s;
}

/* The slave's queued log messages to the host; with the GIL. */
static void drain_log(Instance *in)
{
    if (!in->queue)
        return;
    Py_ssize_t n = py.List_Size(in->queue);
    if (n <= 0) {
        if (n < 0)
            py.Err_Clear();
        return;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *item = py.List_GetItem(in->queue, i); /* borrowed */
        PyObject *status = item ? py.Object_GetAttrString(item, "status") : NULL;
        PyObject *category = item ? py.Object_GetAttrString(item, "category") : NULL;
        PyObject *msg = item ? py.Object_GetAttrString(item, "msg") : NULL;
        long s = status ? py.Long_AsLong(status) : (long)fmi2OK;
        char cat[128] = "", text[2048] = "(message not readable)";
        if (category && category != py.None && utf8_of(category, cat, sizeof cat) != 0)
            cat[0] = '\0';
        PyObject *str = msg ? py.Object_Str(msg) : NULL;
        if (str)
            utf8_of(str, text, sizeof text);
        if (py.Err_Occurred())
            py.Err_Clear();
        fmi2Status st = (s >= 0 && s <= fmi2Pending) ? (fmi2Status)s : fmi2OK;
        log_msg(in, st, cat[0] ? cat : category_of(st), "%s", text);
        decref(status);
        decref(category);
        decref(msg);
        decref(str);
    }
    if (py.List_SetSlice(in->queue, 0, n, NULL) != 0)
        py.Err_Clear();
}

/* After a failed Python call: the exception logged as one line; its status. */
static fmi2Status failed(Instance *in, const char *call_name)
{
    char what[1536];
    fmi2Status s = take_exception(what, sizeof what);
    drain_log(in);
    log_msg(in, s, category_of(s), "%s: %s: %s", in->name, call_name, what);
    return s;
}

static fmi2Status null_argument(Instance *in, const char *call_name, const char *what)
{
    log_msg(in, fmi2Error, "logStatusError", "%s: %s: %s is NULL", in->name, call_name, what);
    return fmi2Error;
}

/* Take the GIL for a call on the instance's slave: 0, or -1 (logged) when there is none. */
static int enter(Instance *in, PyGILState_STATE *gil)
{
    if (!in->slave) {
        log_msg(in, fmi2Error, "logStatusError", "%s: the instance has no model (a reset failed)",
                in->name);
        return -1;
    }
    *gil = py.GILState_Ensure();
    return 0;
}

/* The slave's messages to the host, the GIL released; returns s. */
static fmi2Status leave(Instance *in, PyGILState_STATE gil, fmi2Status s)
{
    drain_log(in);
    py.GILState_Release(gil);
    return s;
}

/* slave.check_call(call) where the slave has it (with the GIL): fmi2OK, or the
 * status of the exception it raised (logged). */
static fmi2Status check(Instance *in, const char *call_name)
{
    if (!in->check_call)
        return fmi2OK;
    PyObject *name = py.Unicode_FromString(call_name);
    PyObject *r = name ? call(in->check_call, name, NULL) : NULL;
    decref(name);
    if (!r)
        return failed(in, call_name);
    decref(r);
    return fmi2OK;
}

/* For the calls answered in C: check_call with the GIL taken and released. */
static fmi2Status checked(Instance *in, const char *call_name)
{
    PyGILState_STATE gil;
    if (enter(in, &gil) != 0)
        return fmi2Error;
    return leave(in, gil, check(in, call_name));
}

/* ------------------------------------------------------------------ values */
typedef PyObject *(*ToPython)(const void *values, size_t i);

static PyObject *from_vr(const void *v, size_t i)
{
    return py.Long_FromUnsignedLong(((const fmi2ValueReference *)v)[i]);
}
static PyObject *from_real(const void *v, size_t i)
{
    return py.Float_FromDouble(((const fmi2Real *)v)[i]);
}
static PyObject *from_integer(const void *v, size_t i)
{
    return py.Long_FromLong(((const fmi2Integer *)v)[i]);
}
static PyObject *from_boolean(const void *v, size_t i)
{
    return py.Bool_FromLong(((const fmi2Boolean *)v)[i] != 0);
}
static PyObject *from_string(const void *v, size_t i)
{
    fmi2String text = ((const fmi2String *)v)[i];
    return py.Unicode_FromString(text ? text : "");
}

/* a new list of the n values, or NULL with a Python exception */
static PyObject *value_list(const void *values, size_t n, ToPython convert)
{
    PyObject *list = py.List_New((Py_ssize_t)n);
    for (size_t i = 0; list && i < n; i++) {
        PyObject *x = convert(values, i);
        if (!x || py.List_SetItem(list, (Py_ssize_t)i, x) != 0) {
            decref(list);
            return NULL;
        }
    }
    return list;
}

typedef int (*Convert)(PyObject *item, void *out, size_t i);

static int to_real(PyObject *item, void *out, size_t i)
{
    double v = py.Float_AsDouble(item);
    ((fmi2Real *)out)[i] = v;
    return v == -1.0 && py.Err_Occurred() ? -1 : 0;
}

static int to_integer(PyObject *item, void *out, size_t i)
{
    long v = py.Long_AsLong(item);
    ((fmi2Integer *)out)[i] = (fmi2Integer)v;
    return v == -1 && py.Err_Occurred() ? -1 : 0;
}

static int to_boolean(PyObject *item, void *out, size_t i)
{
    int v = py.Object_IsTrue(item);
    ((fmi2Boolean *)out)[i] = v > 0;
    return v < 0 ? -1 : 0;
}

/* the slave's method: the cached one, else looked up by name (new reference) */
static PyObject *method_of(Instance *in, PyObject *cached, const char *name)
{
    if (cached) {
        py.IncRef(cached);
        return cached;
    }
    return py.Object_GetAttrString(in->slave, name);
}

/* get_<kind>(vrs) converted into out; with the GIL */
static fmi2Status get_values(Instance *in, const char *call_name, PyObject *cached, const char *name,
                             const fmi2ValueReference vr[], size_t nvr, void *out, Convert convert)
{
    PyObject *vrs = value_list(vr, nvr, from_vr), *f = method_of(in, cached, name);
    PyObject *r = vrs && f ? call(f, vrs, NULL) : NULL;
    decref(vrs);
    decref(f);
    if (!r)
        return failed(in, call_name);
    fmi2Status s = fmi2OK;
    Py_ssize_t n = py.Sequence_Size(r);
    if (n != (Py_ssize_t)nvr) {
        if (n < 0)
            py.Err_Clear();
        log_msg(in, fmi2Error, "logStatusError", "%s: %s: the model returned %zd values for %zu "
                "value references", in->name, call_name, n, nvr);
        s = fmi2Error;
    }
    for (size_t i = 0; s == fmi2OK && i < nvr; i++) {
        PyObject *item = py.Sequence_GetItem(r, (Py_ssize_t)i);
        if (!item || convert(item, out, i) != 0)
            s = failed(in, call_name);
        decref(item);
    }
    decref(r);
    return s;
}

/* set_<kind>(vrs, values); with the GIL */
static fmi2Status set_values(Instance *in, const char *call_name, PyObject *cached, const char *name,
                             const fmi2ValueReference vr[], size_t nvr, const void *values,
                             ToPython convert)
{
    PyObject *vrs = value_list(vr, nvr, from_vr), *vals = value_list(values, nvr, convert);
    PyObject *f = vrs && vals ? method_of(in, cached, name) : NULL;
    PyObject *r = f ? call(f, vrs, vals) : NULL;
    decref(vrs);
    decref(vals);
    decref(f);
    if (!r)
        return failed(in, call_name);
    decref(r);
    return fmi2OK;
}

/* The checks of every fmi2Get/Set<type>: 1 to go on, 0 when the answer is *status. */
static int array_call(Instance *in, const char *call_name, const void *vr, size_t nvr,
                      const void *values, fmi2Status *status)
{
    *status = fmi2OK;
    if (nvr == 0)
        return 0;
    if (!vr || !values) {
        *status = null_argument(in, call_name, !vr ? "vr" : "value");
        return 0;
    }
    return 1;
}

/* ------------------------------------------------------------------ the slave object */
static void drop_slave(Instance *in)
{
    decref(in->get_real);
    decref(in->set_real);
    decref(in->do_step);
    decref(in->check_call);
    decref(in->queue);
    decref(in->slave);
    in->get_real = in->set_real = in->do_step = in->check_call = in->queue = in->slave = NULL;
}

/* A new slave object (instantiate, reset); with the GIL. 0, or -1 with err. */
static int new_slave(Instance *in, char *err, size_t errsize)
{
    PyObject *args = py.Tuple_New(0), *kwargs = py.Dict_New();
    PyObject *name = py.Unicode_FromString(in->name), *res = py.Unicode_FromString(in->resources);
    PyObject *vis = py.Bool_FromLong(in->visible);
    PyObject *slave = NULL;
    if (args && kwargs && name && res && vis && !py.Dict_SetItemString(kwargs, "instance_name", name)
        && !py.Dict_SetItemString(kwargs, "resources", res)
        && !py.Dict_SetItemString(kwargs, "visible", vis))
        slave = py.Object_Call(in->cls, args, kwargs);
    decref(args);
    decref(kwargs);
    decref(name);
    decref(res);
    decref(vis);
    if (!slave) {
        char what[1024];
        take_exception(what, sizeof what);
        snprintf(err, errsize, "%s(...) failed: %s", in->rec.cls, what);
        return -1;
    }
    drop_slave(in);
    in->slave = slave;
    PyObject *getter = py.Object_GetAttrString(slave, "_get_log_queue");
    in->queue = getter ? py.Object_CallObject(getter, NULL) : NULL;
    decref(getter);
    in->get_real = py.Object_GetAttrString(slave, "get_real");
    in->set_real = py.Object_GetAttrString(slave, "set_real");
    in->do_step = py.Object_GetAttrString(slave, "do_step");
    if (!in->queue || !in->get_real || !in->set_real || !in->do_step) {
        char what[1024];
        take_exception(what, sizeof what);
        snprintf(err, errsize, "%s is not a pythonfmu Fmi2Slave: %s", in->rec.cls, what);
        drop_slave(in);
        return -1;
    }
    if (py.Object_HasAttrString(slave, "check_call"))
        in->check_call = py.Object_GetAttrString(slave, "check_call");
    if (py.Err_Occurred())
        py.Err_Clear();
    in->wants_to_terminate = 0;
    in->last_successful_time = NAN;
    in->last_step_status = fmi2OK;
    return 0;
}

/* Put `dir` on sys.path (first, or last) unless it is there: 1 if put, 0 if not, -1 on error. */
static int path_add(PyObject *path, const char *dir, int first, PyObject **entry)
{
    *entry = py.Unicode_FromString(dir);
    if (!*entry)
        return -1;
    int has = py.Sequence_Contains(path, *entry);
    if (has != 0)
        return has < 0 ? -1 : 0;
    int rc = first ? py.List_Insert(path, 0, *entry) : py.List_Append(path, *entry);
    return rc == 0 ? 1 : -1;
}

static void path_remove(PyObject *path, PyObject *entry)
{
    Py_ssize_t i = py.Sequence_Index(path, entry);
    if (i < 0 || py.Sequence_DelItem(path, i) != 0)
        py.Err_Clear();
}

/* The path as text for a message: "a:b:c" */
static void path_text(PyObject *path, char *where, size_t size)
{
    size_t n = 0;
    Py_ssize_t count = path ? py.Sequence_Size(path) : 0;
    where[0] = '\0';
    for (Py_ssize_t i = 0; i < count && n + 2 < size; i++) {
        PyObject *p = py.Sequence_GetItem(path, i);
        char s[PATH_MAX] = "?";
        PyObject *str = p ? py.Object_Str(p) : NULL;
        if (str)
            utf8_of(str, s, sizeof s);
        n += (size_t)snprintf(where + n, size - n, "%s%s", i ? ":" : "", s);
        decref(str);
        decref(p);
    }
    if (py.Err_Occurred())
        py.Err_Clear();
}

/* Import the entry module, with resources/ first on sys.path (and, in an interpreter
 * of the build's version, the carried standard library last) only meanwhile: sys.path
 * stays as it was. The entry module itself removes what a failed import left (see
 * cruisefmu/fmu_build/build.py). With the GIL; a new reference to the class, or NULL with err. */
static PyObject *load_class(Instance *in, char *err, size_t errsize)
{
    PyObject *sys = py.Import_ImportModule("sys");
    PyObject *path = sys ? py.Object_GetAttrString(sys, "path") : NULL;
    PyObject *added[1 + CF_MAX_PATHS] = {NULL};
    int put[1 + CF_MAX_PATHS] = {0}, ok = path != NULL;
    int same = 0;
    if (ok) {
        char running[16];
        snprintf(running, sizeof running, "3.%d", py.minor);
        same = !strcmp(running, in->rec.version);
        put[0] = path_add(path, in->resources, 1, &added[0]);
        ok = put[0] >= 0;
    }
    for (int i = 0; ok && same && i < in->rec.n_stdlib; i++) {
        put[1 + i] = path_add(path, in->rec.stdlib[i], 0, &added[1 + i]);
        ok = put[1 + i] >= 0;
    }
    PyObject *module = ok ? py.Import_ImportModule(in->rec.module) : NULL;
    PyObject *cls = module ? py.Object_GetAttrString(module, in->rec.cls) : NULL;
    if (!cls) {
        char what[1024], where[2048];
        take_exception(what, sizeof what);
        path_text(path, where, sizeof where);
        snprintf(err, errsize, "cannot load the model %s.%s: %s (module search path %s)",
                 in->rec.module, in->rec.cls, what, where);
    }
    for (int i = 0; i < 1 + CF_MAX_PATHS; i++) {
        if (put[i] > 0)
            path_remove(path, added[i]);
        decref(added[i]);
    }
    decref(module);
    decref(path);
    decref(sys);
    return cls;
}

/* "file:///a%20b/resources" (also file:/..., file://localhost/..., or a plain
 * absolute path) to "/a b/resources"; 0 or -1. */
static int resource_path(const char *uri, char *out, size_t size)
{
    if (!uri || !*uri)
        return -1;
    const char *p = uri;
    if (!strncmp(p, "file://localhost/", 17))
        p += 16;
    else if (!strncmp(p, "file:///", 8))
        p += 7;
    else if (!strncmp(p, "file:/", 6))
        p += 5;
    else if (*p != '/')
        return -1;
    size_t n = 0;
    for (; *p && n + 1 < size; p++) {
        unsigned hex;
        if (*p == '%' && isxdigit((unsigned char)p[1]) && isxdigit((unsigned char)p[2])
            && sscanf(p + 1, "%2x", &hex) == 1) {
            out[n++] = (char)hex;
            p += 2;
        } else {
            out[n++] = *p;
        }
    }
    while (n > 1 && out[n - 1] == '/')
        n--;
    out[n] = '\0';
    return 0;
}

/* resources/ next to binaries/linux64/ this library was loaded from; 0 or -1 */
static int resources_of_library(char *out, size_t size)
{
    Dl_info info;
    if (!dladdr((void *)resources_of_library, &info) || !info.dli_fname)
        return -1;
    char lib[PATH_MAX];
    if (!realpath(info.dli_fname, lib))
        return -1;
    for (int up = 0; up < 3; up++) {
        char *slash = strrchr(lib, '/');
        if (!slash)
            return -1;
        *slash = '\0';
    }
    snprintf(out, size, "%s/resources", lib);
    return 0;
}

static void free_instance(Instance *in)
{
    if (!in)
        return;
    for (size_t i = 0; i < in->n_categories; i++)
        free(in->categories[i]);
    free(in->categories);
    cf_free_record(&in->rec);
    free(in->name);
    free(in->resources);
    free(in);
}

/* ------------------------------------------------------------------ FMI: common functions */
const char *fmi2GetTypesPlatform(void)
{
    return fmi2TypesPlatform;
}

const char *fmi2GetVersion(void)
{
    return fmi2Version;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    const char *name = instanceName ? instanceName : "";
    char resources[PATH_MAX], err[3072] = "";
    if (!functions)
        return NULL; /* nowhere to report to */
    if (fmuType != fmi2CoSimulation) {
        log_to(functions, name, fmi2Fatal, "logStatusFatal",
               "%s: fmi2Instantiate: this FMU supports Co-Simulation only (fmuType %d)", name,
               (int)fmuType);
        return NULL;
    }
    if (resource_path(fmuResourceLocation, resources, sizeof resources) != 0 || !cf_is_dir(resources)) {
        char own[PATH_MAX];
        if (resources_of_library(own, sizeof own) != 0 || !cf_is_dir(own)) {
            log_to(functions, name, fmi2Fatal, "logStatusFatal",
                   "%s: fmi2Instantiate: no resources folder at fmuResourceLocation '%s' nor beside "
                   "the binary", name, fmuResourceLocation ? fmuResourceLocation : "(NULL)");
            return NULL;
        }
        cf_copy(resources, sizeof resources, own);
    }
    Instance *in = calloc(1, sizeof *in);
    if (!in || !(in->name = dup_text(name)) || !(in->resources = dup_text(resources))
        || cf_live_add(in) != 0) {
        log_to(functions, name, fmi2Fatal, "logStatusFatal", "%s: fmi2Instantiate: out of memory", name);
        free_instance(in);
        return NULL;
    }
    memcpy(&in->cb, functions, sizeof in->cb);
    in->logging_on = loggingOn != 0;
    in->visible = visible != 0;
    int ok = cf_read_record(resources, &in->rec, err, sizeof err) == 0;
    if (ok && in->rec.guid[0] && (!fmuGUID || strcmp(fmuGUID, in->rec.guid) != 0)) {
        snprintf(err, sizeof err, "GUID %s does not match this FMU's %s", fmuGUID ? fmuGUID : "(NULL)",
                 in->rec.guid);
        ok = 0;
    }
    ok = ok && cf_ensure_python(&in->rec, err, sizeof err) == 0;
    if (ok) {
        PyGILState_STATE gil = py.GILState_Ensure();
        in->cls = load_class(in, err, sizeof err);
        ok = in->cls && new_slave(in, err, sizeof err) == 0;
        if (ok)
            drain_log(in);
        else
            decref(in->cls);
        py.GILState_Release(gil);
    }
    if (ok)
        return in;
    cf_live_remove(in);
    if (in->rec.needs[0] && strstr(err, "No module named"))
        log_to(functions, name, fmi2Fatal, "logStatusFatal", "%s: fmi2Instantiate: %s (this FMU's "
               "model code imports %s, beyond the standard library)", name, err, in->rec.needs);
    else
        log_to(functions, name, fmi2Fatal, "logStatusFatal", "%s: fmi2Instantiate: %s", name, err);
    free_instance(in);
    return NULL;
}

void fmi2FreeInstance(fmi2Component c)
{
    Instance *in = c;
    if (!in || !cf_live_remove(in))
        return; /* freed already (FMI++ frees twice) or never made: nothing to do */
    if (cf_python_usable()) {
        PyGILState_STATE gil = py.GILState_Ensure();
        drain_log(in);
        drop_slave(in);
        decref(in->cls);
        decref(in->strings);
        py.GILState_Release(gil);
    } /* else Python is gone or going: its objects go with it */
    free_instance(in);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    Instance *in = live_instance(c);
    if (!in)
        return fmi2Error;
    if (nCategories > 0 && !categories)
        return null_argument(in, "fmi2SetDebugLogging", "categories");
    fmi2Status s = checked(in, "fmi2SetDebugLogging");
    if (s > fmi2Warning)
        return s;
    char **copy = nCategories ? calloc(nCategories, sizeof *copy) : NULL;
    if (nCategories && !copy)
        return fmi2Error;
    for (size_t i = 0; i < nCategories; i++) {
        if (!(copy[i] = dup_text(categories[i] ? categories[i] : ""))) {
            while (i--)
                free(copy[i]);
            free(copy);
            return fmi2Error;
        }
    }
    for (size_t i = 0; i < in->n_categories; i++)
        free(in->categories[i]);
    free(in->categories);
    in->categories = copy;
    in->n_categories = nCategories;
    in->logging_on = loggingOn != 0;
    return s;
}

/* a method of the slave without arguments, or with one to three (NULL-terminated) */
static fmi2Status call_method(Instance *in, const char *call_name, const char *method, PyObject *a,
                              PyObject *b, PyObject *c)
{
    PyObject *f = py.Object_GetAttrString(in->slave, method);
    PyObject *r = f ? py.Object_CallFunctionObjArgs(f, a, b, c, NULL) : NULL;
    decref(f);
    if (!r)
        return failed(in, call_name);
    decref(r);
    return fmi2OK;
}

/* an FMI call that is one call of a slave method without arguments */
static fmi2Status plain_call(fmi2Component c, const char *call_name, const char *method)
{
    Instance *in = live_instance(c);
    PyGILState_STATE gil;
    if (!in || enter(in, &gil) != 0)
        return fmi2Error;
    return leave(in, gil, call_method(in, call_name, method, NULL, NULL, NULL));
}

/* a float, or None when not defined: a new reference or NULL */
static PyObject *optional_float(int defined, double value)
{
    if (defined)
        return py.Float_FromDouble(value);
    py.IncRef(py.None);
    return py.None;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    Instance *in = live_instance(c);
    PyGILState_STATE gil;
    if (!in || enter(in, &gil) != 0)
        return fmi2Error;
    PyObject *start = py.Float_FromDouble(startTime);
    PyObject *stop = optional_float(stopTimeDefined, stopTime);
    PyObject *tol = optional_float(toleranceDefined, tolerance);
    fmi2Status s = start && stop && tol
        ? call_method(in, "fmi2SetupExperiment", "setup_experiment", start, stop, tol)
        : failed(in, "fmi2SetupExperiment");
    decref(start);
    decref(stop);
    decref(tol);
    return leave(in, gil, s);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    return plain_call(c, "fmi2EnterInitializationMode", "enter_initialization_mode");
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    return plain_call(c, "fmi2ExitInitializationMode", "exit_initialization_mode");
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    return plain_call(c, "fmi2Terminate", "terminate");
}

fmi2Status fmi2Reset(fmi2Component c)
{
    Instance *in = live_instance(c);
    PyGILState_STATE gil;
    if (!in || enter(in, &gil) != 0)
        return fmi2Error;
    char err[2048];
    fmi2Status s = fmi2OK;
    if (new_slave(in, err, sizeof err) != 0) {
        log_msg(in, fmi2Error, "logStatusError", "%s: fmi2Reset: %s", in->name, err);
        s = fmi2Error;
    }
    return leave(in, gil, s);
}

/* ------------------------------------------------------------------ FMI: variables */
static fmi2Status get_call(fmi2Component c, const char *call_name, int real, const char *method,
                           const fmi2ValueReference vr[], size_t nvr, void *value, Convert convert)
{
    Instance *in = live_instance(c);
    fmi2Status s;
    PyGILState_STATE gil;
    if (!in)
        return fmi2Error;
    if (!array_call(in, call_name, vr, nvr, value, &s))
        return s;
    if (enter(in, &gil) != 0)
        return fmi2Error;
    s = get_values(in, call_name, real ? in->get_real : NULL, method, vr, nvr, value, convert);
    return leave(in, gil, s);
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    return get_call(c, "fmi2GetReal", 1, "get_real", vr, nvr, value, to_real);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    return get_call(c, "fmi2GetInteger", 0, "get_integer", vr, nvr, value, to_integer);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    return get_call(c, "fmi2GetBoolean", 0, "get_boolean", vr, nvr, value, to_boolean);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    Instance *in = live_instance(c);
    fmi2Status s;
    PyGILState_STATE gil;
    if (!in)
        return fmi2Error;
    if (!array_call(in, "fmi2GetString", vr, nvr, value, &s))
        return s;
    if (enter(in, &gil) != 0)
        return fmi2Error;
    PyObject *vrs = value_list(vr, nvr, from_vr), *f = py.Object_GetAttrString(in->slave, "get_string");
    PyObject *r = vrs && f ? call(f, vrs, NULL) : NULL;
    PyObject *keep = py.List_New(0);
    decref(vrs);
    decref(f);
    if (!r || !keep) {
        s = failed(in, "fmi2GetString");
    } else if (py.Sequence_Size(r) != (Py_ssize_t)nvr) {
        py.Err_Clear();
        log_msg(in, fmi2Error, "logStatusError", "%s: fmi2GetString: the model returned a wrong "
                "number of values", in->name);
        s = fmi2Error;
    }
    for (size_t i = 0; s == fmi2OK && i < nvr; i++) {
        PyObject *item = py.Sequence_GetItem(r, (Py_ssize_t)i);
        PyObject *text = item ? py.Object_Str(item) : NULL;
        PyObject *bytes = text ? py.Unicode_AsUTF8String(text) : NULL;
        const char *utf8 = bytes ? py.Bytes_AsString(bytes) : NULL;
        if (!utf8 || py.List_Append(keep, bytes) != 0)
            s = failed(in, "fmi2GetString");
        else
            value[i] = utf8; /* valid while `bytes` is kept, i.e. until the next fmi2GetString */
        decref(item);
        decref(text);
        decref(bytes);
    }
    decref(r);
    if (s == fmi2OK) {
        decref(in->strings);
        in->strings = keep;
    } else {
        decref(keep);
    }
    return leave(in, gil, s);
}

static fmi2Status set_call(fmi2Component c, const char *call_name, int real, const char *method,
                           const fmi2ValueReference vr[], size_t nvr, const void *value, ToPython convert)
{
    Instance *in = live_instance(c);
    fmi2Status s;
    PyGILState_STATE gil;
    if (!in)
        return fmi2Error;
    if (!array_call(in, call_name, vr, nvr, value, &s))
        return s;
    if (enter(in, &gil) != 0)
        return fmi2Error;
    s = set_values(in, call_name, real ? in->set_real : NULL, method, vr, nvr, value, convert);
    return leave(in, gil, s);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    return set_call(c, "fmi2SetReal", 1, "set_real", vr, nvr, value, from_real);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[])
{
    return set_call(c, "fmi2SetInteger", 0, "set_integer", vr, nvr, value, from_integer);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[])
{
    return set_call(c, "fmi2SetBoolean", 0, "set_boolean", vr, nvr, value, from_boolean);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[])
{
    return set_call(c, "fmi2SetString", 0, "set_string", vr, nvr, value, from_string);
}

/* ------------------------------------------------------------------ FMI: FMU state */
static State *state_of(Instance *in, const char *call_name, fmi2FMUstate s)
{
    State *st = s;
    if (!st || st->magic != STATE_MAGIC) {
        log_msg(in, fmi2Error, "logStatusError", "%s: %s: not an FMU state of this FMU", in->name,
                call_name);
        return NULL;
    }
    return st;
}

static void drop_state(State *st)
{
    st->magic = 0;
    decref(st->value);
    decref(st->bytes);
    free(st);
}

/* *FMUstate = a new state holding value (a new reference, or NULL after a failed
 * call); a state passed in is overwritten (FMI 2.0, 2.1.8). With the GIL. */
static fmi2Status store_state(Instance *in, const char *call_name, PyObject *value, fmi2FMUstate *FMUstate)
{
    if (!value)
        return failed(in, call_name);
    State *st = calloc(1, sizeof *st);
    if (!st) {
        decref(value);
        log_msg(in, fmi2Error, "logStatusError", "%s: %s: out of memory", in->name, call_name);
        return fmi2Error;
    }
    st->magic = STATE_MAGIC;
    st->value = value;
    State *old = *FMUstate;
    if (old && old->magic == STATE_MAGIC)
        drop_state(old);
    *FMUstate = st;
    return fmi2OK;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    Instance *in = live_instance(c);
    PyGILState_STATE gil;
    if (!in)
        return fmi2Error;
    if (!FMUstate)
        return null_argument(in, "fmi2GetFMUstate", "FMUstate");
    if (enter(in, &gil) != 0)
        return fmi2Error;
    fmi2Status s = check(in, "fmi2GetFMUstate");
    if (s <= fmi2Warning) {
        PyObject *f = py.Object_GetAttrString(in->slave, "_get_fmu_state");
        PyObject *value = f ? py.Object_CallObject(f, NULL) : NULL;
        decref(f);
        fmi2Status stored = store_state(in, "fmi2GetFMUstate", value, FMUstate);
        s = stored > s ? stored : s;
    }
    return leave(in, gil, s);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    Instance *in = live_instance(c);
    PyGILState_STATE gil;
    if (!in)
        return fmi2Error;
    State *st = state_of(in, "fmi2SetFMUstate", FMUstate);
    if (!st || enter(in, &gil) != 0)
        return fmi2Error;
    fmi2Status s = check(in, "fmi2SetFMUstate");
    if (s <= fmi2Warning) {
        fmi2Status set = call_method(in, "fmi2SetFMUstate", "_set_fmu_state", st->value, NULL, NULL);
        s = set > s ? set : s;
    }
    return leave(in, gil, s);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    Instance *in = live_instance(c);
    PyGILState_STATE gil;
    if (!in)
        return fmi2Error;
    if (!FMUstate || !*FMUstate)
        return fmi2OK;
    State *st = state_of(in, "fmi2FreeFMUstate", *FMUstate);
    if (!st || enter(in, &gil) != 0)
        return fmi2Error;
    fmi2Status s = check(in, "fmi2FreeFMUstate");
    if (s <= fmi2Warning) {
        drop_state(st);
        *FMUstate = NULL;
    }
    return leave(in, gil, s);
}

/* The slave's serialization of st (kept in st->bytes) as *data, *n; with the GIL. */
static fmi2Status serialized(Instance *in, const char *call_name, State *st, char **data, Py_ssize_t *n)
{
    if (!st->bytes) {
        PyObject *f = py.Object_GetAttrString(in->slave, "_fmu_state_to_bytes");
        st->bytes = f ? call(f, st->value, NULL) : NULL;
        decref(f);
    }
    if (!st->bytes || py.Bytes_AsStringAndSize(st->bytes, data, n) != 0) {
        decref(st->bytes);
        st->bytes = NULL;
        return failed(in, call_name);
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    Instance *in = live_instance(c);
    PyGILState_STATE gil;
    if (!in)
        return fmi2Error;
    State *st = state_of(in, "fmi2SerializedFMUstateSize", FMUstate);
    if (!st)
        return fmi2Error;
    if (!size)
        return null_argument(in, "fmi2SerializedFMUstateSize", "size");
    if (enter(in, &gil) != 0)
        return fmi2Error;
    fmi2Status s = check(in, "fmi2SerializedFMUstateSize");
    if (s <= fmi2Warning) {
        char *data;
        Py_ssize_t n;
        fmi2Status got = serialized(in, "fmi2SerializedFMUstateSize", st, &data, &n);
        if (got == fmi2OK)
            *size = (size_t)n;
        s = got > s ? got : s;
    }
    return leave(in, gil, s);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size)
{
    Instance *in = live_instance(c);
    PyGILState_STATE gil;
    if (!in)
        return fmi2Error;
    State *st = state_of(in, "fmi2SerializeFMUstate", FMUstate);
    if (!st)
        return fmi2Error;
    if (!serializedState && size)
        return null_argument(in, "fmi2SerializeFMUstate", "serializedState");
    if (enter(in, &gil) != 0)
        return fmi2Error;
    fmi2Status s = check(in, "fmi2SerializeFMUstate");
    if (s <= fmi2Warning) {
        char *data;
        Py_ssize_t n;
        fmi2Status got = serialized(in, "fmi2SerializeFMUstate", st, &data, &n);
        if (got == fmi2OK && (size_t)n != size) {
            log_msg(in, fmi2Error, "logStatusError", "%s: fmi2SerializeFMUstate: size %zu, the state "
                    "has %zd bytes (fmi2SerializedFMUstateSize)", in->name, size, n);
            got = fmi2Error;
        } else if (got == fmi2OK) {
            memcpy(serializedState, data, size);
        }
        s = got > s ? got : s;
    }
    return leave(in, gil, s);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    Instance *in = live_instance(c);
    PyGILState_STATE gil;
    if (!in)
        return fmi2Error;
    if (!FMUstate || (!serializedState && size))
        return null_argument(in, "fmi2DeSerializeFMUstate", !FMUstate ? "FMUstate" : "serializedState");
    if (enter(in, &gil) != 0)
        return fmi2Error;
    fmi2Status s = check(in, "fmi2DeSerializeFMUstate");
    if (s <= fmi2Warning) {
        PyObject *bytes = py.Bytes_FromStringAndSize(serializedState, (Py_ssize_t)size);
        PyObject *f = bytes ? py.Object_GetAttrString(in->slave, "_fmu_state_from_bytes") : NULL;
        PyObject *value = f ? call(f, bytes, NULL) : NULL;
        decref(f);
        decref(bytes);
        fmi2Status stored = store_state(in, "fmi2DeSerializeFMUstate", value, FMUstate);
        s = stored > s ? stored : s;
    }
    return leave(in, gil, s);
}

/* A call this FMU does not provide: check_call first, then `status` with `why` logged. */
static fmi2Status unsupported(fmi2Component c, const char *call_name, fmi2Status status, const char *why)
{
    Instance *in = live_instance(c);
    if (!in)
        return fmi2Error;
    fmi2Status s = checked(in, call_name);
    if (s > fmi2Warning)
        return s;
    log_msg(in, status, category_of(status), "%s: %s: %s", in->name, call_name, why);
    return status;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    return unsupported(c, "fmi2GetDirectionalDerivative", fmi2Error,
                       "not provided (providesDirectionalDerivative is false)");
}

/* ------------------------------------------------------------------ FMI: co-simulation */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr, (void)nvr, (void)order, (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives", fmi2Error,
                       "not supported (canInterpolateInputs is false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr, (void)nvr, (void)order, (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives", fmi2Error,
                       "not supported (maxOutputDerivativeOrder is 0)");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    Instance *in = live_instance(c);
    PyGILState_STATE gil;
    if (!in || enter(in, &gil) != 0)
        return fmi2Error;
    fmi2Status s;
    PyObject *t = py.Float_FromDouble(currentCommunicationPoint);
    PyObject *h = py.Float_FromDouble(communicationStepSize);
    PyObject *r = t && h ? call(in->do_step, t, h) : NULL;
    decref(t);
    decref(h);
    int ok = r ? py.Object_IsTrue(r) : -1;
    decref(r);
    if (ok < 0) { /* an exception: the bookkeeping stays as it was */
        s = failed(in, "fmi2DoStep");
    } else if (ok) {
        s = fmi2OK;
        in->last_successful_time = currentCommunicationPoint + communicationStepSize;
        in->wants_to_terminate = 0;
        in->last_step_status = s;
    } else { /* the model refused the step and logged why; its state is where it was */
        s = fmi2Discard;
        in->last_successful_time = currentCommunicationPoint;
        /* FMI 2.0 4.2.3: fmi2Terminated true only when the model ends the simulation (its
         * `terminated` attribute, e.g. ground contact); a refused input is a plain discard */
        PyObject *flag = py.Object_GetAttrString(in->slave, "terminated");
        int terminated = flag ? py.Object_IsTrue(flag) : 0;
        decref(flag);
        if (!flag || terminated < 0)
            py.Err_Clear();
        in->wants_to_terminate = terminated > 0;
        in->last_step_status = s;
    }
    return leave(in, gil, s);
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    return unsupported(c, "fmi2CancelStep", fmi2Error, "no step is pending (steps are synchronous)");
}

/* fmi2Get*Status: check_call, then the one kind each answers (1), or not (0: fmi2Discard) */
static fmi2Status status_call(fmi2Component c, const char *call_name, const void *value, int answers,
                              const char *why)
{
    Instance *in = live_instance(c);
    if (!in)
        return fmi2Error;
    if (!value)
        return null_argument(in, call_name, "value");
    fmi2Status s = checked(in, call_name);
    if (s > fmi2Warning)
        return s;
    if (answers)
        return s;
    log_msg(in, fmi2Discard, "logStatusDiscard", "%s: %s: %s", in->name, call_name, why);
    return fmi2Discard;
}

/* steps never pend: the status of the last one */
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    fmi2Status r = status_call(c, "fmi2GetStatus", value, s == fmi2DoStepStatus,
                               "only fmi2DoStepStatus is available");
    if (r <= fmi2Warning && s == fmi2DoStepStatus) /* status_call found c live */
        *value = ((Instance *)c)->last_step_status;
    return r;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    fmi2Status r = status_call(c, "fmi2GetRealStatus", value, s == fmi2LastSuccessfulTime,
                               "only fmi2LastSuccessfulTime is available");
    if (r <= fmi2Warning && s == fmi2LastSuccessfulTime) /* status_call found c live */
        *value = ((Instance *)c)->last_successful_time;
    return r;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s;
    return status_call(c, "fmi2GetIntegerStatus", value, 0, "FMI 2.0 defines no integer status");
}

/* true after a step the model refused because it ended the simulation */
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    fmi2Status r = status_call(c, "fmi2GetBooleanStatus", value, s == fmi2Terminated,
                               "only fmi2Terminated is available");
    if (r <= fmi2Warning && s == fmi2Terminated) /* status_call found c live */
        *value = ((Instance *)c)->wants_to_terminate;
    return r;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    fmi2Status r = status_call(c, "fmi2GetStringStatus", value, s == fmi2PendingStatus,
                               "only fmi2PendingStatus is available");
    if (r <= fmi2Warning && s == fmi2PendingStatus)
        *value = "no step pending (steps are synchronous)";
    return r;
}

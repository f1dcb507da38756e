/* cruisefmu runtime: calling the slave (see runtime.h), for every FMI version.
 *
 * Each FMI function that reaches an instance calls a method of the pythonfmu slave
 * (components/slaves) with the GIL taken (PyGILState_Ensure/Release, so any thread of the
 * host may call). The FMI state machines live in the slave; the runtime is a transport
 * (docs/decisions.md; the contract with the slaves):
 *  - a Python exception raised by a slave method is CF_ERROR, logged as one line
 *    "<instance>: <FMI call>: <Type>: <message>" (category logStatusError). An exception
 *    class with the attribute fmi_status = "discard" or "warning" gives that status
 *    instead, logged as "<instance>: <FMI call>: <message>";
 *  - the calls answered in C first call slave.check_call("<FMI name>") when the slave
 *    has that method; an exception there is the rule above.
 * FMI 2.0: errors reach the host's logger even with logging off; FMI 3.0 calls the logger
 * only for the categories on (loggingOn, fmi3SetDebugLogging), as the standard requires.
 */
#include "runtime.h"

#include <stdarg.h>
#include <stdio.h>
#include <string.h>

/* ------------------------------------------------------------------ logging */
const char *cf_category_of(cf_status s)
{
    static const char *names[] = {"logStatusOK", "logStatusWarning", "logStatusDiscard",
                                  "logStatusError", "logStatusFatal"};
    return (unsigned)s < 5 ? names[s] : "logAll";
}

static int category_on(const Instance *in, cf_status status, const char *category)
{
    if (status >= CF_ERROR && in->errors_always)
        return 1; /* FMI 2.0: errors are always reported */
    if (!in->logging_on)
        return 0;
    if (in->n_categories == 0)
        return 1;
    int listed = 0;
    for (size_t i = 0; i < in->n_categories && !listed; i++)
        listed = !strcmp(in->categories[i], "logAll") || (category && !strcmp(in->categories[i], category));
    return in->excluded ? !listed : listed;
}

void cf_log(const Instance *in, cf_status status, const char *category, const char *fmt, ...)
{
    char text[2048];
    va_list args;
    if (!in->log || !category_on(in, status, category))
        return;
    va_start(args, fmt);
    vsnprintf(text, sizeof text, fmt, args);
    va_end(args);
    in->log(in, status, category, text);
}

/* ------------------------------------------------------------------ Python helpers */
void cf_decref(PyObject *o)
{
    if (o)
        py.DecRef(o);
}

PyObject *cf_call(PyObject *f, PyObject *a, PyObject *b)
{
    if (py.Vectorcall) {
        PyObject *argv[2] = {a, b};
        return py.Vectorcall(f, argv, b ? 2 : 1, NULL);
    }
    return py.Object_CallFunctionObjArgs(f, a, b, NULL);
}

int cf_utf8_of(PyObject *str, char *dst, size_t size)
{
    PyObject *bytes = str ? py.Unicode_AsUTF8String(str) : NULL;
    const char *s = bytes ? py.Bytes_AsString(bytes) : NULL;
    if (s)
        cf_copy(dst, size, s);
    cf_decref(bytes);
    return s ? 0 : -1;
}

/* The pending exception, cleared: its text ("Type: message", or the message alone
 * for an exception that names its status) and status (CF_ERROR, or the class's
 * fmi_status "discard"/"warning"). With the GIL. */
cf_status cf_take_exception(char *dst, size_t size)
{
    PyObject *type = NULL, *value = NULL, *tb = NULL;
    py.Err_Fetch(&type, &value, &tb);
    if (!type) {
        cf_copy(dst, size, "unknown error");
        return CF_ERROR;
    }
    py.Err_NormalizeException(&type, &value, &tb);
    char tname[128] = "Exception", text[1536] = "", wanted[16] = "";
    PyObject *name = py.Object_GetAttrString(type, "__name__");
    if (!name || cf_utf8_of(name, tname, sizeof tname) != 0)
        py.Err_Clear();
    PyObject *str = value ? py.Object_Str(value) : NULL;
    if (!str || cf_utf8_of(str, text, sizeof text) != 0)
        py.Err_Clear();
    PyObject *status = py.Object_HasAttrString(type, "fmi_status") ?
        py.Object_GetAttrString(type, "fmi_status") : NULL;
    PyObject *status_str = status ? py.Object_Str(status) : NULL;
    if (status && (!status_str || cf_utf8_of(status_str, wanted, sizeof wanted) != 0))
        wanted[0] = '\0';
    py.Err_Clear();
    cf_status s = !strcmp(wanted, "discard") ? CF_DISCARD : !strcmp(wanted, "warning") ? CF_WARNING
                : CF_ERROR;
    if (s == CF_ERROR)
        snprintf(dst, size, "%s%s%s", tname, text[0] ? ": " : "", text);
    else
        cf_copy(dst, size, text[0] ? text : tname);
    cf_decref(status_str);
    cf_decref(status);
    cf_decref(name);
    cf_decref(str);
    cf_decref(type);
    cf_decref(value);
    cf_decref(tb);
    return s;
}

/* The slave's queued log messages to the host; with the GIL. */
void cf_drain_log(Instance *in)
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
        long s = status ? py.Long_AsLong(status) : (long)CF_OK;
        char cat[128] = "", text[2048] = "(message not readable)";
        if (category && category != py.None && cf_utf8_of(category, cat, sizeof cat) != 0)
            cat[0] = '\0';
        PyObject *str = msg ? py.Object_Str(msg) : NULL;
        if (str)
            cf_utf8_of(str, text, sizeof text);
        if (py.Err_Occurred())
            py.Err_Clear();
        cf_status st = (s >= 0 && s <= CF_FATAL) ? (cf_status)s : CF_OK;
        cf_log(in, st, cat[0] ? cat : cf_category_of(st), "%s", text);
        cf_decref(status);
        cf_decref(category);
        cf_decref(msg);
        cf_decref(str);
    }
    if (py.List_SetSlice(in->queue, 0, n, NULL) != 0)
        py.Err_Clear();
}

cf_status cf_failed(Instance *in, const char *call_name)
{
    char what[1536];
    cf_status s = cf_take_exception(what, sizeof what);
    cf_drain_log(in);
    cf_log(in, s, cf_category_of(s), "%s: %s: %s", in->name, call_name, what);
    return s;
}

cf_status cf_null_argument(Instance *in, const char *call_name, const char *what)
{
    cf_log(in, CF_ERROR, "logStatusError", "%s: %s: %s is NULL", in->name, call_name, what);
    return CF_ERROR;
}

int cf_enter(Instance *in, PyGILState_STATE *gil)
{
    if (!in->slave) {
        cf_log(in, CF_ERROR, "logStatusError", "%s: the instance has no model (a reset failed)",
               in->name);
        return -1;
    }
    *gil = py.GILState_Ensure();
    return 0;
}

cf_status cf_leave(Instance *in, PyGILState_STATE gil, cf_status s)
{
    cf_drain_log(in);
    py.GILState_Release(gil);
    return s;
}

cf_status cf_check(Instance *in, const char *call_name)
{
    if (!in->check_call)
        return CF_OK;
    PyObject *name = py.Unicode_FromString(call_name);
    PyObject *r = name ? cf_call(in->check_call, name, NULL) : NULL;
    cf_decref(name);
    if (!r)
        return cf_failed(in, call_name);
    cf_decref(r);
    return CF_OK;
}

cf_status cf_checked(Instance *in, const char *call_name)
{
    PyGILState_STATE gil;
    if (cf_enter(in, &gil) != 0)
        return CF_ERROR;
    return cf_leave(in, gil, cf_check(in, call_name));
}

cf_status cf_unsupported(Instance *in, const char *call_name, cf_status status, const char *why)
{
    cf_status s = cf_checked(in, call_name);
    if (s > CF_WARNING)
        return s;
    cf_log(in, status, cf_category_of(status), "%s: %s: %s", in->name, call_name, why);
    return status;
}

/* ------------------------------------------------------------------ calls */
cf_status cf_call_method(Instance *in, const char *call_name, const char *method, PyObject *a,
                         PyObject *b, PyObject *c)
{
    PyObject *f = py.Object_GetAttrString(in->slave, method);
    PyObject *r = f ? py.Object_CallFunctionObjArgs(f, a, b, c, NULL) : NULL;
    cf_decref(f);
    if (!r)
        return cf_failed(in, call_name);
    cf_decref(r);
    return CF_OK;
}

cf_status cf_plain_call(Instance *in, const char *call_name, const char *method)
{
    PyGILState_STATE gil;
    if (cf_enter(in, &gil) != 0)
        return CF_ERROR;
    return cf_leave(in, gil, cf_call_method(in, call_name, method, NULL, NULL, NULL));
}

/* *r = slave.method(arg) (arg NULL: no argument), a new reference; or NULL and the
 * exception's status (logged). With the GIL. */
static cf_status result_of(Instance *in, const char *call_name, const char *method, PyObject *arg,
                           PyObject **r)
{
    PyObject *f = py.Object_GetAttrString(in->slave, method);
    *r = f ? py.Object_CallFunctionObjArgs(f, arg, NULL) : NULL;
    cf_decref(f);
    return *r ? CF_OK : cf_failed(in, call_name);
}

/* the n items of the sequence r converted into out; with the GIL */
static cf_status items_of(Instance *in, const char *call_name, PyObject *r, void *out, size_t n,
                          cf_from_python convert)
{
    Py_ssize_t got = py.Sequence_Size(r);
    if (got != (Py_ssize_t)n) {
        if (got < 0)
            py.Err_Clear();
        cf_log(in, CF_ERROR, "logStatusError", "%s: %s: the model returned %zd values, expected %zu",
               in->name, call_name, got, n);
        return CF_ERROR;
    }
    cf_status s = CF_OK;
    for (size_t i = 0; s == CF_OK && i < n; i++) {
        PyObject *item = py.Sequence_GetItem(r, (Py_ssize_t)i);
        if (!item || convert(item, out, i) != 0)
            s = cf_failed(in, call_name);
        cf_decref(item);
    }
    return s;
}

cf_status cf_get_reals(Instance *in, const char *call_name, const char *method, double out[],
                       size_t n)
{
    PyGILState_STATE gil;
    if (cf_enter(in, &gil) != 0)
        return CF_ERROR;
    PyObject *count = py.Long_FromUnsignedLong((unsigned long)n), *r = NULL;
    cf_status s = count ? result_of(in, call_name, method, count, &r) : cf_failed(in, call_name);
    if (r)
        s = items_of(in, call_name, r, out, n, cf_to_real);
    cf_decref(count);
    cf_decref(r);
    return cf_leave(in, gil, s);
}

cf_status cf_set_reals(Instance *in, const char *call_name, const char *method, const double x[],
                       size_t n)
{
    PyGILState_STATE gil;
    if (cf_enter(in, &gil) != 0)
        return CF_ERROR;
    PyObject *list = cf_value_list(x, n, cf_from_real);
    cf_status s = list ? cf_call_method(in, call_name, method, list, NULL, NULL)
                       : cf_failed(in, call_name);
    cf_decref(list);
    return cf_leave(in, gil, s);
}

cf_status cf_call_real(Instance *in, const char *call_name, const char *method, double x)
{
    PyGILState_STATE gil;
    if (cf_enter(in, &gil) != 0)
        return CF_ERROR;
    PyObject *arg = py.Float_FromDouble(x);
    cf_status s = arg ? cf_call_method(in, call_name, method, arg, NULL, NULL)
                      : cf_failed(in, call_name);
    cf_decref(arg);
    return cf_leave(in, gil, s);
}

/* ------------------------------------------------------------------ values */
PyObject *cf_from_vr(const void *v, size_t i)
{
    return py.Long_FromUnsignedLong(((const unsigned int *)v)[i]);
}

PyObject *cf_from_real(const void *v, size_t i)
{
    return py.Float_FromDouble(((const double *)v)[i]);
}

PyObject *cf_from_integer(const void *v, size_t i)
{
    return py.Long_FromLong(((const int *)v)[i]);
}

PyObject *cf_from_boolean(const void *v, size_t i)
{
    return py.Bool_FromLong(((const int *)v)[i] != 0);
}

PyObject *cf_from_string(const void *v, size_t i)
{
    const char *text = ((const char *const *)v)[i];
    return py.Unicode_FromString(text ? text : "");
}

PyObject *cf_value_list(const void *values, size_t n, cf_to_python convert)
{
    PyObject *list = py.List_New((Py_ssize_t)n);
    for (size_t i = 0; list && i < n; i++) {
        PyObject *x = convert(values, i);
        if (!x || py.List_SetItem(list, (Py_ssize_t)i, x) != 0) {
            cf_decref(list);
            return NULL;
        }
    }
    return list;
}

int cf_to_real(PyObject *item, void *out, size_t i)
{
    double v = py.Float_AsDouble(item);
    ((double *)out)[i] = v;
    return v == -1.0 && py.Err_Occurred() ? -1 : 0;
}

int cf_to_integer(PyObject *item, void *out, size_t i)
{
    long v = py.Long_AsLong(item);
    ((int *)out)[i] = (int)v;
    return v == -1 && py.Err_Occurred() ? -1 : 0;
}

int cf_to_boolean(PyObject *item, void *out, size_t i)
{
    int v = py.Object_IsTrue(item);
    ((int *)out)[i] = v > 0;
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

cf_status cf_get_values(Instance *in, const char *call_name, PyObject *cached, const char *name,
                        const unsigned int vr[], size_t nvr, void *out, cf_from_python convert)
{
    PyObject *vrs = cf_value_list(vr, nvr, cf_from_vr), *f = method_of(in, cached, name);
    PyObject *r = vrs && f ? cf_call(f, vrs, NULL) : NULL;
    cf_decref(vrs);
    cf_decref(f);
    if (!r)
        return cf_failed(in, call_name);
    cf_status s = items_of(in, call_name, r, out, nvr, convert);
    cf_decref(r);
    return s;
}

cf_status cf_set_values(Instance *in, const char *call_name, PyObject *cached, const char *name,
                        const unsigned int vr[], size_t nvr, const void *values,
                        cf_to_python convert)
{
    PyObject *vrs = cf_value_list(vr, nvr, cf_from_vr), *vals = cf_value_list(values, nvr, convert);
    PyObject *f = vrs && vals ? method_of(in, cached, name) : NULL;
    PyObject *r = f ? cf_call(f, vrs, vals) : NULL;
    cf_decref(vrs);
    cf_decref(vals);
    cf_decref(f);
    if (!r)
        return cf_failed(in, call_name);
    cf_decref(r);
    return CF_OK;
}

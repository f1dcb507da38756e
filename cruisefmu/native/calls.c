/* cruisefmu runtime: the shapes the FMI functions of every version share (see runtime.h).
 *
 * Each takes the host's component (fmi2Component, fmi3Instance: the Instance this copy
 * made), refuses one that is not live (CF_ERROR, nothing logged: there is no logger to
 * give it to) and a NULL array though its length is not 0 (logged), then calls the slave
 * through slave.c. fmi2*.c and fmi3*.c are these calls with their own names and C types.
 */
#include "runtime.h"

#include <stdarg.h>
#include <string.h>

Instance *cf_instance_for(void *c, const char *call_name, const void *array, size_t n,
                          const char *what, cf_status *status)
{
    Instance *in = cf_live_instance(c);
    *status = in ? CF_OK : CF_ERROR;
    if (in && n > 0 && !array) {
        *status = cf_null_argument(in, call_name, what);
        return NULL;
    }
    return in;
}

cf_status cf_plain(void *c, const char *call_name, const char *method)
{
    Instance *in = cf_live_instance(c);
    return in ? cf_plain_call(in, call_name, method) : CF_ERROR;
}

cf_status cf_get_array(void *c, const char *call_name, const char *method, double out[], size_t n,
                       const char *what)
{
    cf_status s;
    Instance *in = cf_instance_for(c, call_name, out, n, what, &s);
    return in ? cf_get_reals(in, call_name, method, out, n) : s;
}

cf_status cf_set_array(void *c, const char *call_name, const char *method, const double x[],
                       size_t n, const char *what)
{
    cf_status s;
    Instance *in = cf_instance_for(c, call_name, x, n, what, &s);
    return in ? cf_set_reals(in, call_name, method, x, n) : s;
}

cf_status cf_real_call(void *c, const char *call_name, const char *method, double x)
{
    Instance *in = cf_live_instance(c);
    return in ? cf_call_real(in, call_name, method, x) : CF_ERROR;
}

cf_status cf_refuse(void *c, const char *call_name, const char *why)
{
    Instance *in = cf_live_instance(c);
    return in ? cf_unsupported(in, call_name, CF_ERROR, why) : CF_ERROR;
}

/* ------------------------------------------------------------------ variables */
Instance *cf_variables_instance(void *c, const char *call_name, const void *vr, size_t nvr,
                                    const void *values, cf_status *status)
{
    Instance *in = cf_live_instance(c);
    *status = in ? CF_OK : CF_ERROR;
    if (!in || nvr == 0)
        return NULL;
    if (!vr || !values) {
        *status = cf_null_argument(in, call_name, !vr ? "vr" : "value");
        return NULL;
    }
    return in;
}

cf_status cf_get_variables(void *c, const char *call_name, int real, const char *method,
                           const unsigned int vr[], size_t nvr, void *out, cf_from_python convert)
{
    cf_status s;
    PyGILState_STATE gil;
    Instance *in = cf_variables_instance(c, call_name, vr, nvr, out, &s);
    if (!in)
        return s;
    if (cf_enter(in, &gil) != 0)
        return CF_ERROR;
    s = cf_get_values(in, call_name, real ? in->get_real : NULL, method, vr, nvr, out, convert);
    return cf_leave(in, gil, s);
}

cf_status cf_set_variables(void *c, const char *call_name, int real, const char *method,
                           const unsigned int vr[], size_t nvr, const void *values,
                           cf_to_python convert)
{
    cf_status s;
    PyGILState_STATE gil;
    Instance *in = cf_variables_instance(c, call_name, vr, nvr, values, &s);
    if (!in)
        return s;
    if (cf_enter(in, &gil) != 0)
        return CF_ERROR;
    s = cf_set_values(in, call_name, real ? in->set_real : NULL, method, vr, nvr, values, convert);
    return cf_leave(in, gil, s);
}

PyObject *cf_optional_float(int defined, double value)
{
    if (defined)
        return py.Float_FromDouble(value);
    py.IncRef(py.None);
    return py.None;
}

/* ------------------------------------------------------------------ a call with results */
/* the next argument of `args` as a Python object (new reference or NULL) */
static PyObject *argument(char kind, va_list *args)
{
    if (kind == 'b')
        return py.Bool_FromLong(va_arg(*args, int) != 0);
    return py.Float_FromDouble(va_arg(*args, double));
}

/* item (of a result) into the next pointer, per its kind: 0, or -1 with an exception */
static int result(PyObject *item, char kind, va_list *args)
{
    if (kind == 'b') {
        int v = py.Object_IsTrue(item);
        *va_arg(*args, int *) = v > 0;
        return v < 0 ? -1 : 0;
    }
    if (kind == 'z') {
        long v = py.Long_AsLong(item);
        *va_arg(*args, size_t *) = v > 0 ? (size_t)v : 0;
        return v == -1 && py.Err_Occurred() ? -1 : 0;
    }
    return cf_to_real(item, va_arg(*args, double *), 0);
}

cf_status cf_results_call(Instance *in, const char *call_name, const char *method, const char *args,
                          const char *kinds, ...)
{
    PyGILState_STATE gil;
    if (cf_enter(in, &gil) != 0)
        return CF_ERROR;
    va_list ap;
    va_start(ap, kinds);
    PyObject *a[4] = {NULL, NULL, NULL, NULL}, *r = NULL;
    size_t n_args = strlen(args), n = strlen(kinds);
    int ok = n_args < 4;
    for (size_t i = 0; ok && i < n_args; i++)
        ok = (a[i] = argument(args[i], &ap)) != NULL;
    PyObject *f = ok ? py.Object_GetAttrString(in->slave, method) : NULL;
    r = f ? py.Object_CallFunctionObjArgs(f, a[0], a[1], a[2], NULL) : NULL;
    cf_decref(f);
    for (size_t i = 0; i < n_args && i < 4; i++)
        cf_decref(a[i]);
    cf_status s = r ? CF_OK : cf_failed(in, call_name);
    if (r && py.Sequence_Size(r) != (Py_ssize_t)n) {
        py.Err_Clear();
        cf_log(in, CF_ERROR, "logStatusError", "%s: %s: the model returned no %zu results",
               in->name, call_name, n);
        s = CF_ERROR;
    }
    for (size_t i = 0; s == CF_OK && i < n; i++) {
        PyObject *item = py.Sequence_GetItem(r, (Py_ssize_t)i);
        if (!item || result(item, kinds[i], &ap) != 0)
            s = cf_failed(in, call_name);
        cf_decref(item);
    }
    va_end(ap);
    cf_decref(r);
    return cf_leave(in, gil, s);
}

cf_status cf_completed_step(void *c, const char *call_name, int no_set, const void *enter_event,
                            const void *terminate_simulation, int *enter, int *terminate)
{
    cf_status s;
    Instance *in = cf_instance_for(c, call_name, enter_event, 1, "enterEventMode", &s);
    if (!in)
        return s;
    if (!terminate_simulation)
        return cf_null_argument(in, call_name, "terminateSimulation");
    return cf_results_call(in, call_name, "completed_integrator_step", "b", "bb", no_set, enter,
                           terminate);
}

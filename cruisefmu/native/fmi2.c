/* cruisefmu runtime: the FMI 2.0 functions both interfaces share (see runtime.h):
 * instantiation and the life cycle, logging, the initialization, the variables, FMU states.
 *
 * Each function finds its instance (cf_live_instance: a component this copy did not make
 * or has freed is refused) and calls the slave through slave.c, instance.c and
 * fmu_state.c; the FMI state machine of the interface the host instantiated
 * (fmi2CoSimulation or fmi2ModelExchange) is the slave's (docs/decisions.md). No call
 * raises into the host; fmi2Instantiate returns NULL with one logged message (fmi2Fatal,
 * category logStatusFatal) naming what is missing. The Co-Simulation functions are in
 * fmi2_cs.c, the Model Exchange ones in fmi2_me.c.
 */
#include "runtime.h"

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

_Static_assert((int)CF_OK == (int)fmi2OK && (int)CF_WARNING == (int)fmi2Warning
               && (int)CF_DISCARD == (int)fmi2Discard && (int)CF_ERROR == (int)fmi2Error
               && (int)CF_FATAL == (int)fmi2Fatal, "cf_status is fmi2Status");
_Static_assert(sizeof(fmi2ValueReference) == sizeof(unsigned int) && sizeof(fmi2Real) == sizeof(double)
               && sizeof(fmi2Integer) == sizeof(int) && sizeof(fmi2Boolean) == sizeof(int),
               "slave.c converts FMI 2.0's C types");

/* ------------------------------------------------------------------ the host's logger */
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

/* in->log of an FMI 2.0 instance */
static void host_log(const Instance *in, cf_status status, const char *category, const char *text)
{
    log_to(in->host, in->name, (fmi2Status)status, category, "%s", text);
}

/* ------------------------------------------------------------------ common functions */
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
    const char *interface = fmuType == fmi2CoSimulation ? "coSimulation"
                          : fmuType == fmi2ModelExchange ? "modelExchange" : NULL;
    char err[3072] = "";
    if (!functions)
        return NULL; /* nowhere to report to */
    if (!interface) {
        log_to(functions, name, fmi2Fatal, "logStatusFatal", "%s: fmi2Instantiate: fmuType %d is "
               "neither fmi2ModelExchange (0) nor fmi2CoSimulation (1)", name, (int)fmuType);
        return NULL;
    }
    fmi2CallbackFunctions *host = malloc(sizeof *host);
    if (!host) {
        log_to(functions, name, fmi2Fatal, "logStatusFatal", "%s: fmi2Instantiate: out of memory", name);
        return NULL;
    }
    memcpy(host, functions, sizeof *host);
    Instance *in = cf_instance_new(name, interface, "2.0", fmuResourceLocation, fmuGUID, host_log,
                                   host, visible, loggingOn, err, sizeof err);
    if (!in)
        log_to(functions, name, fmi2Fatal, "logStatusFatal", "%s: fmi2Instantiate: %s", name, err);
    return in;
}

void fmi2FreeInstance(fmi2Component c)
{
    cf_instance_free(c);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    Instance *in = cf_live_instance(c);
    if (!in)
        return fmi2Error;
    if (nCategories > 0 && !categories)
        return (fmi2Status)cf_null_argument(in, "fmi2SetDebugLogging", "categories");
    cf_status s = cf_checked(in, "fmi2SetDebugLogging");
    if (s > CF_WARNING)
        return (fmi2Status)s;
    if (cf_set_logging(in, loggingOn, nCategories, categories) != CF_OK)
        return fmi2Error;
    return (fmi2Status)s;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    Instance *in = cf_live_instance(c);
    PyGILState_STATE gil;
    if (!in || cf_enter(in, &gil) != 0)
        return fmi2Error;
    PyObject *start = py.Float_FromDouble(startTime);
    PyObject *stop = cf_optional_float(stopTimeDefined, stopTime);
    PyObject *tol = cf_optional_float(toleranceDefined, tolerance);
    cf_status s = start && stop && tol
        ? cf_call_method(in, "fmi2SetupExperiment", "setup_experiment", start, stop, tol)
        : cf_failed(in, "fmi2SetupExperiment");
    cf_decref(start);
    cf_decref(stop);
    cf_decref(tol);
    return (fmi2Status)cf_leave(in, gil, s);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    return (fmi2Status)cf_plain(c, "fmi2EnterInitializationMode", "enter_initialization_mode");
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    return (fmi2Status)cf_plain(c, "fmi2ExitInitializationMode", "exit_initialization_mode");
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    return (fmi2Status)cf_plain(c, "fmi2Terminate", "terminate");
}

fmi2Status fmi2Reset(fmi2Component c)
{
    Instance *in = cf_live_instance(c);
    return in ? (fmi2Status)cf_instance_reset(in, "fmi2Reset") : fmi2Error;
}

/* ------------------------------------------------------------------ variables */
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    return (fmi2Status)cf_get_variables(c, "fmi2GetReal", 1, "get_real", vr, nvr, value, cf_to_real);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    return (fmi2Status)cf_get_variables(c, "fmi2GetInteger", 0, "get_integer", vr, nvr, value,
                                        cf_to_integer);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    return (fmi2Status)cf_get_variables(c, "fmi2GetBoolean", 0, "get_boolean", vr, nvr, value,
                                        cf_to_boolean);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    cf_status s;
    PyGILState_STATE gil;
    Instance *in = cf_variables_instance(c, "fmi2GetString", vr, nvr, value, &s);
    if (!in)
        return (fmi2Status)s;
    if (cf_enter(in, &gil) != 0)
        return fmi2Error;
    PyObject *vrs = cf_value_list(vr, nvr, cf_from_vr), *f = py.Object_GetAttrString(in->slave, "get_string");
    PyObject *r = vrs && f ? cf_call(f, vrs, NULL) : NULL;
    PyObject *keep = py.List_New(0);
    cf_status got = CF_OK;
    cf_decref(vrs);
    cf_decref(f);
    if (!r || !keep) {
        got = cf_failed(in, "fmi2GetString");
    } else if (py.Sequence_Size(r) != (Py_ssize_t)nvr) {
        py.Err_Clear();
        cf_log(in, CF_ERROR, "logStatusError", "%s: fmi2GetString: the model returned a wrong "
               "number of values", in->name);
        got = CF_ERROR;
    }
    for (size_t i = 0; got == CF_OK && i < nvr; i++) {
        PyObject *item = py.Sequence_GetItem(r, (Py_ssize_t)i);
        PyObject *text = item ? py.Object_Str(item) : NULL;
        PyObject *bytes = text ? py.Unicode_AsUTF8String(text) : NULL;
        const char *utf8 = bytes ? py.Bytes_AsString(bytes) : NULL;
        if (!utf8 || py.List_Append(keep, bytes) != 0)
            got = cf_failed(in, "fmi2GetString");
        else
            value[i] = utf8; /* valid while `bytes` is kept, i.e. until the next fmi2GetString */
        cf_decref(item);
        cf_decref(text);
        cf_decref(bytes);
    }
    cf_decref(r);
    if (got == CF_OK) {
        cf_decref(in->strings);
        in->strings = keep;
    } else {
        cf_decref(keep);
    }
    return (fmi2Status)cf_leave(in, gil, got);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    return (fmi2Status)cf_set_variables(c, "fmi2SetReal", 1, "set_real", vr, nvr, value, cf_from_real);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[])
{
    return (fmi2Status)cf_set_variables(c, "fmi2SetInteger", 0, "set_integer", vr, nvr, value,
                                        cf_from_integer);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[])
{
    return (fmi2Status)cf_set_variables(c, "fmi2SetBoolean", 0, "set_boolean", vr, nvr, value,
                                        cf_from_boolean);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[])
{
    return (fmi2Status)cf_set_variables(c, "fmi2SetString", 0, "set_string", vr, nvr, value,
                                        cf_from_string);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    return (fmi2Status)cf_refuse(c, "fmi2GetDirectionalDerivative",
                                 "not provided (providesDirectionalDerivative is false)");
}

/* ------------------------------------------------------------------ FMU state */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    return (fmi2Status)cf_get_state(c, "fmi2GetFMUstate", (void **)FMUstate);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    return (fmi2Status)cf_set_state(c, "fmi2SetFMUstate", FMUstate);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    return (fmi2Status)cf_free_state(c, "fmi2FreeFMUstate", (void **)FMUstate);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    return (fmi2Status)cf_state_size(c, "fmi2SerializedFMUstateSize", FMUstate, size);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size)
{
    return (fmi2Status)cf_serialize_state(c, "fmi2SerializeFMUstate", FMUstate, serializedState,
                                          size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    return (fmi2Status)cf_deserialize_state(c, "fmi2DeSerializeFMUstate", serializedState, size,
                                            (void **)FMUstate);
}

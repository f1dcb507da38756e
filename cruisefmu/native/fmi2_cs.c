/* cruisefmu runtime: the FMI 2.0 Co-Simulation functions (see runtime.h and fmi2.c).
 *
 * fmi2DoStep calls slave.do_step(t, h): True is fmi2OK, False a step the model refused and
 * logged (fmi2Discard; fmi2Terminated when the slave's `terminated` says it ended the
 * simulation), an exception the rule of slave.c. Steps are synchronous: the status
 * inquiries answer from the runtime's bookkeeping of the last step (last successful time,
 * last status, terminated), which a failed call leaves as it was; they, cancel and the
 * output derivatives ask slave.check_call first, so an instance of Model Exchange refuses
 * them too. fmi2SetRealInputDerivatives goes to the slave where it interpolates its inputs
 * (whose state machine refuses it as check_call would), else it is refused the same way.
 */
#include "runtime.h"

#include "fmi2Functions.h"

static fmi2Status unsupported(fmi2Component c, const char *call_name, const char *why)
{
    return (fmi2Status)cf_refuse(c, call_name, why);
}

/* 1 when the slave takes input derivatives (its set_real_input_derivatives: the FMUs that
 * declare canInterpolateInputs), 0 when not, -1 (logged) when the instance has no slave */
static int interpolates(Instance *in)
{
    PyGILState_STATE gil;
    if (cf_enter(in, &gil) != 0)
        return -1;
    int has = py.Object_HasAttrString(in->slave, "set_real_input_derivatives");
    cf_leave(in, gil, CF_OK);
    return has;
}

/* slave.set_real_input_derivatives(vrs, orders, values), which checks the state and every
 * reference, order and value (docs/fmus.md, "Input derivatives"); the others refuse it */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    static const char *call_name = "fmi2SetRealInputDerivatives";
    Instance *in = cf_live_instance(c);
    if (!in)
        return fmi2Error;
    int has = interpolates(in);
    if (has < 0)
        return fmi2Error;
    if (!has)
        return unsupported(c, call_name, "not supported (canInterpolateInputs is false)");
    cf_status s;
    if (!cf_variables_instance(c, call_name, vr, nvr, value, &s))
        return (fmi2Status)s;
    if (!order)
        return (fmi2Status)cf_null_argument(in, call_name, "order");
    PyGILState_STATE gil;
    if (cf_enter(in, &gil) != 0)
        return fmi2Error;
    PyObject *vrs = cf_value_list(vr, nvr, cf_from_vr);
    PyObject *orders = cf_value_list(order, nvr, cf_from_integer);
    PyObject *values = cf_value_list(value, nvr, cf_from_real);
    s = vrs && orders && values
        ? cf_call_method(in, call_name, "set_real_input_derivatives", vrs, orders, values)
        : cf_failed(in, call_name);
    cf_decref(vrs);
    cf_decref(orders);
    cf_decref(values);
    return (fmi2Status)cf_leave(in, gil, s);
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr, (void)nvr, (void)order, (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives", "not supported (maxOutputDerivativeOrder is 0)");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    Instance *in = cf_live_instance(c);
    PyGILState_STATE gil;
    if (!in || cf_enter(in, &gil) != 0)
        return fmi2Error;
    cf_status s;
    PyObject *t = py.Float_FromDouble(currentCommunicationPoint);
    PyObject *h = py.Float_FromDouble(communicationStepSize);
    PyObject *r = t && h ? cf_call(in->do_step, t, h) : NULL;
    cf_decref(t);
    cf_decref(h);
    int ok = r ? py.Object_IsTrue(r) : -1;
    cf_decref(r);
    if (ok < 0) { /* an exception: the bookkeeping stays as it was */
        s = cf_failed(in, "fmi2DoStep");
    } else if (ok) {
        s = CF_OK;
        in->last_successful_time = currentCommunicationPoint + communicationStepSize;
        in->wants_to_terminate = 0;
        in->last_step_status = s;
    } else { /* the model refused the step and logged why; its state is where it was */
        s = CF_DISCARD;
        in->last_successful_time = currentCommunicationPoint;
        /* FMI 2.0 4.2.3: fmi2Terminated true only when the model ends the simulation (its
         * `terminated` attribute, e.g. ground contact); a refused input is a plain discard */
        PyObject *flag = py.Object_GetAttrString(in->slave, "terminated");
        int terminated = flag ? py.Object_IsTrue(flag) : 0;
        cf_decref(flag);
        if (!flag || terminated < 0)
            py.Err_Clear();
        in->wants_to_terminate = terminated > 0;
        in->last_step_status = s;
    }
    return (fmi2Status)cf_leave(in, gil, s);
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    return unsupported(c, "fmi2CancelStep", "no step is pending (steps are synchronous)");
}

/* what each fmi2Get*Status answers: one kind, from the bookkeeping of the last step */
typedef enum { STEP_STATUS, LAST_TIME, NO_INTEGER, TERMINATED, PENDING } Answer;
static const struct {
    fmi2StatusKind kind;
    const char *call_name, *why;
} ANSWERS[] = {
    {fmi2DoStepStatus, "fmi2GetStatus", "only fmi2DoStepStatus is available"},
    {fmi2LastSuccessfulTime, "fmi2GetRealStatus", "only fmi2LastSuccessfulTime is available"},
    {(fmi2StatusKind)-1, "fmi2GetIntegerStatus", "FMI 2.0 defines no integer status"},
    {fmi2Terminated, "fmi2GetBooleanStatus", "only fmi2Terminated is available"},
    {fmi2PendingStatus, "fmi2GetStringStatus", "only fmi2PendingStatus is available"},
};

/* fmi2Get*Status: check_call, then its one kind written into value, or fmi2Discard */
static fmi2Status status_call(fmi2Component c, Answer answer, fmi2StatusKind kind, void *value)
{
    const char *call_name = ANSWERS[answer].call_name;
    Instance *in = cf_live_instance(c);
    if (!in)
        return fmi2Error;
    if (!value)
        return (fmi2Status)cf_null_argument(in, call_name, "value");
    fmi2Status s = (fmi2Status)cf_checked(in, call_name);
    if (s > fmi2Warning)
        return s;
    if (kind != ANSWERS[answer].kind || answer == NO_INTEGER) {
        cf_log(in, CF_DISCARD, "logStatusDiscard", "%s: %s: %s", in->name, call_name,
               ANSWERS[answer].why);
        return fmi2Discard;
    }
    if (answer == STEP_STATUS) /* steps never pend: the status of the last one */
        *(fmi2Status *)value = (fmi2Status)in->last_step_status;
    else if (answer == LAST_TIME)
        *(fmi2Real *)value = in->last_successful_time;
    else if (answer == TERMINATED) /* after a step the model refused as it ended the simulation */
        *(fmi2Boolean *)value = in->wants_to_terminate;
    else
        *(fmi2String *)value = "no step pending (steps are synchronous)";
    return s;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    return status_call(c, STEP_STATUS, s, value);
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    return status_call(c, LAST_TIME, s, value);
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    return status_call(c, NO_INTEGER, s, value);
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    return status_call(c, TERMINATED, s, value);
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    return status_call(c, PENDING, s, value);
}

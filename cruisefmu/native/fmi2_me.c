/* cruisefmu runtime: the FMI 2.0 Model Exchange functions (see runtime.h and fmi2.c).
 *
 * Each is one call of the slave's method of the same job
 * (components/slaves/model_exchange.py), which checks the Model Exchange state machine and
 * its arguments (the number of states or event indicators, finite values) and changes
 * nothing when it refuses; the arrays are copied in and out here. The model-side interface
 * behind them (states, derivatives, nominals, event indicators, modes) is the one
 * Co-Simulation integrates (docs/fmus.md).
 */
#include "runtime.h"

#include "fmi2Functions.h"

/* the instance of an array call, or NULL (and *status) when c is not live or the array
 * is NULL though n > 0 */
static Instance *array_call(fmi2Component c, const char *call_name, const void *array, size_t n,
                            const char *what, fmi2Status *status)
{
    Instance *in = cf_live_instance(c);
    *status = fmi2Error;
    if (in && n > 0 && !array) {
        *status = (fmi2Status)cf_null_argument(in, call_name, what);
        return NULL;
    }
    return in;
}

static fmi2Status get_array(fmi2Component c, const char *call_name, const char *method,
                            fmi2Real out[], size_t n, const char *what)
{
    fmi2Status s;
    Instance *in = array_call(c, call_name, out, n, what, &s);
    return in ? (fmi2Status)cf_get_reals(in, call_name, method, out, n) : s;
}

static fmi2Status plain_call(fmi2Component c, const char *call_name, const char *method)
{
    Instance *in = cf_live_instance(c);
    return in ? (fmi2Status)cf_plain_call(in, call_name, method) : fmi2Error;
}

fmi2Status fmi2EnterEventMode(fmi2Component c)
{
    return plain_call(c, "fmi2EnterEventMode", "enter_event_mode");
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *fmi2eventInfo)
{
    fmi2Status s;
    Instance *in = array_call(c, "fmi2NewDiscreteStates", fmi2eventInfo, 1, "fmi2eventInfo", &s);
    if (!in)
        return s;
    int needed, terminate, nominals, values, defined;
    double next;
    s = (fmi2Status)cf_call_results(in, "fmi2NewDiscreteStates", "new_discrete_states", -1, "bbbbbd",
                                    &needed, &terminate, &nominals, &values, &defined, &next);
    if (s <= fmi2Warning) {
        fmi2eventInfo->newDiscreteStatesNeeded = needed;
        fmi2eventInfo->terminateSimulation = terminate;
        fmi2eventInfo->nominalsOfContinuousStatesChanged = nominals;
        fmi2eventInfo->valuesOfContinuousStatesChanged = values;
        fmi2eventInfo->nextEventTimeDefined = defined;
        fmi2eventInfo->nextEventTime = next;
    }
    return s;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c)
{
    return plain_call(c, "fmi2EnterContinuousTimeMode", "enter_continuous_time_mode");
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation)
{
    fmi2Status s;
    const char *call_name = "fmi2CompletedIntegratorStep";
    Instance *in = array_call(c, call_name, enterEventMode, 1, "enterEventMode", &s);
    if (!in)
        return s;
    if (!terminateSimulation)
        return (fmi2Status)cf_null_argument(in, call_name, "terminateSimulation");
    int enter, terminate;
    s = (fmi2Status)cf_call_results(in, call_name, "completed_integrator_step",
                                    noSetFMUStatePriorToCurrentPoint != 0, "bb", &enter, &terminate);
    if (s <= fmi2Warning) {
        *enterEventMode = enter;
        *terminateSimulation = terminate;
    }
    return s;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time)
{
    Instance *in = cf_live_instance(c);
    return in ? (fmi2Status)cf_call_real(in, "fmi2SetTime", "set_time", time) : fmi2Error;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx)
{
    fmi2Status s;
    Instance *in = array_call(c, "fmi2SetContinuousStates", x, nx, "x", &s);
    return in ? (fmi2Status)cf_set_reals(in, "fmi2SetContinuousStates", "set_continuous_states", x, nx)
              : s;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx)
{
    return get_array(c, "fmi2GetContinuousStates", "get_continuous_states", x, nx, "x");
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx)
{
    return get_array(c, "fmi2GetDerivatives", "get_derivatives", derivatives, nx, "derivatives");
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx)
{
    return get_array(c, "fmi2GetNominalsOfContinuousStates", "get_nominals_of_continuous_states",
                     x_nominal, nx, "x_nominal");
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni)
{
    return get_array(c, "fmi2GetEventIndicators", "get_event_indicators", eventIndicators, ni,
                     "eventIndicators");
}

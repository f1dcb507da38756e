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

fmi2Status fmi2EnterEventMode(fmi2Component c)
{
    return (fmi2Status)cf_plain(c, "fmi2EnterEventMode", "enter_event_mode");
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *fmi2eventInfo)
{
    cf_status s;
    Instance *in = cf_instance_for(c, "fmi2NewDiscreteStates", fmi2eventInfo, 1, "fmi2eventInfo", &s);
    if (!in)
        return (fmi2Status)s;
    int needed, terminate, nominals, values, defined;
    double next;
    s = cf_results_call(in, "fmi2NewDiscreteStates", "new_discrete_states", "", "bbbbbd", &needed,
                        &terminate, &nominals, &values, &defined, &next);
    if (s <= CF_WARNING) {
        fmi2eventInfo->newDiscreteStatesNeeded = needed;
        fmi2eventInfo->terminateSimulation = terminate;
        fmi2eventInfo->nominalsOfContinuousStatesChanged = nominals;
        fmi2eventInfo->valuesOfContinuousStatesChanged = values;
        fmi2eventInfo->nextEventTimeDefined = defined;
        fmi2eventInfo->nextEventTime = next;
    }
    return (fmi2Status)s;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c)
{
    return (fmi2Status)cf_plain(c, "fmi2EnterContinuousTimeMode", "enter_continuous_time_mode");
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation)
{
    int enter, terminate;
    cf_status s = cf_completed_step(c, "fmi2CompletedIntegratorStep",
                                    noSetFMUStatePriorToCurrentPoint != 0, enterEventMode,
                                    terminateSimulation, &enter, &terminate);
    if (s <= CF_WARNING) {
        *enterEventMode = enter;
        *terminateSimulation = terminate;
    }
    return (fmi2Status)s;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time)
{
    return (fmi2Status)cf_real_call(c, "fmi2SetTime", "set_time", time);
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx)
{
    return (fmi2Status)cf_set_array(c, "fmi2SetContinuousStates", "set_continuous_states", x, nx,
                                    "x");
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx)
{
    return (fmi2Status)cf_get_array(c, "fmi2GetContinuousStates", "get_continuous_states", x, nx,
                                    "x");
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx)
{
    return (fmi2Status)cf_get_array(c, "fmi2GetDerivatives", "get_derivatives", derivatives, nx,
                                    "derivatives");
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx)
{
    return (fmi2Status)cf_get_array(c, "fmi2GetNominalsOfContinuousStates",
                                    "get_nominals_of_continuous_states", x_nominal, nx, "x_nominal");
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni)
{
    return (fmi2Status)cf_get_array(c, "fmi2GetEventIndicators", "get_event_indicators",
                                    eventIndicators, ni, "eventIndicators");
}

/* cruisefmu runtime: the FMI 3.0 Model Exchange functions (see runtime.h and fmi3.c).
 *
 * Each is one call of the slave method of its FMI 2.0 counterpart
 * (components/slaves/model_exchange.py: fmi3GetContinuousStateDerivatives is
 * get_derivatives), which checks the FMI 3.0 state machine and the arguments and changes
 * nothing when it refuses; fmi3GetNumberOfContinuousStates and
 * fmi3GetNumberOfEventIndicators answer the slave's numbers. fmi3EnterEventMode and
 * fmi3UpdateDiscreteStates, which Co-Simulation with an event mode would share, are in
 * fmi3.c.
 */
#include "runtime.h"

#include "fmi3Functions.h"

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance)
{
    return (fmi3Status)cf_plain(instance, "fmi3EnterContinuousTimeMode",
                                "enter_continuous_time_mode");
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance,
                                       fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    int enter, terminate;
    cf_status s = cf_completed_step(instance, "fmi3CompletedIntegratorStep",
                                    noSetFMUStatePriorToCurrentPoint, enterEventMode,
                                    terminateSimulation, &enter, &terminate);
    if (s <= CF_WARNING) {
        *enterEventMode = enter != 0;
        *terminateSimulation = terminate != 0;
    }
    return (fmi3Status)s;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{
    return (fmi3Status)cf_real_call(instance, "fmi3SetTime", "set_time", time);
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    return (fmi3Status)cf_set_array(instance, "fmi3SetContinuousStates", "set_continuous_states",
                                    continuousStates, nContinuousStates, "continuousStates");
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates)
{
    return (fmi3Status)cf_get_array(instance, "fmi3GetContinuousStateDerivatives",
                                    "get_derivatives", derivatives, nContinuousStates,
                                    "derivatives");
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[],
                                  size_t nEventIndicators)
{
    return (fmi3Status)cf_get_array(instance, "fmi3GetEventIndicators", "get_event_indicators",
                                    eventIndicators, nEventIndicators, "eventIndicators");
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    return (fmi3Status)cf_get_array(instance, "fmi3GetContinuousStates", "get_continuous_states",
                                    continuousStates, nContinuousStates, "continuousStates");
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates)
{
    return (fmi3Status)cf_get_array(instance, "fmi3GetNominalsOfContinuousStates",
                                    "get_nominals_of_continuous_states", nominals,
                                    nContinuousStates, "nominals");
}

/* fmi3GetNumberOf*: the slave's count into *n */
static fmi3Status count(fmi3Instance instance, const char *call_name, const char *method, size_t *n,
                        const char *what)
{
    cf_status s;
    Instance *in = cf_instance_for(instance, call_name, n, 1, what, &s);
    return in ? (fmi3Status)cf_results_call(in, call_name, method, "", "z", n) : (fmi3Status)s;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators)
{
    return count(instance, "fmi3GetNumberOfEventIndicators", "get_number_of_event_indicators",
                 nEventIndicators, "nEventIndicators");
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates)
{
    return count(instance, "fmi3GetNumberOfContinuousStates", "get_number_of_continuous_states",
                 nContinuousStates, "nContinuousStates");
}

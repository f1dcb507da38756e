/* cruisefmu runtime: the FMI 3.0 Co-Simulation functions (see runtime.h and fmi3.c).
 *
 * fmi3DoStep calls slave.do_step3(t, h) -> (discarded, terminateSimulation,
 * lastSuccessfulTime): a step done is fmi3OK with lastSuccessfulTime t + h; a step the model
 * refused and logged is fmi3Discard, the FMU where it was (still stepMode, a host may retry
 * another step); the end of the simulation by the model (the airframe's ground contact) is
 * fmi3OK with terminateSimulation true and lastSuccessfulTime the moment it ended. Steps
 * never return early (canReturnEarlyAfterIntermediateUpdate and mightReturnEarlyFromDoStep
 * are false: earlyReturn is always false) and the event mode is not used (hasEventMode is
 * false: eventHandlingNeeded is always false, and fmi3EnterStepMode is never allowed).
 */
#include "runtime.h"

#include "fmi3Functions.h"

fmi3Status fmi3EnterStepMode(fmi3Instance instance)
{
    return (fmi3Status)cf_refuse(instance, "fmi3EnterStepMode", "the event mode is not used");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[],
                                    fmi3Float64 values[], size_t nValues)
{
    (void)valueReferences, (void)nValueReferences, (void)orders, (void)values, (void)nValues;
    return (fmi3Status)cf_refuse(instance, "fmi3GetOutputDerivatives",
                                 "not provided (maxOutputDerivativeOrder is 0)");
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    const char *call_name = "fmi3DoStep";
    fmi3Boolean *flags[] = {eventHandlingNeeded, terminateSimulation, earlyReturn};
    static const char *const what[] = {"eventHandlingNeeded", "terminateSimulation", "earlyReturn"};
    cf_status s;
    Instance *in = cf_instance_for(instance, call_name, lastSuccessfulTime, 1, "lastSuccessfulTime",
                                   &s);
    for (int i = 0; in && i < 3; i++)
        if (!flags[i])
            return (fmi3Status)cf_null_argument(in, call_name, what[i]);
    if (!in)
        return (fmi3Status)s;
    int discarded, terminate;
    double last;
    s = cf_results_call(in, call_name, "do_step3", "dd", "bbd", currentCommunicationPoint,
                        communicationStepSize, &discarded, &terminate, &last);
    if (s > CF_WARNING)
        return (fmi3Status)s;
    *eventHandlingNeeded = fmi3False;
    *earlyReturn = fmi3False;
    *terminateSimulation = terminate != 0;
    *lastSuccessfulTime = last;
    return discarded ? fmi3Discard : (fmi3Status)s;
}

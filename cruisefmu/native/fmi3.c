/* cruisefmu runtime: the FMI 3.0 functions both interfaces share (see runtime.h):
 * instantiation and the life cycle, logging, the initialization, FMU states, and the
 * functions of the features these FMUs do not have (clocks, structural parameters,
 * partial derivatives, per-element dependencies, Scheduled Execution).
 *
 * As fmi2*.c, each function finds its instance (a component this copy did not make or has
 * freed is refused) and calls the slave through the glue every version shares; the FMI
 * 3.0 state machine of the interface the host instantiated is the slave's (fmi_version
 * "3.0", components/slaves/fmi3_states.py). No call raises into the host. The logger is
 * called only for the categories on (FMI 3.0: nothing with loggingOn false) with one line
 * that is not a format (a '#' doubled: the standard's escape of value references);
 * fmi3Instantiate* returns NULL with one message (fmi3Error, category logStatusError)
 * naming what is missing. The getters and setters are in fmi3_values.c, the Co-Simulation
 * functions in fmi3_cs.c, the Model Exchange ones in fmi3_me.c.
 */
#include "runtime.h"

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

_Static_assert((int)CF_OK == (int)fmi3OK && (int)CF_WARNING == (int)fmi3Warning
               && (int)CF_DISCARD == (int)fmi3Discard && (int)CF_ERROR == (int)fmi3Error
               && (int)CF_FATAL == (int)fmi3Fatal, "cf_status is fmi3Status");

/* ------------------------------------------------------------------ the host's logger */
typedef struct {
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback log;
} Host;

/* The message for FMI 3.0's logger: newlines to spaces, every '#' doubled (a '#' not
 * doubled would start a value reference, FMI 3.0 section 2.3.1), trailing blanks dropped. */
static void as_message(char *dst, size_t size, const char *msg)
{
    size_t n = 0;
    for (const char *p = msg; *p && n + 3 < size; p++) {
        if (*p == '#')
            dst[n++] = '#';
        dst[n++] = (*p == '\n' || *p == '\r') ? ' ' : *p;
    }
    while (n > 0 && dst[n - 1] == ' ')
        n--;
    dst[n] = '\0';
}

__attribute__((format(printf, 5, 6)))
static void log_to(fmi3LogMessageCallback log, fmi3InstanceEnvironment environment,
                   fmi3Status status, const char *category, const char *fmt, ...)
{
    char text[2048], safe[4200];
    va_list args;
    if (!log)
        return;
    va_start(args, fmt);
    vsnprintf(text, sizeof text, fmt, args);
    va_end(args);
    as_message(safe, sizeof safe, text);
    log(environment, status, category, safe);
}

/* in->log of an FMI 3.0 instance */
static void host_log(const Instance *in, cf_status status, const char *category, const char *text)
{
    const Host *host = in->host;
    log_to(host->log, host->environment, (fmi3Status)status, category, "%s", text);
}

/* ------------------------------------------------------------------ instances */
const char *fmi3GetVersion(void)
{
    return fmi3Version;
}

/* A new instance of `interface`, or NULL with one message (`why` set: refused before). */
static fmi3Instance instantiate(const char *call_name, const char *interface, fmi3String instanceName,
                                fmi3String token, fmi3String resourcePath, fmi3Boolean visible,
                                fmi3Boolean loggingOn, fmi3InstanceEnvironment environment,
                                fmi3LogMessageCallback logMessage, const char *why)
{
    const char *name = instanceName ? instanceName : "";
    char err[3072] = "";
    if (why) {
        log_to(logMessage, environment, fmi3Error, "logStatusError", "%s: %s: %s", name, call_name,
               why);
        return NULL;
    }
    Host *host = malloc(sizeof *host);
    if (!host) {
        log_to(logMessage, environment, fmi3Error, "logStatusError", "%s: %s: out of memory", name,
               call_name);
        return NULL;
    }
    host->environment = environment;
    host->log = logMessage;
    Instance *in = cf_instance_new(name, interface, "3.0", resourcePath, token, host_log, host,
                                   visible, loggingOn, err, sizeof err);
    if (!in)
        log_to(logMessage, environment, fmi3Error, "logStatusError", "%s: %s: %s", name, call_name,
               err);
    return in;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    return instantiate("fmi3InstantiateModelExchange", "modelExchange", instanceName,
                       instantiationToken, resourcePath, visible, loggingOn, instanceEnvironment,
                       logMessage, NULL);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible,
                                         fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    (void)earlyReturnAllowed, (void)requiredIntermediateVariables, (void)intermediateUpdate;
    const char *why = eventModeUsed ? "eventModeUsed is true, but this FMU has no event mode "
                                      "in Co-Simulation (hasEventMode is false)"
                    : nRequiredIntermediateVariables ? "requiredIntermediateVariables given, but "
                      "this FMU provides no intermediate update (providesIntermediateUpdate is "
                      "false)" : NULL;
    return instantiate("fmi3InstantiateCoSimulation", "coSimulation", instanceName,
                       instantiationToken, resourcePath, visible, loggingOn, instanceEnvironment,
                       logMessage, why);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)clockUpdate, (void)lockPreemption, (void)unlockPreemption;
    return instantiate("fmi3InstantiateScheduledExecution", NULL, instanceName, instantiationToken,
                       resourcePath, visible, loggingOn, instanceEnvironment, logMessage,
                       "this FMU offers Co-Simulation and Model Exchange, not Scheduled Execution");
}

void fmi3FreeInstance(fmi3Instance instance)
{
    cf_instance_free(instance);
}

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    Instance *in = cf_live_instance(instance);
    if (!in)
        return fmi3Error;
    if (nCategories > 0 && !categories)
        return (fmi3Status)cf_null_argument(in, "fmi3SetDebugLogging", "categories");
    cf_status s = cf_checked(in, "fmi3SetDebugLogging");
    if (s > CF_WARNING)
        return (fmi3Status)s;
    if (cf_switch_logging(in, loggingOn, nCategories, categories) != CF_OK)
        return fmi3Error;
    return (fmi3Status)s;
}

/* ------------------------------------------------------------------ the life cycle */
fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    Instance *in = cf_live_instance(instance);
    PyGILState_STATE gil;
    if (!in || cf_enter(in, &gil) != 0)
        return fmi3Error;
    PyObject *start = py.Float_FromDouble(startTime);
    PyObject *stop = cf_optional_float(stopTimeDefined, stopTime);
    PyObject *tol = cf_optional_float(toleranceDefined, tolerance);
    cf_status s = start && stop && tol
        ? cf_call_method(in, "fmi3EnterInitializationMode", "enter_initialization_mode", start,
                         stop, tol)
        : cf_failed(in, "fmi3EnterInitializationMode");
    cf_decref(start);
    cf_decref(stop);
    cf_decref(tol);
    return (fmi3Status)cf_leave(in, gil, s);
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    return (fmi3Status)cf_plain(instance, "fmi3ExitInitializationMode", "exit_initialization_mode");
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{
    return (fmi3Status)cf_plain(instance, "fmi3EnterEventMode", "enter_event_mode");
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    return (fmi3Status)cf_plain(instance, "fmi3Terminate", "terminate");
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    Instance *in = cf_live_instance(instance);
    return in ? (fmi3Status)cf_instance_reset(in, "fmi3Reset") : fmi3Error;
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance)
{
    return (fmi3Status)cf_plain(instance, "fmi3EvaluateDiscreteStates", "evaluate_discrete_states");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime)
{
    const char *call_name = "fmi3UpdateDiscreteStates";
    fmi3Boolean *flags[] = {discreteStatesNeedUpdate, terminateSimulation,
                            nominalsOfContinuousStatesChanged, valuesOfContinuousStatesChanged,
                            nextEventTimeDefined};
    static const char *const what[] = {"discreteStatesNeedUpdate", "terminateSimulation",
                                       "nominalsOfContinuousStatesChanged",
                                       "valuesOfContinuousStatesChanged", "nextEventTimeDefined"};
    cf_status s;
    Instance *in = cf_instance_for(instance, call_name, nextEventTime, 1, "nextEventTime", &s);
    for (int i = 0; in && i < 5; i++)
        if (!flags[i])
            return (fmi3Status)cf_null_argument(in, call_name, what[i]);
    if (!in)
        return (fmi3Status)s;
    int got[5];
    double next;
    s = cf_results_call(in, call_name, "new_discrete_states", "", "bbbbbd", &got[0], &got[1],
                        &got[2], &got[3], &got[4], &next);
    if (s <= CF_WARNING) {
        for (int i = 0; i < 5; i++)
            *flags[i] = got[i] != 0;
        *nextEventTime = next;
    }
    return (fmi3Status)s;
}

/* ------------------------------------------------------------------ FMU state */
fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    return (fmi3Status)cf_get_state(instance, "fmi3GetFMUState", (void **)FMUState);
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    return (fmi3Status)cf_set_state(instance, "fmi3SetFMUState", FMUState);
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    return (fmi3Status)cf_free_state(instance, "fmi3FreeFMUState", (void **)FMUState);
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{
    return (fmi3Status)cf_state_size(instance, "fmi3SerializedFMUStateSize", FMUState, size);
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState,
                                 fmi3Byte serializedState[], size_t size)
{
    return (fmi3Status)cf_serialize_state(instance, "fmi3SerializeFMUState", FMUState,
                                          (char *)serializedState, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[],
                                   size_t size, fmi3FMUState *FMUState)
{
    return (fmi3Status)cf_deserialize_state(instance, "fmi3DeserializeFMUState",
                                            (const char *)serializedState, size,
                                            (void **)FMUState);
}

/* ------------------------------------------------------------------ not provided */
fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[],
                                        size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed;
    (void)sensitivity, (void)nSensitivity;
    return (fmi3Status)cf_refuse(instance, "fmi3GetDirectionalDerivative",
                                 "not provided (providesDirectionalDerivatives is false)");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed;
    (void)sensitivity, (void)nSensitivity;
    return (fmi3Status)cf_refuse(instance, "fmi3GetAdjointDerivative",
                                 "not provided (providesAdjointDerivatives is false)");
}

static const char *const NO_PER_ELEMENT = "not provided (providesPerElementDependencies is false; "
                                          "ModelStructure in modelDescription.xml lists them)";

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance,
                                               fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{
    (void)valueReference, (void)nDependencies;
    return (fmi3Status)cf_refuse(instance, "fmi3GetNumberOfVariableDependencies", NO_PER_ELEMENT);
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies)
{
    (void)dependent, (void)elementIndicesOfDependent, (void)independents;
    (void)elementIndicesOfIndependents, (void)dependencyKinds, (void)nDependencies;
    return (fmi3Status)cf_refuse(instance, "fmi3GetVariableDependencies", NO_PER_ELEMENT);
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance)
{
    return (fmi3Status)cf_refuse(instance, "fmi3EnterConfigurationMode",
                                 "this FMU has no structural parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance)
{
    return (fmi3Status)cf_refuse(instance, "fmi3ExitConfigurationMode",
                                 "this FMU has no structural parameters");
}

/* the clock functions: refused by the slave's table (this FMU has no clocks) */
static fmi3Status no_clocks(fmi3Instance instance, const char *call_name)
{
    return (fmi3Status)cf_refuse(instance, call_name, "this FMU has no clocks");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[])
{
    (void)valueReferences, (void)nValueReferences, (void)intervals, (void)qualifiers;
    return no_clocks(instance, "fmi3GetIntervalDecimal");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[],
                                   fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[])
{
    (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions;
    (void)qualifiers;
    return no_clocks(instance, "fmi3GetIntervalFraction");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[])
{
    (void)valueReferences, (void)nValueReferences, (void)shifts;
    return no_clocks(instance, "fmi3GetShiftDecimal");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[],
                                fmi3UInt64 resolutions[])
{
    (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions;
    return no_clocks(instance, "fmi3GetShiftFraction");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[])
{
    (void)valueReferences, (void)nValueReferences, (void)intervals;
    return no_clocks(instance, "fmi3SetIntervalDecimal");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[])
{
    (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions;
    return no_clocks(instance, "fmi3SetIntervalFraction");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[])
{
    (void)valueReferences, (void)nValueReferences, (void)shifts;
    return no_clocks(instance, "fmi3SetShiftDecimal");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[],
                                const fmi3UInt64 resolutions[])
{
    (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions;
    return no_clocks(instance, "fmi3SetShiftFraction");
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Clock values[])
{
    (void)valueReferences, (void)nValueReferences, (void)values;
    return no_clocks(instance, "fmi3GetClock");
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Clock values[])
{
    (void)valueReferences, (void)nValueReferences, (void)values;
    return no_clocks(instance, "fmi3SetClock");
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime)
{
    (void)clockReference, (void)activationTime;
    return (fmi3Status)cf_refuse(instance, "fmi3ActivateModelPartition",
                                 "a Scheduled Execution function");
}

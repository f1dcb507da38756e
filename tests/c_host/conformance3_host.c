/* FMI 3.0 conformance driver in plain C: runs a script of FMI 3.0 calls on one FMU and
 * prints every call's status, the values it returned and the FMU's log messages, so a test
 * can check what a careless C host gets (tests/test_conformance_fmi3.py).
 *
 *   conformance3_host UNZIP_DIR MODEL TOKEN < SCRIPT
 *
 * dlopens UNZIP_DIR/binaries/x86_64-linux/MODEL.so. SCRIPT holds one call per line
 * (script.h):
 *
 *   case NAME                 print "case NAME" (starts a group in the output)
 *   instantiate [NAME]        fmi3InstantiateCoSimulation, logging on (instance "host"),
 *                             eventModeUsed and earlyReturnAllowed false
 *   instantiate_events        the same with eventModeUsed true (which these FMUs refuse)
 *   instantiate_quiet [NAME]  fmi3InstantiateCoSimulation with logging off
 *   instantiate_se            fmi3InstantiateScheduledExecution (not offered)
 *   free [keep]               fmi3FreeInstance; with keep the host keeps the freed pointer
 *   enter [START [STOP]]      fmi3EnterInitializationMode (START 0 when not given; a stop
 *                             time if given; no tolerance)
 *   exit | terminate | reset  fmi3ExitInitializationMode, fmi3Terminate, fmi3Reset
 *   step T H                  fmi3DoStep(T, H, fmi3True); values: eventHandlingNeeded
 *                             terminateSimulation earlyReturn lastSuccessfulTime
 *   set VR=VALUE ...          one fmi3SetFloat64 of all pairs (VALUE as strtod reads it)
 *   get VR ...                one fmi3GetFloat64
 *   setint VR=N | getint VR   fmi3SetInt32 / fmi3GetInt32 (these FMUs have none)
 *   getstate S | setstate S | freestate S | serialize S | deserialize S
 *                             fmi3Get/Set/FreeFMUState, slot S (0..7), its bytes and back
 *   debug 0|1 [CATEGORY ...]  fmi3SetDebugLogging
 *   outder VR                 fmi3GetOutputDerivatives of order 1
 *   stepmode | configure | evaluate | clock VR
 *                             fmi3EnterStepMode, fmi3EnterConfigurationMode,
 *                             fmi3EvaluateDiscreteStates, fmi3GetClock
 *
 * Model Exchange:
 *   instantiate_me [NAME]     fmi3InstantiateModelExchange, logging on
 *   settime T | setx V ...    fmi3SetTime / fmi3SetContinuousStates
 *   getx N | getdx N | nominals N | indicators N [null]
 *                             fmi3GetContinuousStates / fmi3GetContinuousStateDerivatives /
 *                             fmi3GetNominalsOfContinuousStates / fmi3GetEventIndicators
 *   eventmode | ctmode        fmi3EnterEventMode / fmi3EnterContinuousTimeMode
 *   update                    fmi3UpdateDiscreteStates; values: discreteStatesNeedUpdate
 *                             terminateSimulation nominalsOfContinuousStatesChanged
 *                             valuesOfContinuousStatesChanged nextEventTimeDefined nextEventTime
 *   completed                 fmi3CompletedIntegratorStep(fmi3True); values: enterEventMode
 *                             terminateSimulation
 *   nx | nz                   fmi3GetNumberOfContinuousStates / fmi3GetNumberOfEventIndicators
 *
 * Output (script.h): "log STATUS CATEGORY MESSAGE" for a logger call (during the call that
 * follows), "= CALL STATUS" after each call, "values V ..." after a getter that returned
 * fmi3OK or fmi3Warning. Exit status 0 when the script ran to its end, 2 for a bad script or
 * a missing symbol.
 */
#include "fmi3_host.h"
#include "script.h"

#define HOST "conformance3_host"

static void *lib;

static void *symbol(const char *name)
{
    return host_symbol(lib, HOST, name);
}

/* a typed FMI function of the library, looked up once */
#define FN(type, name) ((type)symbol(#name))

typedef fmi3Instance (*InstantiateSE)(fmi3String, fmi3String, fmi3String, fmi3Boolean, fmi3Boolean,
                                      fmi3InstanceEnvironment, fmi3LogMessageCallback, void *,
                                      void *, void *);
typedef fmi3Status (*GetInt32)(fmi3Instance, const fmi3ValueReference[], size_t, fmi3Int32[],
                               size_t);
typedef fmi3Status (*SetInt32)(fmi3Instance, const fmi3ValueReference[], size_t,
                               const fmi3Int32[], size_t);
typedef fmi3Status (*DebugLogging)(fmi3Instance, fmi3Boolean, size_t, const fmi3String[]);
typedef fmi3Status (*OutputDerivatives)(fmi3Instance, const fmi3ValueReference[], size_t,
                                        const fmi3Int32[], fmi3Float64[], size_t);
typedef fmi3Status (*GetClock)(fmi3Instance, const fmi3ValueReference[], size_t, fmi3Boolean[]);

/* getx | getdx | nominals | indicators N [null]: one array getter of Model Exchange */
static void real_array(const char *call, Float64Array f, fmi3Instance c, char **tok, int n,
                       int line, fmi3Float64 value[])
{
    size_t k = (size_t)number(HOST, tok, n, 0, line);
    if (k > MAX_VARS)
        bad_script(HOST, line, "too many values");
    for (size_t i = 0; i < k; i++)
        value[i] = -12345.0;
    fmi3Status s = f(c, n > 1 && !strcmp(tok[1], "null") ? NULL : value, k);
    done(call, s);
    print_values(s, value, k);
}

/* the flags (as 0/1) and doubles a call returned, after its status */
static void print_flags(fmi3Status s, const fmi3Boolean flags[], size_t n, const double reals[],
                        size_t m)
{
    if (s > fmi3Warning)
        return;
    printf("values");
    for (size_t i = 0; i < n; i++)
        printf(" %d", flags[i] ? 1 : 0);
    for (size_t i = 0; i < m; i++)
        printf(" %.17g", reals[i]);
    printf("\n");
}

static fmi3Instance instantiate(const char *cmd, const char *name, const char *token,
                                const char *resources)
{
    if (!strcmp(cmd, "instantiate_me"))
        return FN(InstantiateME, fmi3InstantiateModelExchange)(name, token, resources, false, true,
                                                               NULL, host_logger);
    if (!strcmp(cmd, "instantiate_se"))
        return FN(InstantiateSE, fmi3InstantiateScheduledExecution)(
            name, token, resources, false, true, NULL, host_logger, NULL, NULL, NULL);
    return FN(InstantiateCS, fmi3InstantiateCoSimulation)(
        name, token, resources, false, strcmp(cmd, "instantiate_quiet") != 0,
        !strcmp(cmd, "instantiate_events"), false, NULL, 0, NULL, host_logger, NULL);
}

static const char *token;
static char resources[4096];
static fmi3Instance c;
static fmi3ValueReference vr[MAX_VARS];
static fmi3Float64 value[MAX_VARS];
static fmi3Int32 ivalue[MAX_VARS];

/* one call of the script (script.h); 0 for a command this host does not know */
static int command(const char *cmd, char **arg, int nargs, int line)
{
    if (!strncmp(cmd, "instantiate", 11)) {
        c = instantiate(cmd, nargs ? arg[0] : "host", token, resources);
        printf("= fmi3Instantiate %s\n", c ? "ok" : "null");
    } else if (!strcmp(cmd, "free")) {
        FN(FreeInstance, fmi3FreeInstance)(c);
        if (!(nargs && !strcmp(arg[0], "keep")))
            c = NULL;
        printf("= fmi3FreeInstance done\n");
    } else if (!strcmp(cmd, "enter")) {
        EnterInitialization enter = FN(EnterInitialization, fmi3EnterInitializationMode);
        done("fmi3EnterInitializationMode",
             enter(c, false, 0.0, nargs ? number(HOST, arg, nargs, 0, line) : 0.0, nargs > 1,
                   nargs > 1 ? number(HOST, arg, nargs, 1, line) : 0.0));
    } else if (!strcmp(cmd, "exit")) {
        done("fmi3ExitInitializationMode", FN(Call, fmi3ExitInitializationMode)(c));
    } else if (!strcmp(cmd, "terminate")) {
        done("fmi3Terminate", FN(Call, fmi3Terminate)(c));
    } else if (!strcmp(cmd, "reset")) {
        done("fmi3Reset", FN(Call, fmi3Reset)(c));
    } else if (!strcmp(cmd, "step")) {
        fmi3Boolean flags[3] = {true, true, true};
        double last = -12345.0;
        fmi3Status s = FN(DoStep, fmi3DoStep)(c, number(HOST, arg, nargs, 0, line),
                                              number(HOST, arg, nargs, 1, line), true,
                                              &flags[0], &flags[1], &flags[2], &last);
        done("fmi3DoStep", s);
        print_flags(s, flags, 3, &last, 1);
    } else if (!strcmp(cmd, "set")) {
        size_t k = pairs(HOST, arg, nargs, vr, value, line);
        done("fmi3SetFloat64", FN(SetFloat64, fmi3SetFloat64)(c, vr, k, value, k));
    } else if (!strcmp(cmd, "get")) {
        size_t k = refs(HOST, arg, nargs, vr, line);
        for (size_t i = 0; i < k; i++)
            value[i] = -12345.0; /* what an untouched value would show */
        fmi3Status s = FN(GetFloat64, fmi3GetFloat64)(c, vr, k, value, k);
        done("fmi3GetFloat64", s);
        print_values(s, value, k);
    } else if (!strcmp(cmd, "setint")) {
        size_t k = pairs(HOST, arg, nargs, vr, value, line);
        for (size_t i = 0; i < k; i++)
            ivalue[i] = (fmi3Int32)value[i];
        done("fmi3SetInt32", FN(SetInt32, fmi3SetInt32)(c, vr, k, ivalue, k));
    } else if (!strcmp(cmd, "getint")) {
        size_t k = refs(HOST, arg, nargs, vr, line);
        done("fmi3GetInt32", FN(GetInt32, fmi3GetInt32)(c, vr, k, ivalue, k));
    } else if (!strcmp(cmd, "debug")) {
        done("fmi3SetDebugLogging", FN(DebugLogging, fmi3SetDebugLogging)(
            c, nargs && atoi(arg[0]), nargs > 1 ? (size_t)(nargs - 1) : 0,
            nargs > 1 ? (const fmi3String *)&arg[1] : NULL));
    } else if (!strcmp(cmd, "outder")) {
        size_t k = refs(HOST, arg, nargs, vr, line);
        fmi3Int32 orders[MAX_VARS];
        for (size_t i = 0; i < k; i++)
            orders[i] = 1;
        done("fmi3GetOutputDerivatives", FN(OutputDerivatives, fmi3GetOutputDerivatives)(
            c, vr, k, orders, value, k));
    } else if (!strcmp(cmd, "stepmode")) {
        done("fmi3EnterStepMode", FN(Call, fmi3EnterStepMode)(c));
    } else if (!strcmp(cmd, "configure")) {
        done("fmi3EnterConfigurationMode", FN(Call, fmi3EnterConfigurationMode)(c));
    } else if (!strcmp(cmd, "evaluate")) {
        done("fmi3EvaluateDiscreteStates", FN(Call, fmi3EvaluateDiscreteStates)(c));
    } else if (!strcmp(cmd, "clock")) {
        size_t k = refs(HOST, arg, nargs, vr, line);
        fmi3Boolean clocks[MAX_VARS];
        done("fmi3GetClock", FN(GetClock, fmi3GetClock)(c, vr, k, clocks));
    } else if (!strcmp(cmd, "settime")) {
        done("fmi3SetTime", FN(SetTime, fmi3SetTime)(c, number(HOST, arg, nargs, 0, line)));
    } else if (!strcmp(cmd, "setx")) {
        if (nargs > MAX_VARS)
            bad_script(HOST, line, "too many values");
        for (int i = 0; i < nargs; i++)
            value[i] = strtod(arg[i], NULL);
        done("fmi3SetContinuousStates",
             FN(SetStates, fmi3SetContinuousStates)(c, value, (size_t)nargs));
    } else if (!strcmp(cmd, "getx")) {
        real_array("fmi3GetContinuousStates", FN(Float64Array, fmi3GetContinuousStates), c, arg,
                   nargs, line, value);
    } else if (!strcmp(cmd, "getdx")) {
        real_array("fmi3GetContinuousStateDerivatives",
                   FN(Float64Array, fmi3GetContinuousStateDerivatives), c, arg, nargs, line,
                   value);
    } else if (!strcmp(cmd, "nominals")) {
        real_array("fmi3GetNominalsOfContinuousStates",
                   FN(Float64Array, fmi3GetNominalsOfContinuousStates), c, arg, nargs, line,
                   value);
    } else if (!strcmp(cmd, "indicators")) {
        real_array("fmi3GetEventIndicators", FN(Float64Array, fmi3GetEventIndicators), c, arg,
                   nargs, line, value);
    } else if (!strcmp(cmd, "eventmode")) {
        done("fmi3EnterEventMode", FN(Call, fmi3EnterEventMode)(c));
    } else if (!strcmp(cmd, "ctmode")) {
        done("fmi3EnterContinuousTimeMode", FN(Call, fmi3EnterContinuousTimeMode)(c));
    } else if (!strcmp(cmd, "update")) {
        fmi3Boolean flags[5] = {true, true, true, true, true};
        double next = -12345.0;
        fmi3Status s = FN(UpdateDiscreteStates, fmi3UpdateDiscreteStates)(
            c, &flags[0], &flags[1], &flags[2], &flags[3], &flags[4], &next);
        done("fmi3UpdateDiscreteStates", s);
        print_flags(s, flags, 5, &next, 1);
    } else if (!strcmp(cmd, "completed")) {
        fmi3Boolean flags[2] = {true, true};
        fmi3Status s = FN(CompletedStep, fmi3CompletedIntegratorStep)(c, true, &flags[0],
                                                                     &flags[1]);
        done("fmi3CompletedIntegratorStep", s);
        print_flags(s, flags, 2, NULL, 0);
    } else if (!strcmp(cmd, "nx") || !strcmp(cmd, "nz")) {
        size_t n = 12345;
        int states = !strcmp(cmd, "nx");
        fmi3Status s = states ? FN(Count, fmi3GetNumberOfContinuousStates)(c, &n)
                              : FN(Count, fmi3GetNumberOfEventIndicators)(c, &n);
        done(states ? "fmi3GetNumberOfContinuousStates" : "fmi3GetNumberOfEventIndicators", s);
        double counted = (double)n;
        print_values(s, &counted, 1);
    } else {
    return 0;
    }
    return 1;
}

int main(int argc, char **argv)
{
    if (argc != 4) {
        fprintf(stderr, "usage: %s UNZIP_DIR MODEL TOKEN < SCRIPT\n", argv[0]);
        return 2;
    }
    const char *dir = argv[1], *model = argv[2];
    token = argv[3];
    host_resources(dir, resources, sizeof resources);
    setvbuf(stdout, NULL, _IOLBF, 0);
    lib = host_open(dir, model, HOST);
    static const char *const state_names[] = {
        "fmi3GetFMUState", "fmi3SetFMUState", "fmi3FreeFMUState", "fmi3SerializedFMUStateSize",
        "fmi3SerializeFMUState", "fmi3DeserializeFMUState"};
    const StateCalls state_calls = state_calls_of(lib, state_names, HOST);
    run_script(HOST, &c, &state_calls, command);
    dlclose(lib);
    return 0;
}

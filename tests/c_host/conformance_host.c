/* FMI 2.0 conformance driver in plain C: runs a script of FMI calls on one FMU and prints
 * every call's status, the values it returned and the FMU's log messages, so a test can
 * check what a careless C host gets (tests/test_conformance.py).
 *
 *   conformance_host UNZIP_DIR MODEL GUID < SCRIPT
 *
 * dlopens UNZIP_DIR/binaries/linux64/MODEL.so. SCRIPT holds one call per line (tokens
 * separated by blanks, '#' starts a comment):
 *
 *   case NAME                 print "case NAME" (starts a group in the output)
 *   instantiate [NAME]        fmi2Instantiate, Co-Simulation, logging on (instance "host")
 *   free [keep]               fmi2FreeInstance; with keep the host keeps the freed pointer and
 *                             passes it to the calls that follow, as FMI++ 2.1 does
 *   setup START [STOP]        fmi2SetupExperiment (no tolerance; a stop time if given)
 *   enter | exit | terminate | reset | cancel
 *   step T H                  fmi2DoStep(T, H, fmi2True)
 *   set VR=VALUE ...          one fmi2SetReal of all pairs (VALUE as strtod reads it: nan, inf)
 *   get VR ...                one fmi2GetReal
 *   der VR:ORDER=VALUE ...    one fmi2SetRealInputDerivatives of all triples
 *   setint VR=N | getint VR   fmi2SetInteger / fmi2GetInteger (these FMUs have none)
 *   getstate S | setstate S | freestate S      fmi2Get/Set/FreeFMUstate, slot S (0..7)
 *   serialize S | deserialize S                the state of slot S to bytes and back into S
 *   status | realstatus | boolstatus           fmi2GetStatus(fmi2DoStepStatus),
 *                                              fmi2GetRealStatus(fmi2LastSuccessfulTime),
 *                                              fmi2GetBooleanStatus(fmi2Terminated)
 *   debug 0|1                 fmi2SetDebugLogging without categories
 *
 * Model Exchange:
 *   instantiate_me [NAME]     fmi2Instantiate, Model Exchange, logging on
 *   settime T                 fmi2SetTime
 *   setx V ...                fmi2SetContinuousStates of the values (nx = their number)
 *   getx N | getdx N | nominals N | indicators N [null]
 *                             fmi2GetContinuousStates / fmi2GetDerivatives /
 *                             fmi2GetNominalsOfContinuousStates / fmi2GetEventIndicators of N
 *                             values (with null: a NULL array)
 *   eventmode | ctmode        fmi2EnterEventMode / fmi2EnterContinuousTimeMode
 *   newdiscrete               fmi2NewDiscreteStates; values: newDiscreteStatesNeeded
 *                             terminateSimulation nominalsOfContinuousStatesChanged
 *                             valuesOfContinuousStatesChanged nextEventTimeDefined nextEventTime
 *   completed                 fmi2CompletedIntegratorStep(fmi2True); values: enterEventMode
 *                             terminateSimulation
 *
 * Output, one line each: "log STATUS CATEGORY MESSAGE" for a logger call (during the call
 * that follows), "= CALL STATUS" after each call, then "values V ..." (%.17g, exact round
 * trip) for a getter that returned fmi2OK or fmi2Warning. Exit status 0 when the script
 * ran to its end (whatever the FMU answered), 2 for a bad script or a missing symbol.
 */
#include <string.h>

#include "fmi2_host.h"
#include "script.h"

#define HOST "conformance_host"

static void *lib;

static void *symbol(const char *name)
{
    return host_symbol(lib, HOST, name);
}

/* a typed FMI function of the library, looked up once */
#define FN(type, name) ((type)symbol(#name))

typedef fmi2Status (*GetInteger)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Integer[]);
typedef fmi2Status (*SetInteger)(fmi2Component, const fmi2ValueReference[], size_t,
                                 const fmi2Integer[]);
typedef fmi2Status (*GetStatus)(fmi2Component, const fmi2StatusKind, fmi2Status *);
typedef fmi2Status (*GetRealStatus)(fmi2Component, const fmi2StatusKind, fmi2Real *);
typedef fmi2Status (*GetBooleanStatus)(fmi2Component, const fmi2StatusKind, fmi2Boolean *);
typedef fmi2Status (*DebugLogging)(fmi2Component, fmi2Boolean, size_t, const fmi2String[]);
typedef fmi2Status (*InputDerivatives)(fmi2Component, const fmi2ValueReference[], size_t,
                                       const fmi2Integer[], const fmi2Real[]);

/* getx | getdx | nominals | indicators N [null]: one array getter of Model Exchange */
static void real_array(const char *call, RealArray f, fmi2Component c, char **tok, int n, int line,
                       fmi2Real value[])
{
    size_t k = (size_t)number(HOST, tok, n, 0, line);
    if (k > MAX_VARS)
        bad_script(HOST, line, "too many values");
    for (size_t i = 0; i < k; i++)
        value[i] = -12345.0;
    fmi2Status s = f(c, n > 1 && !strcmp(tok[1], "null") ? NULL : value, k);
    done(call, s);
    print_values(s, value, k);
}

static const char *guid;
static char uri[4096];
static fmi2CallbackFunctions callbacks = {host_logger, calloc, free, NULL, NULL};
static fmi2Component c;
static fmi2ValueReference vr[MAX_VARS];
static fmi2Real value[MAX_VARS];
static fmi2Integer ivalue[MAX_VARS];

/* one call of the script (script.h); 0 for a command this host does not know */
static int command(const char *cmd, char **arg, int nargs, int line)
{
    if (!strcmp(cmd, "instantiate")) {
        c = FN(Instantiate, fmi2Instantiate)(nargs ? arg[0] : "host", fmi2CoSimulation, guid,
                                             uri, &callbacks, 0, 1);
        printf("= fmi2Instantiate %s\n", c ? "ok" : "null");
    } else if (!strcmp(cmd, "free")) {
        FN(FreeInstance, fmi2FreeInstance)(c);
        if (!(nargs && !strcmp(arg[0], "keep")))
            c = NULL;
        printf("= fmi2FreeInstance done\n");
    } else if (!strcmp(cmd, "setup")) {
        done("fmi2SetupExperiment", FN(SetupExperiment, fmi2SetupExperiment)(
            c, 0, 0.0, number(HOST, arg, nargs, 0, line), nargs > 1,
            nargs > 1 ? number(HOST, arg, nargs, 1, line) : 0.0));
    } else if (!strcmp(cmd, "enter")) {
        done("fmi2EnterInitializationMode", FN(Call, fmi2EnterInitializationMode)(c));
    } else if (!strcmp(cmd, "exit")) {
        done("fmi2ExitInitializationMode", FN(Call, fmi2ExitInitializationMode)(c));
    } else if (!strcmp(cmd, "terminate")) {
        done("fmi2Terminate", FN(Call, fmi2Terminate)(c));
    } else if (!strcmp(cmd, "reset")) {
        done("fmi2Reset", FN(Call, fmi2Reset)(c));
    } else if (!strcmp(cmd, "cancel")) {
        done("fmi2CancelStep", FN(Call, fmi2CancelStep)(c));
    } else if (!strcmp(cmd, "step")) {
        done("fmi2DoStep", FN(DoStep, fmi2DoStep)(c, number(HOST, arg, nargs, 0, line),
                                                  number(HOST, arg, nargs, 1, line), 1));
    } else if (!strcmp(cmd, "set")) {
        size_t k = pairs(HOST, arg, nargs, vr, value, line);
        done("fmi2SetReal", FN(SetReal, fmi2SetReal)(c, vr, k, value));
    } else if (!strcmp(cmd, "get")) {
        size_t k = refs(HOST, arg, nargs, vr, line);
        for (size_t i = 0; i < k; i++)
            value[i] = -12345.0; /* what an untouched value would show */
        fmi2Status s = FN(GetReal, fmi2GetReal)(c, vr, k, value);
        done("fmi2GetReal", s);
        print_values(s, value, k);
    } else if (!strcmp(cmd, "der")) {
        size_t k = pairs(HOST, arg, nargs, vr, value, line);
        for (size_t i = 0; i < k; i++) {
            char *colon = strchr(arg[i], ':');
            if (!colon)
                bad_script(HOST, line, "expected VR:ORDER=VALUE");
            ivalue[i] = (fmi2Integer)strtol(colon + 1, NULL, 10);
        }
        done("fmi2SetRealInputDerivatives",
             FN(InputDerivatives, fmi2SetRealInputDerivatives)(c, vr, k, ivalue, value));
    } else if (!strcmp(cmd, "setint")) {
        size_t k = pairs(HOST, arg, nargs, vr, value, line);
        for (size_t i = 0; i < k; i++)
            ivalue[i] = (fmi2Integer)value[i];
        done("fmi2SetInteger", FN(SetInteger, fmi2SetInteger)(c, vr, k, ivalue));
    } else if (!strcmp(cmd, "getint")) {
        size_t k = refs(HOST, arg, nargs, vr, line);
        done("fmi2GetInteger", FN(GetInteger, fmi2GetInteger)(c, vr, k, ivalue));
    } else if (!strcmp(cmd, "status")) {
        fmi2Status v = fmi2OK;
        fmi2Status s = FN(GetStatus, fmi2GetStatus)(c, fmi2DoStepStatus, &v);
        done("fmi2GetStatus", s);
        if (s <= fmi2Warning)
            printf("values %d\n", (int)v);
    } else if (!strcmp(cmd, "realstatus")) {
        fmi2Real v = 0.0;
        fmi2Status s = FN(GetRealStatus, fmi2GetRealStatus)(c, fmi2LastSuccessfulTime, &v);
        done("fmi2GetRealStatus", s);
        if (s <= fmi2Warning)
            printf("values %.17g\n", v);
    } else if (!strcmp(cmd, "boolstatus")) {
        fmi2Boolean v = 0;
        fmi2Status s = FN(GetBooleanStatus, fmi2GetBooleanStatus)(c, fmi2Terminated, &v);
        done("fmi2GetBooleanStatus", s);
        if (s <= fmi2Warning)
            printf("values %d\n", (int)v);
    } else if (!strcmp(cmd, "instantiate_me")) {
        c = FN(Instantiate, fmi2Instantiate)(nargs ? arg[0] : "host", fmi2ModelExchange, guid,
                                             uri, &callbacks, 0, 1);
        printf("= fmi2Instantiate %s\n", c ? "ok" : "null");
    } else if (!strcmp(cmd, "settime")) {
        done("fmi2SetTime", FN(SetTime, fmi2SetTime)(c, number(HOST, arg, nargs, 0, line)));
    } else if (!strcmp(cmd, "setx")) {
        if (nargs > MAX_VARS)
            bad_script(HOST, line, "too many values");
        for (int i = 0; i < nargs; i++)
            value[i] = strtod(arg[i], NULL);
        done("fmi2SetContinuousStates",
             FN(SetStates, fmi2SetContinuousStates)(c, value, (size_t)nargs));
    } else if (!strcmp(cmd, "getx")) {
        real_array("fmi2GetContinuousStates", FN(RealArray, fmi2GetContinuousStates), c, arg,
                   nargs, line, value);
    } else if (!strcmp(cmd, "getdx")) {
        real_array("fmi2GetDerivatives", FN(RealArray, fmi2GetDerivatives), c, arg, nargs, line,
                   value);
    } else if (!strcmp(cmd, "nominals")) {
        real_array("fmi2GetNominalsOfContinuousStates",
                   FN(RealArray, fmi2GetNominalsOfContinuousStates), c, arg, nargs, line, value);
    } else if (!strcmp(cmd, "indicators")) {
        real_array("fmi2GetEventIndicators", FN(RealArray, fmi2GetEventIndicators), c, arg,
                   nargs, line, value);
    } else if (!strcmp(cmd, "eventmode")) {
        done("fmi2EnterEventMode", FN(Call, fmi2EnterEventMode)(c));
    } else if (!strcmp(cmd, "ctmode")) {
        done("fmi2EnterContinuousTimeMode", FN(Call, fmi2EnterContinuousTimeMode)(c));
    } else if (!strcmp(cmd, "newdiscrete")) {
        fmi2EventInfo info = {9, 9, 9, 9, 9, -12345.0};
        fmi2Status s = FN(NewDiscreteStates, fmi2NewDiscreteStates)(c, &info);
        done("fmi2NewDiscreteStates", s);
        if (s <= fmi2Warning)
            printf("values %d %d %d %d %d %.17g\n", info.newDiscreteStatesNeeded,
                   info.terminateSimulation, info.nominalsOfContinuousStatesChanged,
                   info.valuesOfContinuousStatesChanged, info.nextEventTimeDefined,
                   info.nextEventTime);
    } else if (!strcmp(cmd, "completed")) {
        fmi2Boolean enter = 9, terminate = 9;
        fmi2Status s = FN(CompletedStep, fmi2CompletedIntegratorStep)(c, 1, &enter, &terminate);
        done("fmi2CompletedIntegratorStep", s);
        if (s <= fmi2Warning)
            printf("values %d %d\n", enter, terminate);
    } else if (!strcmp(cmd, "debug")) {
        done("fmi2SetDebugLogging", FN(DebugLogging, fmi2SetDebugLogging)(
            c, nargs && atoi(arg[0]), 0, NULL));
    } else {
    return 0;
    }
    return 1;
}

int main(int argc, char **argv)
{
    if (argc != 4) {
        fprintf(stderr, "usage: %s UNZIP_DIR MODEL GUID < SCRIPT\n", argv[0]);
        return 2;
    }
    const char *dir = argv[1], *model = argv[2];
    guid = argv[3];
    resource_uri(dir, uri, sizeof uri);
    setvbuf(stdout, NULL, _IOLBF, 0);
    lib = host_open(dir, model, HOST);
    static const char *const state_names[] = {
        "fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate", "fmi2SerializedFMUstateSize",
        "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate"};
    const StateCalls state_calls = state_calls_of(lib, state_names, HOST);
    run_script(HOST, &c, &state_calls, command);
    dlclose(lib);
    return 0;
}

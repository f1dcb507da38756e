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

#define MAX_VARS 128
#define SLOTS 8

static void *lib;

static void *symbol(const char *name)
{
    return host_symbol(lib, "conformance_host", name);
}

/* a typed FMI function of the library, looked up once */
#define FN(type, name) ((type)symbol(#name))

typedef fmi2Status (*GetInteger)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Integer[]);
typedef fmi2Status (*SetInteger)(fmi2Component, const fmi2ValueReference[], size_t,
                                 const fmi2Integer[]);
typedef fmi2Status (*StateCall)(fmi2Component, fmi2FMUstate *);
typedef fmi2Status (*SetState)(fmi2Component, fmi2FMUstate);
typedef fmi2Status (*StateSize)(fmi2Component, fmi2FMUstate, size_t *);
typedef fmi2Status (*Serialize)(fmi2Component, fmi2FMUstate, fmi2Byte[], size_t);
typedef fmi2Status (*DeSerialize)(fmi2Component, const fmi2Byte[], size_t, fmi2FMUstate *);
typedef fmi2Status (*GetStatus)(fmi2Component, const fmi2StatusKind, fmi2Status *);
typedef fmi2Status (*GetRealStatus)(fmi2Component, const fmi2StatusKind, fmi2Real *);
typedef fmi2Status (*GetBooleanStatus)(fmi2Component, const fmi2StatusKind, fmi2Boolean *);
typedef fmi2Status (*DebugLogging)(fmi2Component, fmi2Boolean, size_t, const fmi2String[]);

static void done(const char *call, fmi2Status s)
{
    printf("= %s %d\n", call, (int)s);
}

static void bad_script(int line, const char *what)
{
    fprintf(stderr, "conformance_host: script line %d: %s\n", line, what);
    exit(2);
}

/* the "VR=VALUE" tokens tok[0..n-1] into vr, value */
static size_t pairs(char **tok, int n, fmi2ValueReference vr[], fmi2Real value[], int line)
{
    if (n > MAX_VARS)
        bad_script(line, "too many value references");
    for (int i = 0; i < n; i++) {
        char *eq = strchr(tok[i], '=');
        if (!eq)
            bad_script(line, "expected VR=VALUE");
        vr[i] = (fmi2ValueReference)strtoul(tok[i], NULL, 10);
        value[i] = strtod(eq + 1, NULL);
    }
    return (size_t)n;
}

static size_t refs(char **tok, int n, fmi2ValueReference vr[], int line)
{
    if (n > MAX_VARS)
        bad_script(line, "too many value references");
    for (int i = 0; i < n; i++)
        vr[i] = (fmi2ValueReference)strtoul(tok[i], NULL, 10);
    return (size_t)n;
}

static int slot_of(char **tok, int n, int line)
{
    int s = n > 0 ? atoi(tok[0]) : -1;
    if (s < 0 || s >= SLOTS)
        bad_script(line, "expected a state slot 0..7");
    return s;
}

static double number(char **tok, int n, int i, int line)
{
    if (i >= n)
        bad_script(line, "a number is missing");
    return strtod(tok[i], NULL);
}

static void print_values(fmi2Status s, const fmi2Real value[], size_t k)
{
    if (s > fmi2Warning)
        return;
    printf("values");
    for (size_t i = 0; i < k; i++)
        printf(" %.17g", value[i]);
    printf("\n");
}

/* getx | getdx | nominals | indicators N [null]: one array getter of Model Exchange */
static void real_array(const char *call, RealArray f, fmi2Component c, char **tok, int n, int line,
                       fmi2Real value[])
{
    size_t k = (size_t)number(tok, n, 0, line);
    if (k > MAX_VARS)
        bad_script(line, "too many values");
    for (size_t i = 0; i < k; i++)
        value[i] = -12345.0;
    fmi2Status s = f(c, n > 1 && !strcmp(tok[1], "null") ? NULL : value, k);
    done(call, s);
    print_values(s, value, k);
}

int main(int argc, char **argv)
{
    if (argc != 4) {
        fprintf(stderr, "usage: %s UNZIP_DIR MODEL GUID < SCRIPT\n", argv[0]);
        return 2;
    }
    const char *dir = argv[1], *model = argv[2], *guid = argv[3];
    char uri[4096];
    host_resource_uri(dir, uri, sizeof uri);
    setvbuf(stdout, NULL, _IOLBF, 0);
    lib = host_open(dir, model, "conformance_host");
    fmi2CallbackFunctions callbacks = {host_logger, calloc, free, NULL, NULL};
    fmi2Component c = NULL;
    fmi2FMUstate states[SLOTS] = {NULL};
    char *bytes[SLOTS] = {NULL};
    size_t sizes[SLOTS] = {0};
    fmi2ValueReference vr[MAX_VARS];
    fmi2Real value[MAX_VARS];
    fmi2Integer ivalue[MAX_VARS];
    char text[8192], *tok[MAX_VARS + 2];
    int line = 0;
    while (fgets(text, sizeof text, stdin)) {
        line++;
        char *hash = strchr(text, '#');
        if (hash)
            *hash = '\0';
        int ntok = 0;
        for (char *t = strtok(text, " \t\r\n"); t; t = strtok(NULL, " \t\r\n")) {
            if (ntok >= MAX_VARS + 2)
                bad_script(line, "too many tokens");
            tok[ntok++] = t;
        }
        if (ntok == 0)
            continue;
        const char *cmd = tok[0];
        char **arg = tok + 1;
        int nargs = ntok - 1;
        if (!strcmp(cmd, "case")) {
            printf("case %s\n", nargs ? arg[0] : "?");
        } else if (!strcmp(cmd, "instantiate")) {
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
                c, 0, 0.0, number(arg, nargs, 0, line), nargs > 1,
                nargs > 1 ? number(arg, nargs, 1, line) : 0.0));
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
            done("fmi2DoStep", FN(DoStep, fmi2DoStep)(c, number(arg, nargs, 0, line),
                                                      number(arg, nargs, 1, line), 1));
        } else if (!strcmp(cmd, "set")) {
            size_t k = pairs(arg, nargs, vr, value, line);
            done("fmi2SetReal", FN(SetReal, fmi2SetReal)(c, vr, k, value));
        } else if (!strcmp(cmd, "get")) {
            size_t k = refs(arg, nargs, vr, line);
            for (size_t i = 0; i < k; i++)
                value[i] = -12345.0; /* what an untouched value would show */
            fmi2Status s = FN(GetReal, fmi2GetReal)(c, vr, k, value);
            done("fmi2GetReal", s);
            print_values(s, value, k);
        } else if (!strcmp(cmd, "setint")) {
            size_t k = pairs(arg, nargs, vr, value, line);
            for (size_t i = 0; i < k; i++)
                ivalue[i] = (fmi2Integer)value[i];
            done("fmi2SetInteger", FN(SetInteger, fmi2SetInteger)(c, vr, k, ivalue));
        } else if (!strcmp(cmd, "getint")) {
            size_t k = refs(arg, nargs, vr, line);
            done("fmi2GetInteger", FN(GetInteger, fmi2GetInteger)(c, vr, k, ivalue));
        } else if (!strcmp(cmd, "getstate")) {
            int s = slot_of(arg, nargs, line);
            done("fmi2GetFMUstate", FN(StateCall, fmi2GetFMUstate)(c, &states[s]));
        } else if (!strcmp(cmd, "setstate")) {
            int s = slot_of(arg, nargs, line);
            done("fmi2SetFMUstate", FN(SetState, fmi2SetFMUstate)(c, states[s]));
        } else if (!strcmp(cmd, "freestate")) {
            int s = slot_of(arg, nargs, line);
            done("fmi2FreeFMUstate", FN(StateCall, fmi2FreeFMUstate)(c, &states[s]));
        } else if (!strcmp(cmd, "serialize")) {
            int s = slot_of(arg, nargs, line);
            fmi2Status st = FN(StateSize, fmi2SerializedFMUstateSize)(c, states[s], &sizes[s]);
            done("fmi2SerializedFMUstateSize", st);
            if (st == fmi2OK) {
                free(bytes[s]);
                bytes[s] = malloc(sizes[s] ? sizes[s] : 1);
                done("fmi2SerializeFMUstate",
                     FN(Serialize, fmi2SerializeFMUstate)(c, states[s], bytes[s], sizes[s]));
            }
        } else if (!strcmp(cmd, "deserialize")) {
            int s = slot_of(arg, nargs, line);
            if (!bytes[s])
                bad_script(line, "no serialized state in this slot");
            done("fmi2DeSerializeFMUstate",
                 FN(DeSerialize, fmi2DeSerializeFMUstate)(c, bytes[s], sizes[s], &states[s]));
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
            done("fmi2SetTime", FN(SetTime, fmi2SetTime)(c, number(arg, nargs, 0, line)));
        } else if (!strcmp(cmd, "setx")) {
            if (nargs > MAX_VARS)
                bad_script(line, "too many values");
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
            bad_script(line, "unknown command");
        }
    }
    for (int s = 0; s < SLOTS; s++)
        free(bytes[s]);
    dlclose(lib);
    return 0;
}

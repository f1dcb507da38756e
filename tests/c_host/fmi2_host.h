/* What the plain C test hosts share (fmu_host.c, me_host.c, conformance_host.c): the FMI 2.0
 * types and function types they call through, written out so that a host needs no header but
 * this one, the logger they give the FMUs and the symbol lookup.
 *
 * The logger prints every message as "log <status> <category> <message>" (the message is a
 * printf format, FMI 2.0 section 2.1.5) and flushes; a missing symbol ends the host with
 * exit status 2.
 */
#ifndef CRUISEFMU_TEST_FMI2_HOST_H
#define CRUISEFMU_TEST_FMI2_HOST_H

#include "host_lib.h"
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef const char *fmi2String;
typedef int fmi2Boolean;
typedef int fmi2Integer;
typedef double fmi2Real;
typedef char fmi2Byte;
typedef unsigned int fmi2ValueReference;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum { fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated } fmi2StatusKind;
typedef struct {
    fmi2Boolean newDiscreteStatesNeeded, terminateSimulation, nominalsOfContinuousStatesChanged,
        valuesOfContinuousStatesChanged, nextEventTimeDefined;
    fmi2Real nextEventTime;
} fmi2EventInfo;
typedef struct {
    void (*logger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

typedef fmi2Component (*Instantiate)(fmi2String, fmi2Type, fmi2String, fmi2String,
                                     const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean);
typedef void (*FreeInstance)(fmi2Component);
typedef fmi2Status (*SetupExperiment)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean,
                                      fmi2Real);
typedef fmi2Status (*Call)(fmi2Component);
typedef fmi2Status (*DoStep)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
typedef fmi2Status (*GetReal)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Real[]);
typedef fmi2Status (*SetReal)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Real[]);
typedef fmi2Status (*SetTime)(fmi2Component, fmi2Real);
typedef fmi2Status (*RealArray)(fmi2Component, fmi2Real[], size_t);
typedef fmi2Status (*SetStates)(fmi2Component, const fmi2Real[], size_t);
typedef fmi2Status (*NewDiscreteStates)(fmi2Component, fmi2EventInfo *);
typedef fmi2Status (*CompletedStep)(fmi2Component, fmi2Boolean, fmi2Boolean *, fmi2Boolean *);

static inline void host_logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                               fmi2String category, fmi2String message, ...)
{
    char text[4096];
    va_list args;
    (void)env;
    (void)instance;
    va_start(args, message);
    vsnprintf(text, sizeof text, message, args); /* the message is a printf format */
    va_end(args);
    printf("log %d %s %s\n", (int)status, category ? category : "-", text);
    fflush(stdout);
}

/* dlopen UNZIP_DIR/binaries/linux64/MODEL.so (RTLD_LOCAL); failing, the host ends (2) */
static inline void *host_open(const char *dir, const char *model, const char *host)
{
    return host_library(dir, "linux64", model, host);
}

/* the functions every host calls, looked up into the like-named fields of its Fmu `f`
   (whose lib is open); a macro, as each host's Fmu is a struct of its own */
#define HOST_LOAD_COMMON(f, host)                                                              \
    do {                                                                                       \
        (f)->instantiate = (Instantiate)host_symbol((f)->lib, host, "fmi2Instantiate");        \
        (f)->setup = (SetupExperiment)host_symbol((f)->lib, host, "fmi2SetupExperiment");      \
        (f)->enter = (Call)host_symbol((f)->lib, host, "fmi2EnterInitializationMode");         \
        (f)->leave = (Call)host_symbol((f)->lib, host, "fmi2ExitInitializationMode");          \
        (f)->terminate = (Call)host_symbol((f)->lib, host, "fmi2Terminate");                   \
        (f)->get_real = (GetReal)host_symbol((f)->lib, host, "fmi2GetReal");                   \
        (f)->set_real = (SetReal)host_symbol((f)->lib, host, "fmi2SetReal");                   \
        (f)->free_instance = (FreeInstance)host_symbol((f)->lib, host, "fmi2FreeInstance");    \
    } while (0)

#endif

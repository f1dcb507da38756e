/* What the plain C FMI 3.0 test hosts share (fmu3_host.c, conformance3_host.c): the FMI 3.0
 * types and function types they call through, written out so that a host needs no header but
 * this one, the logger they give the FMUs, the symbol lookup and the library's path.
 *
 * The logger prints every message as "log <status> <category> <message>" (FMI 3.0 messages
 * are not formats) and flushes; a missing symbol ends the host with exit status 2.
 */
#ifndef CRUISEFMU_TEST_FMI3_HOST_H
#define CRUISEFMU_TEST_FMI3_HOST_H

#include "host_lib.h"
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

typedef void *fmi3Instance;
typedef void *fmi3InstanceEnvironment;
typedef void *fmi3FMUState;
typedef const char *fmi3String;
typedef bool fmi3Boolean;
typedef int32_t fmi3Int32;
typedef double fmi3Float64;
typedef uint8_t fmi3Byte;
typedef uint32_t fmi3ValueReference;
typedef enum { fmi3OK, fmi3Warning, fmi3Discard, fmi3Error, fmi3Fatal } fmi3Status;
typedef void (*fmi3LogMessageCallback)(fmi3InstanceEnvironment, fmi3Status, fmi3String, fmi3String);
typedef void (*fmi3IntermediateUpdateCallback)(fmi3InstanceEnvironment, fmi3Float64, fmi3Boolean,
                                               fmi3Boolean, fmi3Boolean, fmi3Boolean,
                                               fmi3Boolean *, fmi3Float64 *);

typedef fmi3Instance (*InstantiateCS)(fmi3String, fmi3String, fmi3String, fmi3Boolean, fmi3Boolean,
                                      fmi3Boolean, fmi3Boolean, const fmi3ValueReference[], size_t,
                                      fmi3InstanceEnvironment, fmi3LogMessageCallback,
                                      fmi3IntermediateUpdateCallback);
typedef fmi3Instance (*InstantiateME)(fmi3String, fmi3String, fmi3String, fmi3Boolean, fmi3Boolean,
                                      fmi3InstanceEnvironment, fmi3LogMessageCallback);
typedef void (*FreeInstance)(fmi3Instance);
typedef fmi3Status (*EnterInitialization)(fmi3Instance, fmi3Boolean, fmi3Float64, fmi3Float64,
                                          fmi3Boolean, fmi3Float64);
typedef fmi3Status (*Call)(fmi3Instance);
typedef fmi3Status (*DoStep)(fmi3Instance, fmi3Float64, fmi3Float64, fmi3Boolean, fmi3Boolean *,
                             fmi3Boolean *, fmi3Boolean *, fmi3Float64 *);
typedef fmi3Status (*GetFloat64)(fmi3Instance, const fmi3ValueReference[], size_t, fmi3Float64[],
                                 size_t);
typedef fmi3Status (*SetFloat64)(fmi3Instance, const fmi3ValueReference[], size_t,
                                 const fmi3Float64[], size_t);
typedef fmi3Status (*SetTime)(fmi3Instance, fmi3Float64);
typedef fmi3Status (*Float64Array)(fmi3Instance, fmi3Float64[], size_t);
typedef fmi3Status (*SetStates)(fmi3Instance, const fmi3Float64[], size_t);
typedef fmi3Status (*UpdateDiscreteStates)(fmi3Instance, fmi3Boolean *, fmi3Boolean *,
                                           fmi3Boolean *, fmi3Boolean *, fmi3Boolean *,
                                           fmi3Float64 *);
typedef fmi3Status (*CompletedStep)(fmi3Instance, fmi3Boolean, fmi3Boolean *, fmi3Boolean *);
typedef fmi3Status (*Count)(fmi3Instance, size_t *);

static inline void host_logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                               fmi3String message)
{
    (void)env;
    printf("log %d %s %s\n", (int)status, category ? category : "-", message ? message : "");
    fflush(stdout);
}

/* dlopen UNZIP_DIR/binaries/x86_64-linux/MODEL.so (RTLD_LOCAL); failing, the host ends (2) */
static inline void *host_open(const char *dir, const char *model, const char *host)
{
    return host_library(dir, "x86_64-linux", model, host);
}

/* FMI 3.0's resourcePath: UNZIP_DIR/resources/, a plain path with the trailing separator */
static inline void host_resources(const char *dir, char *out, size_t size)
{
    snprintf(out, size, "%s/resources/", dir);
}

#endif

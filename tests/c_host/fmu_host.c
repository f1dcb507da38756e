/* Minimal FMI 2.0 Co-Simulation host in plain C, to check that the cruisefmu
 * FMUs load outside Python (see README, "Loading the FMUs in another tool").
 *
 *   fmu_host UNZIP_DIR MODEL GUID STEPS STEP_S [VR=VALUE ...] [?VR ...]
 *
 * dlopens UNZIP_DIR/binaries/linux64/MODEL.so, instantiates it with the GUID
 * and the file:// URI of UNZIP_DIR/resources, sets every VR=VALUE in
 * initialization mode, then does STEPS steps of STEP_S seconds. The ?VR
 * outputs are printed after initialization and after every step as
 *   out <step> <time> <value> [<value> ...]      (%.17g, exact round trip)
 * FMU log messages are printed as
 *   log <status> <category> <message>
 * A step that does not return fmi2OK prints "status doStep <status>" and ends
 * the run (exit status 3); other failures exit with status 2.
 *
 * The pythonfmu binary calls the Python C-API without linking libpython, so
 * run it with the settings of `cruisefmu env` (LD_PRELOAD of libpython,
 * PYTHONHOME, PYTHONPATH). The resource location must be exactly "file://"
 * followed by an absolute path: pythonfmu strips that prefix and decodes only
 * %20, and a location it cannot use crashes fmi2Instantiate.
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef const char *fmi2String;
typedef int fmi2Boolean;
typedef double fmi2Real;
typedef unsigned int fmi2ValueReference;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;

typedef struct {
    void (*logger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

typedef fmi2Component (*Instantiate)(fmi2String, fmi2Type, fmi2String, fmi2String,
                                     const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean);
typedef fmi2Status (*SetupExperiment)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real,
                                      fmi2Boolean, fmi2Real);
typedef fmi2Status (*ComponentCall)(fmi2Component);
typedef fmi2Status (*RealAccess)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Real[]);
typedef fmi2Status (*SetRealFn)(fmi2Component, const fmi2ValueReference[], size_t,
                                const fmi2Real[]);
typedef fmi2Status (*DoStep)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
typedef void (*FreeInstance)(fmi2Component);

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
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

static void *symbol(void *lib, const char *name)
{
    void *f = dlsym(lib, name);
    if (!f) {
        fprintf(stderr, "fmu_host: missing %s: %s\n", name, dlerror());
        exit(2);
    }
    return f;
}

static void check(fmi2Status s, const char *what)
{
    if (s != fmi2OK) {
        printf("status %s %d\n", what, (int)s);
        exit(2);
    }
}

int main(int argc, char **argv)
{
    if (argc < 6) {
        fprintf(stderr, "usage: %s UNZIP_DIR MODEL GUID STEPS STEP_S [VR=VALUE ...] [?VR ...]\n",
                argv[0]);
        return 2;
    }
    const char *dir = argv[1], *model = argv[2], *guid = argv[3];
    int steps = atoi(argv[4]);
    double h = atof(argv[5]);

    fmi2ValueReference set_vr[64], get_vr[64];
    fmi2Real set_value[64], got[64];
    size_t n_set = 0, n_get = 0;
    for (int i = 6; i < argc && n_set < 64 && n_get < 64; i++) {
        if (argv[i][0] == '?') {
            get_vr[n_get++] = (fmi2ValueReference)strtoul(argv[i] + 1, NULL, 10);
        } else {
            char *eq = strchr(argv[i], '=');
            if (!eq) {
                fprintf(stderr, "fmu_host: bad argument %s\n", argv[i]);
                return 2;
            }
            set_vr[n_set] = (fmi2ValueReference)strtoul(argv[i], NULL, 10);
            set_value[n_set++] = strtod(eq + 1, NULL);
        }
    }

    char path[4096], uri[4096];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", dir, model);
    /* file:// + absolute path = file:///...; a space is written %20 (the only
     * escape pythonfmu decodes) */
    size_t n = (size_t)snprintf(uri, sizeof uri, "file://");
    for (const char *p = dir; *p && n + 4 < sizeof uri; p++)
        n += (size_t)(*p == ' ' ? snprintf(uri + n, 4, "%%20") : snprintf(uri + n, 2, "%c", *p));
    snprintf(uri + n, sizeof uri - n, "/resources");
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "fmu_host: dlopen failed: %s\n", dlerror());
        return 2;
    }

    Instantiate instantiate = (Instantiate)symbol(lib, "fmi2Instantiate");
    SetupExperiment setup = (SetupExperiment)symbol(lib, "fmi2SetupExperiment");
    ComponentCall enter = (ComponentCall)symbol(lib, "fmi2EnterInitializationMode");
    ComponentCall leave = (ComponentCall)symbol(lib, "fmi2ExitInitializationMode");
    SetRealFn set_real = (SetRealFn)symbol(lib, "fmi2SetReal");
    RealAccess get_real = (RealAccess)symbol(lib, "fmi2GetReal");
    DoStep do_step = (DoStep)symbol(lib, "fmi2DoStep");
    ComponentCall terminate = (ComponentCall)symbol(lib, "fmi2Terminate");
    FreeInstance free_instance = (FreeInstance)symbol(lib, "fmi2FreeInstance");

    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c = instantiate("c_host", fmi2CoSimulation, guid, uri, &callbacks, 0, 1);
    if (!c) {
        fprintf(stderr, "fmu_host: fmi2Instantiate failed\n");
        return 2;
    }
    check(setup(c, 0, 0.0, 0.0, 0, 0.0), "setupExperiment");
    check(enter(c), "enterInitializationMode");
    if (n_set)
        check(set_real(c, set_vr, n_set, set_value), "setReal");
    check(leave(c), "exitInitializationMode");

    int code = 0;
    double t = 0.0;
    for (int k = 0; k <= steps; k++) {
        if (k > 0) {
            fmi2Status s = do_step(c, t, h, 1);
            t = k * h;
            if (s != fmi2OK) {
                printf("status doStep %d\n", (int)s);
                code = 3;
                break;
            }
        }
        if (n_get) {
            check(get_real(c, get_vr, n_get, got), "getReal");
            printf("out %d %.17g", k, t);
            for (size_t i = 0; i < n_get; i++)
                printf(" %.17g", got[i]);
            printf("\n");
        }
    }
    fflush(stdout);
    if (code == 0)
        check(terminate(c), "terminate");
    free_instance(c);
    /* No dlclose: glibc keeps this library loaded anyway (it has STB_GNU_UNIQUE
     * symbols), and the interpreter it started is finalized at process exit. */
    return code;
}

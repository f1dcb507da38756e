/* Minimal FMI 2.0 Co-Simulation host in plain C, to check that the cruisefmu
 * FMUs load outside Python with no setup (see README, "Loading the FMUs in
 * another tool").
 *
 *   fmu_host STEPS STEP_S UNZIP_DIR MODEL GUID [VR=VALUE ...] [?VR ...]
 *                        [-- UNZIP_DIR MODEL GUID [VR=VALUE ...] [?VR ...] ...]
 *
 * For each FMU (up to 8, separated by --): dlopens UNZIP_DIR/binaries/linux64/
 * MODEL.so, instantiates it with the GUID and the file:// URI of
 * UNZIP_DIR/resources, sets every VR=VALUE in initialization mode. Then all
 * FMUs do STEPS steps of STEP_S seconds side by side. The ?VR outputs of FMU
 * number <fmu> (0, 1, ...) are printed after initialization and every step as
 *   out <fmu> <step> <time> <value> [<value> ...]      (%.17g, exact round trip)
 * FMU log messages are printed as
 *   log <status> <category> <message>
 * A step that does not return fmi2OK prints "status doStep <status>" and ends
 * the run (exit status 3); other failures exit with status 2. At the end every
 * instance is terminated and freed, and every library dlclosed.
 *
 * The host does nothing for Python: the FMU's binary finds the interpreter it
 * was built with by itself. The resource location is "file://" followed by the
 * absolute path, a space written %20.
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

typedef struct {
    void *lib;
    fmi2Component c;
    SetupExperiment setup;
    ComponentCall enter, leave, terminate;
    SetRealFn set_real;
    RealAccess get_real;
    DoStep do_step;
    FreeInstance free_instance;
    fmi2ValueReference set_vr[64], get_vr[64];
    fmi2Real set_value[64], got[64];
    size_t n_set, n_get;
} Fmu;

/* argv[*i...] up to "--" or the end: one FMU, loaded and initialized */
static void open_fmu(Fmu *f, int argc, char **argv, int *i, const fmi2CallbackFunctions *callbacks)
{
    if (*i + 3 > argc) {
        fprintf(stderr, "fmu_host: expected UNZIP_DIR MODEL GUID\n");
        exit(2);
    }
    const char *dir = argv[*i], *model = argv[*i + 1], *guid = argv[*i + 2];
    for (*i += 3; *i < argc && strcmp(argv[*i], "--") != 0; (*i)++) {
        if (argv[*i][0] == '?' && f->n_get < 64) {
            f->get_vr[f->n_get++] = (fmi2ValueReference)strtoul(argv[*i] + 1, NULL, 10);
        } else {
            char *eq = strchr(argv[*i], '=');
            if (!eq || f->n_set >= 64) {
                fprintf(stderr, "fmu_host: bad argument %s\n", argv[*i]);
                exit(2);
            }
            f->set_vr[f->n_set] = (fmi2ValueReference)strtoul(argv[*i], NULL, 10);
            f->set_value[f->n_set++] = strtod(eq + 1, NULL);
        }
    }
    char path[4096], uri[4096];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", dir, model);
    size_t n = (size_t)snprintf(uri, sizeof uri, "file://");
    for (const char *p = dir; *p && n + 4 < sizeof uri; p++)
        n += (size_t)(*p == ' ' ? snprintf(uri + n, 4, "%%20") : snprintf(uri + n, 2, "%c", *p));
    snprintf(uri + n, sizeof uri - n, "/resources");
    f->lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!f->lib) {
        fprintf(stderr, "fmu_host: dlopen failed: %s\n", dlerror());
        exit(2);
    }
    Instantiate instantiate = (Instantiate)symbol(f->lib, "fmi2Instantiate");
    f->setup = (SetupExperiment)symbol(f->lib, "fmi2SetupExperiment");
    f->enter = (ComponentCall)symbol(f->lib, "fmi2EnterInitializationMode");
    f->leave = (ComponentCall)symbol(f->lib, "fmi2ExitInitializationMode");
    f->set_real = (SetRealFn)symbol(f->lib, "fmi2SetReal");
    f->get_real = (RealAccess)symbol(f->lib, "fmi2GetReal");
    f->do_step = (DoStep)symbol(f->lib, "fmi2DoStep");
    f->terminate = (ComponentCall)symbol(f->lib, "fmi2Terminate");
    f->free_instance = (FreeInstance)symbol(f->lib, "fmi2FreeInstance");
    f->c = instantiate("c_host", fmi2CoSimulation, guid, uri, callbacks, 0, 1);
    if (!f->c) {
        fprintf(stderr, "fmu_host: fmi2Instantiate failed\n");
        exit(2);
    }
    check(f->setup(f->c, 0, 0.0, 0.0, 0, 0.0), "setupExperiment");
    check(f->enter(f->c), "enterInitializationMode");
    if (f->n_set)
        check(f->set_real(f->c, f->set_vr, f->n_set, f->set_value), "setReal");
    check(f->leave(f->c), "exitInitializationMode");
}

static void print_outputs(Fmu *f, int index, int k, double t)
{
    if (!f->n_get)
        return;
    check(f->get_real(f->c, f->get_vr, f->n_get, f->got), "getReal");
    printf("out %d %d %.17g", index, k, t);
    for (size_t i = 0; i < f->n_get; i++)
        printf(" %.17g", f->got[i]);
    printf("\n");
}

int main(int argc, char **argv)
{
    if (argc < 6) {
        fprintf(stderr, "usage: %s STEPS STEP_S UNZIP_DIR MODEL GUID [VR=VALUE ...] [?VR ...] "
                "[-- UNZIP_DIR MODEL GUID ...]\n", argv[0]);
        return 2;
    }
    int steps = atoi(argv[1]);
    double h = atof(argv[2]);
    static Fmu fmus[8];
    int n_fmus = 0;
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    for (int i = 3; i < argc && n_fmus < 8; i++)
        open_fmu(&fmus[n_fmus++], argc, argv, &i, &callbacks);

    int code = 0;
    double t = 0.0;
    for (int k = 0; k <= steps && code == 0; k++) {
        for (int j = 0; j < n_fmus && k > 0; j++) {
            fmi2Status s = fmus[j].do_step(fmus[j].c, t, h, 1);
            if (s != fmi2OK) {
                printf("status doStep %d\n", (int)s);
                code = 3;
                break;
            }
        }
        if (k > 0)
            t = k * h;
        for (int j = 0; j < n_fmus && code == 0; j++)
            print_outputs(&fmus[j], j, k, t);
    }
    fflush(stdout);
    for (int j = 0; j < n_fmus; j++) {
        if (code == 0)
            check(fmus[j].terminate(fmus[j].c), "terminate");
        fmus[j].free_instance(fmus[j].c);
        dlclose(fmus[j].lib);
    }
    return code;
}

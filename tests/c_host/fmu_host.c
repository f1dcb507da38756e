/* Minimal FMI 2.0 Co-Simulation host in plain C, to check that the cruisefmu
 * FMUs load outside Python with no setup (see README, "Loading the FMUs in
 * another tool").
 *
 *   fmu_host [--threads] STEPS STEP_S UNZIP_DIR MODEL GUID [VR=VALUE ...] [?VR ...]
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
 * --skip-failed: an FMU whose fmi2Instantiate returns NULL is left out (after the
 * message "fmu_host: fmi2Instantiate failed"), the others run; the exit status
 * is then 4 instead of 0.
 *
 * --threads: each FMU runs in a thread of its own: the threads dlopen their FMU
 * (RTLD_LOCAL), meet at a barrier, then instantiate at the same moment and do
 * their steps; the outputs are printed after all threads are done, in the same
 * format (the numbers do not depend on the mode: the FMUs are not connected).
 *
 * The host does nothing for Python: the FMU's binary finds the interpreter it
 * was built with by itself. The resource location is "file://" followed by the
 * absolute path, a space written %20.
 */
#define _POSIX_C_SOURCE 200809L /* pthread_barrier_t */
#include <dlfcn.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2_host.h"

static void *symbol(void *lib, const char *name)
{
    return host_symbol(lib, "fmu_host", name);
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
    Call enter, leave, terminate;
    SetReal set_real;
    GetReal get_real;
    DoStep do_step;
    FreeInstance free_instance;
    Instantiate instantiate;
    fmi2ValueReference set_vr[64], get_vr[64];
    fmi2Real set_value[64], got[64];
    size_t n_set, n_get;
    const char *dir, *model, *guid;
    char *out;          /* --threads: the printed lines, kept until the end */
    size_t out_len, out_cap;
} Fmu;

static const fmi2CallbackFunctions callbacks = {host_logger, calloc, free, NULL, NULL};
static int skip_failed;

/* argv[*i...] up to "--" or the end: one FMU's arguments */
static void parse_fmu(Fmu *f, int argc, char **argv, int *i)
{
    if (*i + 3 > argc) {
        fprintf(stderr, "fmu_host: expected UNZIP_DIR MODEL GUID\n");
        exit(2);
    }
    f->dir = argv[*i], f->model = argv[*i + 1], f->guid = argv[*i + 2];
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
}

/* dlopen the FMU's binary and look up the functions used */
static void load_fmu(Fmu *f)
{
    f->lib = host_open(f->dir, f->model, "fmu_host");
    HOST_LOAD_COMMON(f, "fmu_host");
    f->do_step = (DoStep)symbol(f->lib, "fmi2DoStep");
}

/* instantiate and initialize the loaded FMU */
static void init_fmu(Fmu *f)
{
    char uri[4096];
    resource_uri(f->dir, uri, sizeof uri);
    f->c = f->instantiate("c_host", fmi2CoSimulation, f->guid, uri, &callbacks, 0, 1);
    if (!f->c) {
        fprintf(stderr, "fmu_host: fmi2Instantiate failed\n");
        if (skip_failed)
            return;
        exit(2);
    }
    check(f->setup(f->c, 0, 0.0, 0.0, 0, 0.0), "setupExperiment");
    check(f->enter(f->c), "enterInitializationMode");
    if (f->n_set)
        check(f->set_real(f->c, f->set_vr, f->n_set, f->set_value), "setReal");
    check(f->leave(f->c), "exitInitializationMode");
}

/* printf into the FMU's buffer (--threads) or to stdout */
__attribute__((format(printf, 2, 3)))
static void emit(Fmu *f, const char *fmt, ...)
{
    char line[256];
    va_list args;
    va_start(args, fmt);
    int n = vsnprintf(line, sizeof line, fmt, args);
    va_end(args);
    if (n < 0)
        return;
    if (!f->out_cap) {
        fputs(line, stdout);
        return;
    }
    if (f->out_len + (size_t)n + 1 > f->out_cap) {
        f->out_cap = 2 * f->out_cap + (size_t)n + 1;
        f->out = realloc(f->out, f->out_cap);
        if (!f->out)
            exit(2);
    }
    memcpy(f->out + f->out_len, line, (size_t)n + 1);
    f->out_len += (size_t)n;
}

static void print_outputs(Fmu *f, int index, int k, double t)
{
    if (!f->n_get)
        return;
    check(f->get_real(f->c, f->get_vr, f->n_get, f->got), "getReal");
    emit(f, "out %d %d %.17g", index, k, t);
    for (size_t i = 0; i < f->n_get; i++)
        emit(f, " %.17g", f->got[i]);
    emit(f, "\n");
}

static int steps;
static double h;
static pthread_barrier_t barrier;
static Fmu fmus[8];

/* --threads: one FMU from dlopen to its last step; returns its exit status */
static void *run_alone(void *arg)
{
    Fmu *f = arg;
    int index = (int)(f - fmus), code = 0;
    f->out_cap = 4096;
    f->out = malloc(f->out_cap);
    if (!f->out)
        exit(2);
    f->out[0] = '\0';
    load_fmu(f);
    pthread_barrier_wait(&barrier);
    init_fmu(f);
    if (!f->c)
        return (void *)4L;
    print_outputs(f, index, 0, 0.0);
    for (int k = 1; k <= steps && code == 0; k++) {
        fmi2Status s = f->do_step(f->c, (k - 1) * h, h, 1);
        if (s != fmi2OK) {
            emit(f, "status doStep %d\n", (int)s);
            code = 3;
        } else {
            print_outputs(f, index, k, k * h);
        }
    }
    return (void *)(long)code;
}

int main(int argc, char **argv)
{
    if (argc < 6) {
        fprintf(stderr, "usage: %s STEPS STEP_S UNZIP_DIR MODEL GUID [VR=VALUE ...] [?VR ...] "
                "[-- UNZIP_DIR MODEL GUID ...]\n", argv[0]);
        return 2;
    }
    int threads = 0;
    while (argc > 1 && (!strcmp(argv[1], "--threads") || !strcmp(argv[1], "--skip-failed"))) {
        threads |= !strcmp(argv[1], "--threads");
        skip_failed |= !strcmp(argv[1], "--skip-failed");
        argv++;
        argc--;
    }
    steps = atoi(argv[1]);
    h = atof(argv[2]);
    int n_fmus = 0;
    for (int i = 3; i < argc && n_fmus < 8; i++)
        parse_fmu(&fmus[n_fmus++], argc, argv, &i);

    int code = 0;
    if (threads) {
        pthread_t tid[8];
        pthread_barrier_init(&barrier, NULL, (unsigned)n_fmus);
        for (int j = 0; j < n_fmus; j++)
            if (pthread_create(&tid[j], NULL, run_alone, &fmus[j]) != 0)
                exit(2);
        for (int j = 0; j < n_fmus; j++) {
            void *rc;
            pthread_join(tid[j], &rc);
            if ((long)rc)
                code = (int)(long)rc;
        }
        for (int j = 0; j < n_fmus; j++)
            fputs(fmus[j].out, stdout);
        steps = -1; /* the side-by-side loop below is not run */
    }
    int skipped = 0;
    for (int j = 0; j < n_fmus && !threads; j++) {
        load_fmu(&fmus[j]);
        init_fmu(&fmus[j]);
        skipped += !fmus[j].c;
    }
    double t = 0.0;
    for (int k = 0; !threads && k <= steps && code == 0; k++) {
        for (int j = 0; j < n_fmus && k > 0; j++) {
            if (!fmus[j].c)
                continue;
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
            if (fmus[j].c)
                print_outputs(&fmus[j], j, k, t);
    }
    fflush(stdout);
    for (int j = 0; j < n_fmus; j++) {
        if (fmus[j].c && code == 0)
            check(fmus[j].terminate(fmus[j].c), "terminate");
        if (fmus[j].c)
            fmus[j].free_instance(fmus[j].c);
        dlclose(fmus[j].lib);
    }
    return code == 0 && skipped ? 4 : code;
}

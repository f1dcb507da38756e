/* Minimal FMI 2.0 Model Exchange host in plain C: explicit Euler with event handling, to
 * check that the cruisefmu FMUs run as Model Exchange outside Python with no setup
 * (tests/test_c_host_me.py; FMI 2.0.4 section 3.2.4's calling sequence).
 *
 *   me_host STEPS STEP_S UNZIP_DIR MODEL GUID NX NZ [VR=VALUE ...] [@T:VR=VALUE ...] [?VR ...]
 *                        [-- UNZIP_DIR MODEL GUID NX NZ ... ...]
 *
 * For each FMU (up to 8, separated by --; NX states, NZ event indicators as its
 * modelDescription.xml says): dlopens UNZIP_DIR/binaries/linux64/MODEL.so, instantiates it
 * for Model Exchange with the file:// URI of UNZIP_DIR/resources, sets every VR=VALUE in
 * initialization mode, runs the event iteration (fmi2NewDiscreteStates until no new
 * discrete states are needed) and enters continuous-time mode. Then every FMU takes STEPS
 * explicit Euler steps of STEP_S seconds side by side (not connected):
 *
 *   dx = fmi2GetDerivatives; x += h dx; fmi2SetTime(k h); fmi2SetContinuousStates(x);
 *   z = fmi2GetEventIndicators: a state event where one changes sign (z_prev <= 0 < z or
 *   z <= 0 < z_prev); fmi2CompletedIntegratorStep; a time event where an @T:VR=VALUE is due
 *   (T <= k h + h/2): fmi2EnterEventMode, the values set, the event iteration,
 *   fmi2EnterContinuousTimeMode (and x read again if the FMU changed it).
 *
 * Printed, per FMU <fmu> (0, 1, ...):
 *   out <fmu> <step> <time> <value> ...    the ?VR outputs after initialization and each step
 *   event <fmu> <step> <time> <kind> [<indicator> ...]   kind: state (the indicators that
 *                                          changed sign, 0-based), time, or step
 *   terminated <fmu> <step> <time>          the FMU ended the simulation (terminateSimulation):
 *                                          it is terminated and takes no more steps
 *   log <status> <category> <message>       the FMU's log messages
 * Every status is checked: any call that does not return fmi2OK prints
 *   status <call> <status>
 * and ends the run with exit status 3; bad arguments or a missing symbol exit 2. At the end
 * every instance still running is terminated and freed, and every library dlclosed.
 */
#include <string.h>

#include "fmi2_host.h"
#include "host_run.h"

typedef struct {
    Spec s;                 /* the arguments (host_run.h) */
    void *lib;
    fmi2Component c;
    fmi2Real got[MAX_VARS], x[MAX_VARS], dx[MAX_VARS], z[MAX_VARS], z_prev[MAX_VARS];
    int running;
    Instantiate instantiate;
    SetupExperiment setup;
    Call enter, leave, terminate, enter_event, enter_continuous;
    GetReal get_real;
    SetReal set_real;
    RealArray get_x, get_dx, get_z;
    SetStates set_x;
    SetTime set_time;
    NewDiscreteStates new_discrete;
    CompletedStep completed;
    FreeInstance free_instance;
} Fmu;

static const fmi2CallbackFunctions callbacks = {host_logger, calloc, free, NULL, NULL};

static void *symbol(void *lib, const char *name)
{
    return host_symbol(lib, "me_host", name);
}

/* every status is checked: anything but fmi2OK ends the run */
static void check(fmi2Status s, const char *call)
{
    if (s != fmi2OK) {
        printf("status %s %d\n", call, (int)s);
        fflush(stdout);
        exit(3);
    }
}

static void usage(const char *why)
{
    usage_of("me_host", why);
}

static void load_fmu(Fmu *f)
{
    f->lib = host_open(f->s.dir, f->s.model, "me_host");
    HOST_LOAD_COMMON(f, "me_host");
    f->enter_event = (Call)symbol(f->lib, "fmi2EnterEventMode");
    f->enter_continuous = (Call)symbol(f->lib, "fmi2EnterContinuousTimeMode");
    f->get_x = (RealArray)symbol(f->lib, "fmi2GetContinuousStates");
    f->get_dx = (RealArray)symbol(f->lib, "fmi2GetDerivatives");
    f->get_z = (RealArray)symbol(f->lib, "fmi2GetEventIndicators");
    f->set_x = (SetStates)symbol(f->lib, "fmi2SetContinuousStates");
    f->set_time = (SetTime)symbol(f->lib, "fmi2SetTime");
    f->new_discrete = (NewDiscreteStates)symbol(f->lib, "fmi2NewDiscreteStates");
    f->completed = (CompletedStep)symbol(f->lib, "fmi2CompletedIntegratorStep");
}

static void print_outputs(Fmu *f, int index, int k, double t)
{
    if (!f->s.n_get)
        return;
    check(f->get_real(f->c, f->s.get_vr, f->s.n_get, f->got), "fmi2GetReal");
    print_row(index, k, t, f->got, f->s.n_get);
}

/* fmi2NewDiscreteStates until no new discrete states are needed: 1 when the FMU ends the
 * simulation; *changed when it changed its states */
static int event_iteration(Fmu *f, int *changed)
{
    fmi2EventInfo info = {1, 0, 0, 0, 0, 0.0};
    *changed = 0;
    for (int round = 0; info.newDiscreteStatesNeeded && !info.terminateSimulation; round++) {
        if (round == 100)
            usage("no end to the event iteration after 100 rounds");
        check(f->new_discrete(f->c, &info), "fmi2NewDiscreteStates");
        *changed |= info.valuesOfContinuousStatesChanged;
    }
    return info.terminateSimulation;
}

static void ended(Fmu *f, int index, int k, double t)
{
    printf("terminated %d %d %.17g\n", index, k, t);
    check(f->terminate(f->c), "fmi2Terminate");
    f->running = 0;
}

static void init_fmu(Fmu *f, int index)
{
    char uri[4096];
    resource_uri(f->s.dir, uri, sizeof uri);
    f->c = f->instantiate("me_host", fmi2ModelExchange, f->s.guid, uri, &callbacks, 0, 1);
    if (!f->c) {
        fprintf(stderr, "me_host: fmi2Instantiate failed\n");
        exit(2);
    }
    check(f->setup(f->c, 0, 0.0, 0.0, 0, 0.0), "fmi2SetupExperiment");
    check(f->enter(f->c), "fmi2EnterInitializationMode");
    if (f->s.n_set)
        check(f->set_real(f->c, f->s.set_vr, f->s.n_set, f->s.set_value), "fmi2SetReal");
    check(f->leave(f->c), "fmi2ExitInitializationMode");
    f->running = 1;
    int changed;
    if (event_iteration(f, &changed)) {
        ended(f, index, 0, 0.0);
        return;
    }
    check(f->enter_continuous(f->c), "fmi2EnterContinuousTimeMode");
    check(f->get_x(f->c, f->x, f->s.nx), "fmi2GetContinuousStates");
    check(f->get_z(f->c, f->z_prev, f->s.nz), "fmi2GetEventIndicators");
}

/* one explicit Euler step of one FMU, of h to t_next, with its events */
static void step_fmu(Fmu *f, int index, int k, double t_next, double h)
{
    Spec *sp = &f->s;
    check(f->get_dx(f->c, f->dx, sp->nx), "fmi2GetDerivatives");
    for (size_t i = 0; i < sp->nx; i++)
        f->x[i] += h * f->dx[i];
    check(f->set_time(f->c, t_next), "fmi2SetTime");
    check(f->set_x(f->c, f->x, sp->nx), "fmi2SetContinuousStates");
    check(f->get_z(f->c, f->z, sp->nz), "fmi2GetEventIndicators");
    char crossed[1024];
    size_t used = crossings(f->z_prev, f->z, sp->nz, crossed, sizeof crossed);
    fmi2Boolean step_event = 0, terminate = 0;
    check(f->completed(f->c, 1, &step_event, &terminate), "fmi2CompletedIntegratorStep");
    if (terminate) {
        ended(f, index, k, t_next);
        return;
    }
    int time_event = time_event_due(sp, t_next, h);
    if (!used && !time_event && !step_event) {
        memcpy(f->z_prev, f->z, sp->nz * sizeof *f->z);
        return;
    }
    printf("event %d %d %.17g %s%s\n", index, k, t_next,
           used ? "state" : time_event ? "time" : "step", crossed);
    check(f->enter_event(f->c), "fmi2EnterEventMode");
    for (; time_event_due(sp, t_next, h); sp->next_event++)
        check(f->set_real(f->c, &sp->event_vr[sp->next_event], 1, &sp->event_value[sp->next_event]),
              "fmi2SetReal");
    int changed;
    if (event_iteration(f, &changed)) {
        ended(f, index, k, t_next);
        return;
    }
    check(f->enter_continuous(f->c), "fmi2EnterContinuousTimeMode");
    if (changed)
        check(f->get_x(f->c, f->x, sp->nx), "fmi2GetContinuousStates");
    check(f->get_z(f->c, f->z_prev, sp->nz), "fmi2GetEventIndicators");
}

static Fmu fmus[MAX_FMUS];

static void start(int j)
{
    load_fmu(&fmus[j]);
    init_fmu(&fmus[j], j);
}

static int running(int j)
{
    return fmus[j].running;
}

static void step(int j, int k, double t_next, double h)
{
    step_fmu(&fmus[j], j, k, t_next, h);
}

static void print(int j, int k, double t)
{
    print_outputs(&fmus[j], j, k, t);
}

static void finish(int j)
{
    if (fmus[j].running)
        check(fmus[j].terminate(fmus[j].c), "fmi2Terminate");
    fmus[j].free_instance(fmus[j].c);
    dlclose(fmus[j].lib);
}

int main(int argc, char **argv)
{
    if (argc < 8)
        usage("usage: me_host STEPS STEP_S UNZIP_DIR MODEL GUID NX NZ [VR=VALUE ...] "
              "[@T:VR=VALUE ...] [?VR ...] [-- ...]");
    setvbuf(stdout, NULL, _IOLBF, 0);
    int n_fmus = 0;
    for (int i = 3; i < argc && n_fmus < MAX_FMUS; i++)
        parse_spec(&fmus[n_fmus++].s, argc, argv, &i, "me_host");
    const Driver driver = {start, running, step, print, finish};
    side_by_side(&driver, n_fmus, atoi(argv[1]), atof(argv[2]));
    return 0;
}

/* Minimal FMI 3.0 host in plain C: Co-Simulation (fmi3DoStep) or Model Exchange (explicit
 * Euler with events), to check that the cruisefmu FMI 3.0 FMUs run outside Python with no
 * setup (tests/test_c_host_fmi3.py; FMI 3.0 sections 4.2 and 3.2's calling sequences).
 *
 *   fmu3_host cs|me STEPS STEP_S UNZIP_DIR MODEL TOKEN NX NZ [VR=VALUE ...] [@T:VR=VALUE ...]
 *                   [?VR ...] [-- UNZIP_DIR MODEL TOKEN NX NZ ... ...]
 *
 * For each FMU (up to 8, separated by --; host_run.h): dlopens
 * UNZIP_DIR/binaries/x86_64-linux/MODEL.so, instantiates it (fmi3InstantiateCoSimulation
 * with eventModeUsed and earlyReturnAllowed false, or fmi3InstantiateModelExchange) with
 * the resourcePath UNZIP_DIR/resources/, enters initialization mode at time 0, sets every
 * VR=VALUE and exits it; Model Exchange then runs the event iteration
 * (fmi3UpdateDiscreteStates until no update is needed) and enters continuous-time mode.
 * Then every FMU takes STEPS steps of STEP_S seconds side by side (not connected):
 *
 *   cs: the @T:VR=VALUE due set (T <= k h - h/2), fmi3DoStep((k - 1) h, h): a step that
 *       ends the simulation (terminateSimulation) ends the FMU's run at lastSuccessfulTime;
 *   me: dx = fmi3GetContinuousStateDerivatives; x += h dx; fmi3SetTime(k h);
 *       fmi3SetContinuousStates(x); z = fmi3GetEventIndicators: a state event where one
 *       changes sign; fmi3CompletedIntegratorStep; a time event where an @T is due: then
 *       fmi3EnterEventMode, the values set, the event iteration, fmi3EnterContinuousTimeMode.
 *
 * Printed, per FMU <fmu> (0, 1, ...), as tests/c_host/fmu_host.c and me_host.c print them:
 *   out <fmu> <step> <time> <value> ...    the ?VR outputs after initialization and each step
 *   event <fmu> <step> <time> <kind> [<indicator> ...]   me: state, time or step
 *   terminated <fmu> <step> <time>          the FMU ended the simulation
 *   log <status> <category> <message>       the FMU's log messages
 * Every status is checked: any call that does not return fmi3OK prints
 *   status <call> <status>
 * and ends the run with exit status 3; bad arguments or a missing symbol exit 2. At the end
 * every instance still running is terminated, every instance freed and every library
 * dlclosed.
 */
#include "fmi3_host.h"
#include "host_run.h"

typedef struct {
    Spec s;
    void *lib;
    fmi3Instance c;
    int running;
    double got[MAX_VARS], x[MAX_VARS], dx[MAX_VARS], z[MAX_VARS], z_prev[MAX_VARS];
    InstantiateCS instantiate_cs;
    InstantiateME instantiate_me;
    EnterInitialization enter;
    Call leave, terminate, enter_event, enter_continuous;
    GetFloat64 get;
    SetFloat64 set;
    DoStep do_step;
    Float64Array get_x, get_dx, get_z;
    SetStates set_x;
    SetTime set_time;
    UpdateDiscreteStates update;
    CompletedStep completed;
    FreeInstance free_instance;
} Fmu;

static int model_exchange;

static void *symbol(void *lib, const char *name)
{
    return host_symbol(lib, "fmu3_host", name);
}

/* every status is checked: anything but fmi3OK ends the run */
static void check(fmi3Status s, const char *call)
{
    if (s != fmi3OK) {
        printf("status %s %d\n", call, (int)s);
        fflush(stdout);
        exit(3);
    }
}

static void load_fmu(Fmu *f)
{
    f->lib = host_open(f->s.dir, f->s.model, "fmu3_host");
    void *lib = f->lib;
    f->instantiate_cs = (InstantiateCS)symbol(lib, "fmi3InstantiateCoSimulation");
    f->instantiate_me = (InstantiateME)symbol(lib, "fmi3InstantiateModelExchange");
    f->enter = (EnterInitialization)symbol(lib, "fmi3EnterInitializationMode");
    f->leave = (Call)symbol(lib, "fmi3ExitInitializationMode");
    f->terminate = (Call)symbol(lib, "fmi3Terminate");
    f->enter_event = (Call)symbol(lib, "fmi3EnterEventMode");
    f->enter_continuous = (Call)symbol(lib, "fmi3EnterContinuousTimeMode");
    f->get = (GetFloat64)symbol(lib, "fmi3GetFloat64");
    f->set = (SetFloat64)symbol(lib, "fmi3SetFloat64");
    f->do_step = (DoStep)symbol(lib, "fmi3DoStep");
    f->get_x = (Float64Array)symbol(lib, "fmi3GetContinuousStates");
    f->get_dx = (Float64Array)symbol(lib, "fmi3GetContinuousStateDerivatives");
    f->get_z = (Float64Array)symbol(lib, "fmi3GetEventIndicators");
    f->set_x = (SetStates)symbol(lib, "fmi3SetContinuousStates");
    f->set_time = (SetTime)symbol(lib, "fmi3SetTime");
    f->update = (UpdateDiscreteStates)symbol(lib, "fmi3UpdateDiscreteStates");
    f->completed = (CompletedStep)symbol(lib, "fmi3CompletedIntegratorStep");
    f->free_instance = (FreeInstance)symbol(lib, "fmi3FreeInstance");
}

static void print_outputs(Fmu *f, int index, int k, double t)
{
    if (!f->s.n_get)
        return;
    check(f->get(f->c, f->s.get_vr, f->s.n_get, f->got, f->s.n_get), "fmi3GetFloat64");
    print_row(index, k, t, f->got, f->s.n_get);
}

static void ended(Fmu *f, int index, int k, double t)
{
    printf("terminated %d %d %.17g\n", index, k, t);
    check(f->terminate(f->c), "fmi3Terminate");
    f->running = 0;
}

/* fmi3UpdateDiscreteStates until no update is needed: 1 when the FMU ends the simulation;
 * *changed when it changed its states */
static int event_iteration(Fmu *f, int *changed)
{
    fmi3Boolean needed = true, terminate = false, nominals, values, defined;
    double next;
    *changed = 0;
    for (int round = 0; needed && !terminate; round++) {
        if (round == 100)
            usage_of("fmu3_host", "no end to the event iteration after 100 rounds");
        check(f->update(f->c, &needed, &terminate, &nominals, &values, &defined, &next),
              "fmi3UpdateDiscreteStates");
        *changed |= values;
    }
    return terminate;
}

/* the @T:VR=VALUE due at t_next set, in the order given */
static void apply_time_events(Fmu *f, double t_next, double h)
{
    Spec *sp = &f->s;
    for (; time_event_due(sp, t_next, h); sp->next_event++)
        check(f->set(f->c, &sp->event_vr[sp->next_event], 1, &sp->event_value[sp->next_event], 1),
              "fmi3SetFloat64");
}

static void init_fmu(Fmu *f, int index)
{
    char resources[4096];
    host_resources(f->s.dir, resources, sizeof resources);
    f->c = model_exchange
        ? f->instantiate_me("fmu3_host", f->s.guid, resources, false, true, NULL, host_logger)
        : f->instantiate_cs("fmu3_host", f->s.guid, resources, false, true, false, false, NULL, 0,
                            NULL, host_logger, NULL);
    if (!f->c)
        usage_of("fmu3_host", "fmi3Instantiate failed");
    check(f->enter(f->c, false, 0.0, 0.0, false, 0.0), "fmi3EnterInitializationMode");
    if (f->s.n_set)
        check(f->set(f->c, f->s.set_vr, f->s.n_set, f->s.set_value, f->s.n_set), "fmi3SetFloat64");
    check(f->leave(f->c), "fmi3ExitInitializationMode");
    f->running = 1;
    if (!model_exchange)
        return;
    int changed;
    if (event_iteration(f, &changed)) {
        ended(f, index, 0, 0.0);
        return;
    }
    check(f->enter_continuous(f->c), "fmi3EnterContinuousTimeMode");
    check(f->get_x(f->c, f->x, f->s.nx), "fmi3GetContinuousStates");
    check(f->get_z(f->c, f->z_prev, f->s.nz), "fmi3GetEventIndicators");
}

/* one Co-Simulation step of one FMU, from t_next - h */
static void co_simulation_step(Fmu *f, int index, int k, double t_next, double h)
{
    fmi3Boolean event = true, terminate = true, early = true;
    double last = -1.0;
    apply_time_events(f, t_next - h, h);
    check(f->do_step(f->c, (k - 1) * h, h, true, &event, &terminate, &early, &last), "fmi3DoStep");
    if (event || early)
        usage_of("fmu3_host", "fmi3DoStep asked for an event or returned early: not allowed here");
    if (terminate)
        ended(f, index, k, last);
}

/* one explicit Euler step of one FMU, of h to t_next, with its events */
static void euler_step(Fmu *f, int index, int k, double t_next, double h)
{
    Spec *sp = &f->s;
    check(f->get_dx(f->c, f->dx, sp->nx), "fmi3GetContinuousStateDerivatives");
    for (size_t i = 0; i < sp->nx; i++)
        f->x[i] += h * f->dx[i];
    check(f->set_time(f->c, t_next), "fmi3SetTime");
    check(f->set_x(f->c, f->x, sp->nx), "fmi3SetContinuousStates");
    check(f->get_z(f->c, f->z, sp->nz), "fmi3GetEventIndicators");
    char crossed[1024];
    size_t used = crossings(f->z_prev, f->z, sp->nz, crossed, sizeof crossed);
    fmi3Boolean step_event = true, terminate = true;
    check(f->completed(f->c, true, &step_event, &terminate), "fmi3CompletedIntegratorStep");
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
    check(f->enter_event(f->c), "fmi3EnterEventMode");
    apply_time_events(f, t_next, h);
    int changed;
    if (event_iteration(f, &changed)) {
        ended(f, index, k, t_next);
        return;
    }
    check(f->enter_continuous(f->c), "fmi3EnterContinuousTimeMode");
    if (changed)
        check(f->get_x(f->c, f->x, sp->nx), "fmi3GetContinuousStates");
    check(f->get_z(f->c, f->z_prev, sp->nz), "fmi3GetEventIndicators");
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
    if (model_exchange)
        euler_step(&fmus[j], j, k, t_next, h);
    else
        co_simulation_step(&fmus[j], j, k, t_next, h);
}

static void print(int j, int k, double t)
{
    print_outputs(&fmus[j], j, k, t);
}

static void finish(int j)
{
    if (fmus[j].running)
        check(fmus[j].terminate(fmus[j].c), "fmi3Terminate");
    fmus[j].free_instance(fmus[j].c);
    dlclose(fmus[j].lib);
}

int main(int argc, char **argv)
{
    if (argc < 9 || (strcmp(argv[1], "cs") != 0 && strcmp(argv[1], "me") != 0))
        usage_of("fmu3_host", "usage: fmu3_host cs|me STEPS STEP_S UNZIP_DIR MODEL TOKEN NX NZ "
                 "[VR=VALUE ...] [@T:VR=VALUE ...] [?VR ...] [-- ...]");
    setvbuf(stdout, NULL, _IOLBF, 0);
    model_exchange = !strcmp(argv[1], "me");
    int n_fmus = 0;
    for (int i = 4; i < argc && n_fmus < MAX_FMUS; i++)
        parse_spec(&fmus[n_fmus++].s, argc, argv, &i, "fmu3_host");
    const Driver driver = {start, running, step, print, finish};
    side_by_side(&driver, n_fmus, atoi(argv[2]), atof(argv[3]));
    return 0;
}

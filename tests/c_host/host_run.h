/* What the plain C hosts of both FMI versions that run FMUs side by side share (me_host.c for
 * FMI 2.0 Model Exchange, fmu3_host.c for FMI 3.0): one FMU's arguments, the state events
 * between two evaluations of the event indicators and the time events that are due.
 *
 *   UNZIP_DIR MODEL GUID NX NZ [VR=VALUE ...] [@T:VR=VALUE ...] [?VR ...]
 *
 * NX and NZ: the number of continuous states and event indicators (modelDescription.xml);
 * VR=VALUE: set in initialization mode; @T:VR=VALUE: set at the time event T; ?VR: printed.
 */
#ifndef CRUISEFMU_TEST_HOST_RUN_H
#define CRUISEFMU_TEST_HOST_RUN_H

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MAX_FMUS 8
#define MAX_VARS 64

typedef struct {
    const char *dir, *model, *guid;
    size_t nx, nz;
    unsigned int set_vr[MAX_VARS], get_vr[MAX_VARS], event_vr[MAX_VARS];
    double set_value[MAX_VARS], event_value[MAX_VARS], event_time[MAX_VARS];
    size_t n_set, n_get, n_events, next_event;
} Spec;

static inline void usage_of(const char *host, const char *why)
{
    fprintf(stderr, "%s: %s\n", host, why);
    exit(2);
}

/* argv[*i...] up to "--" or the end: one FMU's arguments */
static inline void parse_spec(Spec *f, int argc, char **argv, int *i, const char *host)
{
    if (*i + 5 > argc)
        usage_of(host, "expected UNZIP_DIR MODEL GUID NX NZ");
    f->dir = argv[*i], f->model = argv[*i + 1], f->guid = argv[*i + 2];
    f->nx = strtoul(argv[*i + 3], NULL, 10), f->nz = strtoul(argv[*i + 4], NULL, 10);
    if (f->nx > MAX_VARS || f->nz > MAX_VARS)
        usage_of(host, "too many states or event indicators");
    for (*i += 5; *i < argc && strcmp(argv[*i], "--") != 0; (*i)++) {
        char *a = argv[*i], *eq = strchr(a, '=');
        if (a[0] == '?' && f->n_get < MAX_VARS) {
            f->get_vr[f->n_get++] = (unsigned int)strtoul(a + 1, NULL, 10);
        } else if (a[0] == '@' && eq && strchr(a, ':') && f->n_events < MAX_VARS) {
            f->event_time[f->n_events] = strtod(a + 1, NULL);
            f->event_vr[f->n_events] = (unsigned int)strtoul(strchr(a, ':') + 1, NULL, 10);
            f->event_value[f->n_events++] = strtod(eq + 1, NULL);
        } else if (eq && f->n_set < MAX_VARS) {
            f->set_vr[f->n_set] = (unsigned int)strtoul(a, NULL, 10);
            f->set_value[f->n_set++] = strtod(eq + 1, NULL);
        } else {
            usage_of(host, "bad argument");
        }
    }
}

/* the indicators that changed sign from z_prev to z (z_prev <= 0 < z or z <= 0 < z_prev),
 * written 0-based into crossed as " i j ..."; their number */
static inline size_t crossings(const double z_prev[], const double z[], size_t nz, char *crossed,
                               size_t size)
{
    size_t used = 0, n = 0;
    crossed[0] = '\0';
    for (size_t i = 0; i < nz; i++) {
        if ((z_prev[i] <= 0.0 && z[i] > 0.0) || (z_prev[i] > 0.0 && z[i] <= 0.0)) {
            used += (size_t)snprintf(crossed + used, size - used, " %zu", i);
            n++;
        }
    }
    return n;
}

/* a time event of f is due at t_next (an @T no later than half a step after it) */
static inline int time_event_due(const Spec *f, double t_next, double h)
{
    return f->next_event < f->n_events && f->event_time[f->next_event] <= t_next + 0.5 * h;
}

static inline void print_row(int index, int k, double t, const double values[], size_t n)
{
    printf("out %d %d %.17g", index, k, t);
    for (size_t i = 0; i < n; i++)
        printf(" %.17g", values[i]);
    printf("\n");
}

/* What a host does with FMU number j of its run (side_by_side) */
typedef struct {
    void (*start)(int j);        /* load, instantiate, initialize */
    int (*running)(int j);       /* it takes steps (it has not ended the simulation) */
    void (*step)(int j, int k, double t_next, double h);
    void (*print)(int j, int k, double t);
    void (*finish)(int j);       /* terminate if running, free, dlclose */
} Driver;

/* n FMUs started, then `steps` steps of h side by side, each printed, then finished */
static inline void side_by_side(const Driver *d, int n, int steps, double h)
{
    for (int j = 0; j < n; j++) {
        d->start(j);
        if (d->running(j))
            d->print(j, 0, 0.0);
    }
    for (int k = 1; k <= steps; k++) {
        for (int j = 0; j < n; j++) {
            if (!d->running(j))
                continue;
            d->step(j, k, k * h, h);
            if (d->running(j))
                d->print(j, k, k * h);
        }
    }
    for (int j = 0; j < n; j++)
        d->finish(j);
}

#endif

/* What the conformance drivers of both FMI versions share (conformance_host.c for FMI 2.0,
 * conformance3_host.c for FMI 3.0): reading a script of calls line by line into tokens, the
 * tokens' value references, values and state slots, and the output of a call.
 *
 * A script holds one call per line, tokens separated by blanks, '#' starting a comment.
 * Output, one line each: "= CALL STATUS" after each call, then "values V ..." (%.17g, exact
 * round trip) for a getter that returned OK or Warning.
 */
#ifndef CRUISEFMU_TEST_SCRIPT_H
#define CRUISEFMU_TEST_SCRIPT_H

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "host_lib.h"

#define MAX_VARS 128
#define SLOTS 8

typedef struct {
    char text[8192], *tok[MAX_VARS + 2];
    int line, ntok;
} Script;

static inline void bad_script(const char *host, int line, const char *what)
{
    fprintf(stderr, "%s: script line %d: %s\n", host, line, what);
    exit(2);
}

/* the next line of stdin that holds a call, split into tokens; 0 at the end */
static inline int next_call(Script *sc, const char *host)
{
    while (fgets(sc->text, sizeof sc->text, stdin)) {
        sc->line++;
        char *hash = strchr(sc->text, '#');
        if (hash)
            *hash = '\0';
        sc->ntok = 0;
        for (char *t = strtok(sc->text, " \t\r\n"); t; t = strtok(NULL, " \t\r\n")) {
            if (sc->ntok >= MAX_VARS + 2)
                bad_script(host, sc->line, "too many tokens");
            sc->tok[sc->ntok++] = t;
        }
        if (sc->ntok)
            return 1;
    }
    return 0;
}

/* the "VR=VALUE" tokens tok[0..n-1] into vr, value */
static inline size_t pairs(const char *host, char **tok, int n, unsigned int vr[], double value[],
                           int line)
{
    if (n > MAX_VARS)
        bad_script(host, line, "too many value references");
    for (int i = 0; i < n; i++) {
        char *eq = strchr(tok[i], '=');
        if (!eq)
            bad_script(host, line, "expected VR=VALUE");
        vr[i] = (unsigned int)strtoul(tok[i], NULL, 10);
        value[i] = strtod(eq + 1, NULL);
    }
    return (size_t)n;
}

static inline size_t refs(const char *host, char **tok, int n, unsigned int vr[], int line)
{
    if (n > MAX_VARS)
        bad_script(host, line, "too many value references");
    for (int i = 0; i < n; i++)
        vr[i] = (unsigned int)strtoul(tok[i], NULL, 10);
    return (size_t)n;
}

static inline int slot_of(const char *host, char **tok, int n, int line)
{
    int s = n > 0 ? atoi(tok[0]) : -1;
    if (s < 0 || s >= SLOTS)
        bad_script(host, line, "expected a state slot 0..7");
    return s;
}

static inline double number(const char *host, char **tok, int n, int i, int line)
{
    if (i >= n)
        bad_script(host, line, "a number is missing");
    return strtod(tok[i], NULL);
}

static inline void done(const char *call, int s)
{
    printf("= %s %d\n", call, s);
}

/* "values ..." of a getter that returned OK or Warning (status <= 1) */
static inline void print_values(int s, const double value[], size_t k)
{
    if (s > 1)
        return;
    printf("values");
    for (size_t i = 0; i < k; i++)
        printf(" %.17g", value[i]);
    printf("\n");
}

/* The FMU-state functions of one FMI version, which have the same C shapes in FMI 2.0 and
 * 3.0 (an instance and opaque pointers), looked up by name, and the slots a script names */
typedef struct {
    int (*get)(void *, void **);
    int (*set)(void *, void *);
    int (*release)(void *, void **);
    int (*size)(void *, void *, size_t *);
    int (*serialize)(void *, void *, void *, size_t);
    int (*deserialize)(void *, const void *, size_t, void **);
    const char *names[6]; /* the calls, in the order above */
} StateCalls;

typedef struct {
    void *states[SLOTS];
    char *bytes[SLOTS];
    size_t sizes[SLOTS];
} Slots;

/* getstate | setstate | freestate | serialize | deserialize S on instance c: 1 if cmd is one
 * of them (and done), else 0 */
static inline int state_command(const StateCalls *f, void *c, Slots *sl, const char *cmd,
                                char **arg, int nargs, int line, const char *host)
{
    static const char *const commands[] = {"getstate", "setstate", "freestate", "serialize",
                                           "deserialize"};
    int which = -1;
    for (int i = 0; i < 5 && which < 0; i++)
        if (!strcmp(cmd, commands[i]))
            which = i;
    if (which < 0)
        return 0;
    int s = slot_of(host, arg, nargs, line);
    if (which == 0) {
        done(f->names[0], f->get(c, &sl->states[s]));
    } else if (which == 1) {
        done(f->names[1], f->set(c, sl->states[s]));
    } else if (which == 2) {
        done(f->names[2], f->release(c, &sl->states[s]));
    } else if (which == 3) {
        int st = f->size(c, sl->states[s], &sl->sizes[s]);
        done(f->names[3], st);
        if (st == 0) {
            free(sl->bytes[s]);
            sl->bytes[s] = malloc(sl->sizes[s] ? sl->sizes[s] : 1);
            done(f->names[4], f->serialize(c, sl->states[s], sl->bytes[s], sl->sizes[s]));
        }
    } else {
        if (!sl->bytes[s])
            bad_script(host, line, "no serialized state in this slot");
        done(f->names[5], f->deserialize(c, sl->bytes[s], sl->sizes[s], &sl->states[s]));
    }
    return 1;
}

/* the six functions of `names` (get, set, free, size, serialize, deserialize) in lib */
static inline StateCalls state_calls_of(void *lib, const char *const names[6], const char *host)
{
    StateCalls f;
    f.get = (int (*)(void *, void **))host_symbol(lib, host, names[0]);
    f.set = (int (*)(void *, void *))host_symbol(lib, host, names[1]);
    f.release = (int (*)(void *, void **))host_symbol(lib, host, names[2]);
    f.size = (int (*)(void *, void *, size_t *))host_symbol(lib, host, names[3]);
    f.serialize = (int (*)(void *, void *, void *, size_t))host_symbol(lib, host, names[4]);
    f.deserialize = (int (*)(void *, const void *, size_t, void **))host_symbol(lib, host,
                                                                               names[5]);
    for (int i = 0; i < 6; i++)
        f.names[i] = names[i];
    return f;
}

/* every call of the script on stdin: "case NAME" printed, the FMU-state commands on
 * *instance, then the host's own (``command``: 1 if it knows cmd), else a bad script */
static inline void run_script(const char *host, void **instance, const StateCalls *states,
                              int (*command)(const char *cmd, char **arg, int nargs, int line))
{
    Slots slots = {{NULL}, {NULL}, {0}};
    Script sc = {.line = 0};
    while (next_call(&sc, host)) {
        const char *cmd = sc.tok[0];
        char **arg = sc.tok + 1;
        int nargs = sc.ntok - 1;
        if (!strcmp(cmd, "case"))
            printf("case %s\n", nargs ? arg[0] : "?");
        else if (!state_command(states, *instance, &slots, cmd, arg, nargs, sc.line, host)
                 && !command(cmd, arg, nargs, sc.line))
            bad_script(host, sc.line, "unknown command");
    }
    for (int s = 0; s < SLOTS; s++)
        free(slots.bytes[s]);
}

#endif

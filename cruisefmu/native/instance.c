/* cruisefmu runtime: an instance's life, for every FMI version (see runtime.h).
 *
 * An instance reads resources/ where the host unzipped the FMU (or beside the binary),
 * the record the build wrote there, starts or joins CPython (embed.c), imports the entry
 * module and makes the pythonfmu slave object, passing it the interface the host asked
 * for (fmu_type). Reset makes a fresh slave object; free is always allowed. A call on a
 * component this copy did not make, or has freed, is refused (live.c). The runtime
 * unpacks nothing.
 */
#define _GNU_SOURCE 1
#include "runtime.h"

#include <ctype.h>
#include <dlfcn.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static char *dup_text(const char *s)
{
    size_t n = strlen(s) + 1;
    char *d = malloc(n);
    if (d)
        memcpy(d, s, n);
    return d;
}

Instance *cf_live_instance(void *c)
{
    return cf_live(c) ? c : NULL;
}

/* ------------------------------------------------------------------ the slave object */
static void drop_slave(Instance *in)
{
    cf_decref(in->get_real);
    cf_decref(in->set_real);
    cf_decref(in->do_step);
    cf_decref(in->check_call);
    cf_decref(in->queue);
    cf_decref(in->slave);
    in->get_real = in->set_real = in->do_step = in->check_call = in->queue = in->slave = NULL;
}

/* A new slave object (instantiate, reset); with the GIL. 0, or -1 with err. */
static int new_slave(Instance *in, char *err, size_t errsize)
{
    PyObject *args = py.Tuple_New(0), *kwargs = py.Dict_New();
    PyObject *name = py.Unicode_FromString(in->name), *res = py.Unicode_FromString(in->resources);
    PyObject *vis = py.Bool_FromLong(in->visible), *type = py.Unicode_FromString(in->interface);
    PyObject *version = py.Unicode_FromString(in->version), *slave = NULL;
    if (args && kwargs && name && res && vis && type && version
        && !py.Dict_SetItemString(kwargs, "instance_name", name)
        && !py.Dict_SetItemString(kwargs, "resources", res)
        && !py.Dict_SetItemString(kwargs, "visible", vis)
        && !py.Dict_SetItemString(kwargs, "fmu_type", type)
        && !py.Dict_SetItemString(kwargs, "fmi_version", version))
        slave = py.Object_Call(in->cls, args, kwargs);
    cf_decref(args);
    cf_decref(kwargs);
    cf_decref(name);
    cf_decref(res);
    cf_decref(vis);
    cf_decref(type);
    cf_decref(version);
    if (!slave) {
        char what[1024];
        cf_take_exception(what, sizeof what);
        snprintf(err, errsize, "%s(...) failed: %s", in->rec.cls, what);
        return -1;
    }
    if (!strcmp(in->interface, "modelExchange") && !py.Object_HasAttrString(slave, "get_derivatives")) {
        snprintf(err, errsize, "the model %s offers Co-Simulation only (fmuType Model Exchange)",
                 in->rec.cls);
        cf_decref(slave);
        return -1;
    }
    drop_slave(in);
    in->slave = slave;
    PyObject *getter = py.Object_GetAttrString(slave, "_get_log_queue");
    in->queue = getter ? py.Object_CallObject(getter, NULL) : NULL;
    cf_decref(getter);
    in->get_real = py.Object_GetAttrString(slave, "get_real");
    in->set_real = py.Object_GetAttrString(slave, "set_real");
    in->do_step = py.Object_GetAttrString(slave, "do_step");
    if (!in->queue || !in->get_real || !in->set_real || !in->do_step) {
        char what[1024];
        cf_take_exception(what, sizeof what);
        snprintf(err, errsize, "%s is not a pythonfmu Fmi2Slave: %s", in->rec.cls, what);
        drop_slave(in);
        return -1;
    }
    if (py.Object_HasAttrString(slave, "check_call"))
        in->check_call = py.Object_GetAttrString(slave, "check_call");
    if (py.Err_Occurred())
        py.Err_Clear();
    in->wants_to_terminate = 0;
    in->last_successful_time = NAN;
    in->last_step_status = CF_OK;
    return 0;
}

/* Put `dir` on sys.path (first, or last) unless it is there: 1 if put, 0 if not, -1 on error. */
static int path_add(PyObject *path, const char *dir, int first, PyObject **entry)
{
    *entry = py.Unicode_FromString(dir);
    if (!*entry)
        return -1;
    int has = py.Sequence_Contains(path, *entry);
    if (has != 0)
        return has < 0 ? -1 : 0;
    int rc = first ? py.List_Insert(path, 0, *entry) : py.List_Append(path, *entry);
    return rc == 0 ? 1 : -1;
}

static void path_remove(PyObject *path, PyObject *entry)
{
    Py_ssize_t i = py.Sequence_Index(path, entry);
    if (i < 0 || py.Sequence_DelItem(path, i) != 0)
        py.Err_Clear();
}

/* The path as text for a message: "a:b:c" */
static void path_text(PyObject *path, char *where, size_t size)
{
    size_t n = 0;
    Py_ssize_t count = path ? py.Sequence_Size(path) : 0;
    where[0] = '\0';
    for (Py_ssize_t i = 0; i < count && n + 2 < size; i++) {
        PyObject *p = py.Sequence_GetItem(path, i);
        char s[PATH_MAX] = "?";
        PyObject *str = p ? py.Object_Str(p) : NULL;
        if (str)
            cf_utf8_of(str, s, sizeof s);
        n += (size_t)snprintf(where + n, size - n, "%s%s", i ? ":" : "", s);
        cf_decref(str);
        cf_decref(p);
    }
    if (py.Err_Occurred())
        py.Err_Clear();
}

/* Import the entry module, with resources/ first on sys.path (and, in an interpreter
 * of the build's version, the carried standard library last) only meanwhile: sys.path
 * stays as it was. The entry module itself removes what a failed import left (see
 * cruisefmu/fmu_build/entry_module.py). With the GIL; a new reference to the class, or NULL
 * with err. */
static PyObject *load_class(Instance *in, char *err, size_t errsize)
{
    PyObject *sys = py.Import_ImportModule("sys");
    PyObject *path = sys ? py.Object_GetAttrString(sys, "path") : NULL;
    PyObject *added[1 + CF_MAX_PATHS] = {NULL};
    int put[1 + CF_MAX_PATHS] = {0}, ok = path != NULL;
    int same = 0;
    if (ok) {
        char running[16];
        snprintf(running, sizeof running, "3.%d", py.minor);
        same = !strcmp(running, in->rec.version);
        put[0] = path_add(path, in->resources, 1, &added[0]);
        ok = put[0] >= 0;
    }
    for (int i = 0; ok && same && i < in->rec.n_stdlib; i++) {
        put[1 + i] = path_add(path, in->rec.stdlib[i], 0, &added[1 + i]);
        ok = put[1 + i] >= 0;
    }
    PyObject *module = ok ? py.Import_ImportModule(in->rec.module) : NULL;
    PyObject *cls = module ? py.Object_GetAttrString(module, in->rec.cls) : NULL;
    if (!cls) {
        char what[1024], where[2048];
        cf_take_exception(what, sizeof what);
        path_text(path, where, sizeof where);
        snprintf(err, errsize, "cannot load the model %s.%s: %s (module search path %s)",
                 in->rec.module, in->rec.cls, what, where);
    }
    for (int i = 0; i < 1 + CF_MAX_PATHS; i++) {
        if (put[i] > 0)
            path_remove(path, added[i]);
        cf_decref(added[i]);
    }
    cf_decref(module);
    cf_decref(path);
    cf_decref(sys);
    return cls;
}

/* "file:///a%20b/resources" (also file:/..., file://localhost/..., or a plain
 * absolute path) to "/a b/resources"; 0 or -1. */
static int resource_path(const char *uri, char *out, size_t size)
{
    if (!uri || !*uri)
        return -1;
    const char *p = uri;
    if (!strncmp(p, "file://localhost/", 17))
        p += 16;
    else if (!strncmp(p, "file:///", 8))
        p += 7;
    else if (!strncmp(p, "file:/", 6))
        p += 5;
    else if (*p != '/')
        return -1;
    size_t n = 0;
    for (; *p && n + 1 < size; p++) {
        unsigned hex;
        if (*p == '%' && isxdigit((unsigned char)p[1]) && isxdigit((unsigned char)p[2])
            && sscanf(p + 1, "%2x", &hex) == 1) {
            out[n++] = (char)hex;
            p += 2;
        } else {
            out[n++] = *p;
        }
    }
    while (n > 1 && out[n - 1] == '/')
        n--;
    out[n] = '\0';
    return 0;
}

/* resources/ next to binaries/linux64/ this library was loaded from; 0 or -1 */
static int resources_of_library(char *out, size_t size)
{
    Dl_info info;
    if (!dladdr((void *)resources_of_library, &info) || !info.dli_fname)
        return -1;
    char lib[PATH_MAX];
    if (!realpath(info.dli_fname, lib))
        return -1;
    for (int up = 0; up < 3; up++) {
        char *slash = strrchr(lib, '/');
        if (!slash)
            return -1;
        *slash = '\0';
    }
    snprintf(out, size, "%s/resources", lib);
    return 0;
}

static void free_memory(Instance *in)
{
    if (!in)
        return;
    for (size_t i = 0; i < in->n_categories; i++)
        free(in->categories[i]);
    free(in->categories);
    cf_free_record(&in->rec);
    free(in->name);
    free(in->resources);
    free(in->host);
    free(in);
}

/* ------------------------------------------------------------------ life cycle */
Instance *cf_instance_new(const char *name, const char *interface, const char *version,
                          const char *resource_uri, const char *guid, cf_logger log, void *host,
                          int visible, int logging_on, char *err, size_t errsize)
{
    char resources[PATH_MAX];
    if (resource_path(resource_uri, resources, sizeof resources) != 0 || !cf_is_dir(resources)) {
        char own[PATH_MAX];
        if (resources_of_library(own, sizeof own) != 0 || !cf_is_dir(own)) {
            snprintf(err, errsize, "no resources folder at fmuResourceLocation '%s' nor beside "
                     "the binary", resource_uri ? resource_uri : "(NULL)");
            free(host);
            return NULL;
        }
        cf_copy(resources, sizeof resources, own);
    }
    Instance *in = calloc(1, sizeof *in);
    if (!in || !(in->name = dup_text(name)) || !(in->resources = dup_text(resources))
        || cf_live_add(in) != 0) {
        snprintf(err, errsize, "out of memory");
        if (in)
            in->host = host;
        else
            free(host);
        free_memory(in);
        return NULL;
    }
    in->interface = interface;
    in->version = version;
    in->errors_always = !strcmp(version, "2.0");
    in->log = log;
    in->host = host;
    in->logging_on = logging_on != 0;
    in->visible = visible != 0;
    int ok = cf_read_record(resources, &in->rec, err, errsize) == 0;
    if (ok && in->rec.guid[0] && (!guid || strcmp(guid, in->rec.guid) != 0)) {
        snprintf(err, errsize, "%s %s does not match this FMU's %s", in->errors_always ? "GUID"
                 : "instantiationToken", guid ? guid : "(NULL)", in->rec.guid);
        ok = 0;
    }
    ok = ok && cf_ensure_python(&in->rec, err, errsize) == 0;
    if (ok) {
        PyGILState_STATE gil = py.GILState_Ensure();
        in->cls = load_class(in, err, errsize);
        ok = in->cls && new_slave(in, err, errsize) == 0;
        if (ok)
            cf_drain_log(in);
        else
            cf_decref(in->cls);
        py.GILState_Release(gil);
    }
    if (ok)
        return in;
    cf_live_remove(in);
    if (in->rec.needs[0] && strstr(err, "No module named")) {
        size_t n = strlen(err);
        snprintf(err + n, errsize - n, " (this FMU's model code imports %s, beyond the standard "
                 "library)", in->rec.needs);
    }
    free_memory(in);
    return NULL;
}

void cf_instance_free(Instance *in)
{
    if (!in || !cf_live_remove(in))
        return; /* freed already (FMI++ frees twice) or never made: nothing to do */
    if (cf_python_usable()) {
        PyGILState_STATE gil = py.GILState_Ensure();
        cf_drain_log(in);
        drop_slave(in);
        cf_decref(in->cls);
        cf_decref(in->strings);
        py.GILState_Release(gil);
    } /* else Python is gone or going: its objects go with it */
    free_memory(in);
}

cf_status cf_instance_reset(Instance *in, const char *call_name)
{
    PyGILState_STATE gil;
    if (cf_enter(in, &gil) != 0)
        return CF_ERROR;
    char err[2048];
    cf_status s = CF_OK;
    if (new_slave(in, err, sizeof err) != 0) {
        cf_log(in, CF_ERROR, "logStatusError", "%s: %s: %s", in->name, call_name, err);
        s = CF_ERROR;
    }
    return cf_leave(in, gil, s);
}

/* a malloc'd copy of the n texts, or NULL (n 0 or out of memory: *ok says which) */
static char **copy_texts(size_t n, const char *const texts[], int *ok)
{
    char **copy = n ? calloc(n, sizeof *copy) : NULL;
    *ok = !n || copy;
    for (size_t i = 0; copy && i < n; i++) {
        if (!(copy[i] = dup_text(texts[i] ? texts[i] : ""))) {
            while (i--)
                free(copy[i]);
            free(copy);
            *ok = 0;
            return NULL;
        }
    }
    return copy;
}

static void set_categories(Instance *in, char **list, size_t n, int excluded)
{
    for (size_t i = 0; i < in->n_categories; i++)
        free(in->categories[i]);
    free(in->categories);
    in->categories = list;
    in->n_categories = n;
    in->excluded = excluded;
}

static int listed(char *const list[], size_t n, const char *name)
{
    for (size_t i = 0; i < n; i++)
        if (!strcmp(list[i], name))
            return 1;
    return 0;
}

cf_status cf_switch_logging(Instance *in, int on, size_t n, const char *const categories[])
{
    if (n == 0) { /* every category */
        set_categories(in, NULL, 0, 0);
        in->logging_on = on != 0;
        return CF_OK;
    }
    if (!in->logging_on && !on)
        return CF_OK;
    /* the new list: (on, only L) -> L + given; (off, only L) -> L - given; (on, all but L)
     * -> L - given; (off, all but L) -> L + given; logging off is "only none" */
    int only = in->logging_on ? !in->excluded && in->n_categories > 0 : 1;
    int excluded = !only, add = only ? on : !on;
    size_t have = in->logging_on ? in->n_categories : 0, k = 0;
    char **list = calloc(have + n + 1, sizeof *list);
    if (!list)
        return CF_ERROR;
    for (size_t i = 0; i < have; i++) /* the kept ones, moved */
        if (add || !listed((char *const *)categories, n, in->categories[i]))
            list[k++] = in->categories[i];
    for (size_t i = 0; add && i < n; i++) {
        const char *name = categories[i] ? categories[i] : "";
        if (!listed(list, k, name) && !(list[k++] = dup_text(name))) {
            free(list);
            return CF_ERROR; /* (the moved ones are still the instance's) */
        }
    }
    for (size_t i = 0; i < have; i++) /* the dropped ones */
        if (!listed(list, k, in->categories[i]))
            free(in->categories[i]);
    free(in->categories);
    in->categories = NULL;
    in->n_categories = 0;
    set_categories(in, list, k, excluded);
    in->logging_on = excluded || k > 0; /* only none: off */
    if (!k)
        set_categories(in, NULL, 0, 0);
    return CF_OK;
}

cf_status cf_set_logging(Instance *in, int logging_on, size_t n, const char *const categories[])
{
    int ok;
    char **copy = copy_texts(n, categories, &ok);
    if (!ok)
        return CF_ERROR;
    set_categories(in, copy, n, 0);
    in->logging_on = logging_on != 0;
    return CF_OK;
}

/* cruisefmu's FMI 2.0 Co-Simulation runtime: runs a pythonfmu slave class
 * (components/slaves) in CPython, with no setup by the host.
 *
 * Compiled by `cruisefmu build` (cruisefmu/build.py) against the headers of
 * the interpreter that builds the FMU; the same binary serves all four FMUs.
 * What it needs at run time is read from resources/cruisefmu_python.txt,
 * written by the build:
 *
 *   version 3.11                 the interpreter's major.minor
 *   libpython /.../libpython3.11.so.1.0
 *   home /...                    sys.base_prefix (PYTHONHOME)
 *   stdlib /.../lib/python3.11   one line per directory of the standard library
 *   site /.../site-packages      one line per directory holding numpy, scipy ...
 *   module engine_simple_<hash>  the entry module in resources/
 *   class EngineSimple           the slave class in it
 *   guid {...}                   the GUID of modelDescription.xml
 *
 * Python: every C-API function is looked up with dlsym (the library links
 * only libc), so one binary works in both kinds of host:
 *  - a process where Python already runs (fmpy, a Python master, an
 *    application embedding Python, statically linked or not): its
 *    interpreter is used as it is, through PyGILState_Ensure/Release; no
 *    second libpython is ever loaded;
 *  - any other process: the recorded libpython is loaded with RTLD_GLOBAL (so
 *    extension modules such as numpy find the C-API) and the interpreter is
 *    started with PyConfig: the recorded home and module search path, no
 *    signal handlers, no site import, no environment variables except the
 *    overrides below.
 * An interpreter started here is never finalized: the FMU library may be
 * unloaded while Python objects of extension modules (numpy, scipy) are still
 * needed by their own C/C++ destructors, and finalizing from a library
 * destructor runs after those (the cause of the aborts at exit with
 * pythonfmu's binary). The process exit releases it all.
 *
 * Overrides, read once when the interpreter is started by this runtime:
 * CRUISEFMU_LIBPYTHON (the libpython to load), PYTHONHOME (replaces home and
 * the stdlib directories: HOME/lib/pythonX.Y and .../lib-dynload), PYTHONPATH
 * (replaces the site directories). A libpython already loaded into the
 * process (e.g. LD_PRELOAD) is used instead of the recorded one.
 *
 * No call raises into the host: a Python exception becomes fmi2Error and a
 * one-line message through the logger; fmi2Instantiate returns NULL with one
 * logged message (fmi2Fatal, category logStatusFatal) naming what is missing.
 */
#define PY_SSIZE_T_CLEAN
#define _GNU_SOURCE
#include <Python.h>

#include <ctype.h>
#include <dlfcn.h>
#include <errno.h>
#include <limits.h>
#include <link.h>
#include <math.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

/* ------------------------------------------------------------------ FMI 2.0 types */
typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char *fmi2String;
typedef char fmi2Byte;

typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum { fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated } fmi2StatusKind;

typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String,
                                   fmi2String, ...);
typedef struct {
    fmi2CallbackLogger logger;
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

#define EXPORT __attribute__((visibility("default")))

/* ------------------------------------------------------------------ Python C-API by dlsym */
/* Each used function as a pointer py_NAME of exactly the type Python.h declares. */
#define PY_API(X)                                                                              \
    X(Py_IsInitialized) X(Py_GetVersion) X(PyGILState_Ensure) X(PyGILState_Release)            \
    X(PyEval_SaveThread) X(PyPreConfig_InitIsolatedConfig) X(Py_PreInitialize)                 \
    X(PyConfig_InitIsolatedConfig) X(PyConfig_SetBytesString) X(PyConfig_Clear)                \
    X(PyWideStringList_Append) X(Py_InitializeFromConfig) X(PyStatus_Exception)                \
    X(Py_DecodeLocale) X(PyMem_RawFree) X(Py_IncRef) X(Py_DecRef) X(PyImport_ImportModule)     \
    X(PyObject_GetAttrString) X(PyObject_Call) X(PyObject_CallNoArgs)                          \
    X(PyObject_CallFunctionObjArgs) X(PyObject_Vectorcall) X(PyObject_IsTrue) X(PyObject_Str) X(PySequence_Contains)  \
    X(PySequence_Index) X(PySequence_DelItem) X(PySequence_Size) X(PySequence_GetItem)         \
    X(PyList_New) X(PyList_Size) X(PyList_GetItem) X(PyList_SetItem) X(PyList_Insert)          \
    X(PyList_SetSlice) X(PyTuple_New) X(PyDict_New) X(PyDict_SetItemString)                    \
    X(PyUnicode_FromString) X(PyUnicode_AsUTF8AndSize) X(PyLong_FromUnsignedLong)              \
    X(PyLong_FromLong) X(PyLong_AsLong) X(PyFloat_FromDouble) X(PyFloat_AsDouble)              \
    X(PyBool_FromLong) X(PyBytes_FromStringAndSize) X(PyBytes_AsStringAndSize)                 \
    X(PyErr_Occurred) X(PyErr_Fetch) X(PyErr_NormalizeException) X(PyErr_Clear)

#define PY_DECLARE(name) static __typeof__(&name) py_##name;
PY_API(PY_DECLARE)
static PyObject *py_None;
static int (*py_Py_IsFinalizing)(void); /* _Py_IsFinalizing, optional */

static pthread_mutex_t init_lock = PTHREAD_MUTEX_INITIALIZER;
static int py_ready;               /* C-API resolved, interpreter running */
static char py_broken[1024];       /* start-up failed after the interpreter was touched: final */

/* ------------------------------------------------------------------ small helpers */
static void copy_text(char *dst, size_t size, const char *src)
{
    snprintf(dst, size, "%s", src ? src : "");
}

static char *dup_text(const char *s)
{
    size_t n = strlen(s) + 1;
    char *d = malloc(n);
    if (d)
        memcpy(d, s, n);
    return d;
}

static int is_file(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0 && S_ISREG(st.st_mode);
}

static int is_dir(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0 && S_ISDIR(st.st_mode);
}

/* The message for the host's logger, a printf format: every % doubled, newlines to spaces. */
static void as_format(char *dst, size_t size, const char *msg)
{
    size_t n = 0;
    for (const char *p = msg; *p && n + 3 < size; p++) {
        if (*p == '%') {
            dst[n++] = '%';
            dst[n++] = '%';
        } else {
            dst[n++] = (*p == '\n' || *p == '\r') ? ' ' : *p;
        }
    }
    while (n > 0 && dst[n - 1] == ' ')
        n--;
    dst[n] = '\0';
}

static void log_to(const fmi2CallbackFunctions *cb, const char *instance, fmi2Status status,
                   const char *category, const char *fmt, ...)
{
    char text[2048], safe[4200];
    va_list args;
    if (!cb || !cb->logger)
        return;
    va_start(args, fmt);
    vsnprintf(text, sizeof text, fmt, args);
    va_end(args);
    as_format(safe, sizeof safe, text);
    cb->logger(cb->componentEnvironment, instance ? instance : "", status, category, safe);
}

/* ------------------------------------------------------------------ recorded configuration */
#define MAX_PATHS 16

typedef struct {
    char file[PATH_MAX + 64];
    char version[16], libpython[PATH_MAX], home[PATH_MAX], module[256], cls[256], guid[128];
    char stdlib[MAX_PATHS][PATH_MAX], site[MAX_PATHS][PATH_MAX];
    int n_stdlib, n_site;
} Recorded;

/* 0, or -1 with err set */
static int read_recorded(const char *resources, Recorded *r, char *err, size_t errsize)
{
    memset(r, 0, sizeof *r);
    snprintf(r->file, sizeof r->file, "%s/cruisefmu_python.txt", resources);
    FILE *f = fopen(r->file, "r");
    if (!f) {
        snprintf(err, errsize, "cannot read %s: %s", r->file, strerror(errno));
        return -1;
    }
    char line[PATH_MAX + 64];
    while (fgets(line, sizeof line, f)) {
        line[strcspn(line, "\r\n")] = '\0';
        if (!line[0] || line[0] == '#')
            continue;
        char *value = strchr(line, ' ');
        if (!value)
            continue;
        *value++ = '\0';
        if (!strcmp(line, "version"))
            copy_text(r->version, sizeof r->version, value);
        else if (!strcmp(line, "libpython"))
            copy_text(r->libpython, sizeof r->libpython, value);
        else if (!strcmp(line, "home"))
            copy_text(r->home, sizeof r->home, value);
        else if (!strcmp(line, "module"))
            copy_text(r->module, sizeof r->module, value);
        else if (!strcmp(line, "class"))
            copy_text(r->cls, sizeof r->cls, value);
        else if (!strcmp(line, "guid"))
            copy_text(r->guid, sizeof r->guid, value);
        else if (!strcmp(line, "stdlib") && r->n_stdlib < MAX_PATHS)
            copy_text(r->stdlib[r->n_stdlib++], PATH_MAX, value);
        else if (!strcmp(line, "site") && r->n_site < MAX_PATHS)
            copy_text(r->site[r->n_site++], PATH_MAX, value);
    }
    fclose(f);
    const char *missing = !r->version[0] ? "version" : !r->libpython[0] ? "libpython"
                        : !r->home[0] ? "home" : !r->module[0] ? "module" : !r->cls[0] ? "class" : NULL;
    if (missing) {
        snprintf(err, errsize, "%s has no '%s' line", r->file, missing);
        return -1;
    }
    return 0;
}

/* The environment's overrides (see the top of this file). */
static void apply_overrides(Recorded *r)
{
    const char *lib = getenv("CRUISEFMU_LIBPYTHON"), *home = getenv("PYTHONHOME"),
               *path = getenv("PYTHONPATH");
    if (lib && *lib)
        copy_text(r->libpython, sizeof r->libpython, lib);
    if (home && *home) {
        copy_text(r->home, sizeof r->home, home);
        snprintf(r->stdlib[0], PATH_MAX, "%s/lib/python%s", home, r->version);
        snprintf(r->stdlib[1], PATH_MAX, "%s/lib/python%s/lib-dynload", home, r->version);
        r->n_stdlib = 2;
    }
    if (path && *path) {
        r->n_site = 0;
        const char *p = path;
        while (*p && r->n_site < MAX_PATHS) {
            size_t n = strcspn(p, ":");
            if (n > 0 && n < PATH_MAX) {
                memcpy(r->site[r->n_site], p, n);
                r->site[r->n_site++][n] = '\0';
            }
            p += n + (p[n] == ':');
        }
    }
}

/* ------------------------------------------------------------------ starting Python */
static int resolve_api(void *handle, char *err, size_t errsize)
{
#define PY_RESOLVE(name)                                                                       \
    py_##name = (__typeof__(&name))dlsym(handle, #name);                                       \
    if (!py_##name) {                                                                          \
        snprintf(err, errsize, "the loaded Python has no C-API function " #name);               \
        return -1;                                                                             \
    }
    PY_API(PY_RESOLVE)
#undef PY_RESOLVE
    py_None = (PyObject *)dlsym(handle, "_Py_NoneStruct");
    if (!py_None) {
        snprintf(err, errsize, "the loaded Python has no _Py_NoneStruct");
        return -1;
    }
    *(void **)&py_Py_IsFinalizing = dlsym(handle, "_Py_IsFinalizing");
    return 0;
}

static int find_loaded_libpython(struct dl_phdr_info *info, size_t size, void *data)
{
    (void)size;
    const char *name = info->dlpi_name, *base = name ? strrchr(name, '/') : NULL;
    base = base ? base + 1 : name;
    if (base && !strncmp(base, "libpython3", 10)) {
        copy_text(data, PATH_MAX, name);
        return 1;
    }
    return 0;
}

static int version_matches(const char *recorded)
{
    const char *v = py_Py_GetVersion();
    size_t n = strlen(recorded);
    return !strncmp(v, recorded, n) && (v[n] == '.' || v[n] == ' ' || v[n] == '+');
}

static int start_interpreter(const Recorded *r, char *err, size_t errsize)
{
    PyStatus st;
    PyPreConfig pre;
    py_PyPreConfig_InitIsolatedConfig(&pre);
    pre.utf8_mode = 1; /* paths are UTF-8 whatever the host's locale */
    st = py_Py_PreInitialize(&pre);
    if (py_PyStatus_Exception(st)) {
        snprintf(err, errsize, "Python pre-initialization failed: %s", st.err_msg ? st.err_msg : "?");
        return -1;
    }
    PyConfig config;
    py_PyConfig_InitIsolatedConfig(&config);
    config.install_signal_handlers = 0; /* SIGINT etc. stay the host's */
    config.site_import = 0;             /* exactly the recorded search path */
    config.user_site_directory = 0;
    config.module_search_paths_set = 1;
    st = py_PyConfig_SetBytesString(&config, &config.home, r->home);
    for (int i = 0; !py_PyStatus_Exception(st) && i < r->n_stdlib + r->n_site; i++) {
        const char *p = i < r->n_stdlib ? r->stdlib[i] : r->site[i - r->n_stdlib];
        wchar_t *w = py_Py_DecodeLocale(p, NULL);
        if (!w) {
            snprintf(err, errsize, "cannot decode the path %s", p);
            py_PyConfig_Clear(&config);
            return -1;
        }
        st = py_PyWideStringList_Append(&config.module_search_paths, w);
        py_PyMem_RawFree(w);
    }
    if (!py_PyStatus_Exception(st))
        st = py_Py_InitializeFromConfig(&config);
    py_PyConfig_Clear(&config);
    if (py_PyStatus_Exception(st)) {
        snprintf(err, errsize, "Python initialization failed (home %s): %s%s%s", r->home,
                 st.func ? st.func : "", st.func ? ": " : "", st.err_msg ? st.err_msg : "?");
        return -1;
    }
    py_PyEval_SaveThread(); /* release the GIL; every call takes it with PyGILState_Ensure */
    return 0;
}

/* Make the C-API usable: 0, or -1 with err set. */
static int ensure_python(Recorded *r, char *err, size_t errsize)
{
    int rc = 0;
    pthread_mutex_lock(&init_lock);
    if (py_ready)
        goto done;
    if (py_broken[0]) {
        copy_text(err, errsize, py_broken);
        rc = -1;
        goto done;
    }
    void *handle = NULL;
    char loaded[PATH_MAX] = "";
    if (dlsym(RTLD_DEFAULT, "Py_IsInitialized")) {
        handle = RTLD_DEFAULT; /* the process already has Python (executable or global library) */
    } else if (dl_iterate_phdr(find_loaded_libpython, loaded)) {
        /* a libpython loaded with RTLD_LOCAL: use that copy, never a second one */
        handle = dlopen(loaded, RTLD_NOW | RTLD_GLOBAL | RTLD_NOLOAD);
        if (!handle) {
            snprintf(err, errsize, "cannot use the libpython already loaded (%s): %s", loaded, dlerror());
            rc = -1;
            goto done;
        }
    } else {
        apply_overrides(r);
        if (!is_file(r->libpython)) {
            snprintf(err, errsize, "libpython %s does not exist (the Python this FMU was built with, "
                     "recorded in %s; override: CRUISEFMU_LIBPYTHON)", r->libpython, r->file);
            rc = -1;
            goto done;
        }
        handle = dlopen(r->libpython, RTLD_NOW | RTLD_GLOBAL);
        if (!handle) {
            snprintf(err, errsize, "cannot load libpython %s (recorded in %s): %s", r->libpython,
                     r->file, dlerror());
            rc = -1;
            goto done;
        }
    }
    if (resolve_api(handle, err, errsize) != 0) {
        rc = -1;
        goto done;
    }
    if (!version_matches(r->version)) {
        snprintf(err, errsize, "the process runs Python %.20s but this FMU needs Python %s "
                 "(recorded in %s)", py_Py_GetVersion(), r->version, r->file);
        rc = -1;
        goto done;
    }
    if (!py_Py_IsInitialized()) {
        if (handle == RTLD_DEFAULT || loaded[0])
            apply_overrides(r); /* a preloaded libpython: the overrides still apply */
        const char *gone = NULL;
        char os_py[PATH_MAX + 16] = "";
        if (!is_dir(r->home))
            gone = r->home;
        for (int i = 0; !gone && i < r->n_stdlib; i++)
            if (!is_dir(r->stdlib[i]))
                gone = r->stdlib[i];
        for (int i = 0; !gone && i < r->n_site; i++)
            if (!is_dir(r->site[i]))
                gone = r->site[i];
        if (!gone && r->n_stdlib > 0) {
            snprintf(os_py, sizeof os_py, "%s/os.py", r->stdlib[0]);
            if (!is_file(os_py))
                gone = os_py;
        }
        if (gone) {
            snprintf(err, errsize, "%s does not exist (the Python this FMU was built with, recorded "
                     "in %s; override: PYTHONHOME, PYTHONPATH)", gone, r->file);
            rc = -1;
            goto done;
        }
        if (start_interpreter(r, err, errsize) != 0) {
            copy_text(py_broken, sizeof py_broken, err);
            rc = -1;
            goto done;
        }
    }
    py_ready = 1;
done:
    pthread_mutex_unlock(&init_lock);
    return rc;
}

/* ------------------------------------------------------------------ instances */
typedef struct {
    char *name, *resources;
    fmi2CallbackFunctions cb;
    int logging_on, visible;
    char **categories;
    size_t n_categories;
    Recorded rec;
    PyObject *cls, *slave, *queue, *get_real, *set_real, *do_step;
    PyObject *strings; /* bytes behind the pointers fmi2GetString returned */
    fmi2Real last_successful_time;
    fmi2Status last_step_status;
    int wants_to_terminate;
} Instance;

#define STATE_MAGIC 0x43465354u
typedef struct {
    uint32_t magic;
    PyObject *value, *bytes; /* the slave's state; its serialization, once asked for */
} State;

static const char *category_of(fmi2Status s)
{
    static const char *names[] = {"logStatusOK", "logStatusWarning", "logStatusDiscard",
                                  "logStatusError", "logStatusFatal", "logStatusPending"};
    return (unsigned)s < 6 ? names[s] : "logAll";
}

static int category_on(const Instance *in, fmi2Status status, const char *category)
{
    if (status >= fmi2Error)
        return 1; /* errors are always reported */
    if (!in->logging_on)
        return 0;
    if (in->n_categories == 0)
        return 1;
    for (size_t i = 0; i < in->n_categories; i++)
        if (!strcmp(in->categories[i], "logAll") || (category && !strcmp(in->categories[i], category)))
            return 1;
    return 0;
}

static void log_msg(const Instance *in, fmi2Status status, const char *category, const char *fmt, ...)
{
    char text[2048];
    va_list args;
    if (!category_on(in, status, category))
        return;
    va_start(args, fmt);
    vsnprintf(text, sizeof text, fmt, args);
    va_end(args);
    log_to(&in->cb, in->name, status, category, "%s", text);
}

static void decref(PyObject *o)
{
    if (o)
        py_Py_DecRef(o);
}

/* "Type: message" of the pending exception, cleared; with the GIL. */
static void take_exception(char *dst, size_t size)
{
    PyObject *type = NULL, *value = NULL, *tb = NULL;
    py_PyErr_Fetch(&type, &value, &tb);
    if (!type) {
        copy_text(dst, size, "unknown error");
        return;
    }
    py_PyErr_NormalizeException(&type, &value, &tb);
    const char *tname = "Exception", *text = "";
    PyObject *name = py_PyObject_GetAttrString(type, "__name__");
    PyObject *str = value ? py_PyObject_Str(value) : NULL;
    if (name)
        tname = py_PyUnicode_AsUTF8AndSize(name, NULL);
    if (str)
        text = py_PyUnicode_AsUTF8AndSize(str, NULL);
    py_PyErr_Clear();
    snprintf(dst, size, "%s%s%s", tname ? tname : "Exception", text && *text ? ": " : "",
             text ? text : "");
    decref(name);
    decref(str);
    decref(type);
    decref(value);
    decref(tb);
}

/* The slave's queued log messages to the host; with the GIL. */
static void drain_log(Instance *in)
{
    if (!in->queue)
        return;
    Py_ssize_t n = py_PyList_Size(in->queue);
    if (n <= 0) {
        if (n < 0)
            py_PyErr_Clear();
        return;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *item = py_PyList_GetItem(in->queue, i); /* borrowed */
        PyObject *status = item ? py_PyObject_GetAttrString(item, "status") : NULL;
        PyObject *category = item ? py_PyObject_GetAttrString(item, "category") : NULL;
        PyObject *msg = item ? py_PyObject_GetAttrString(item, "msg") : NULL;
        long s = status ? py_PyLong_AsLong(status) : (long)fmi2OK;
        const char *c = category && category != py_None ? py_PyUnicode_AsUTF8AndSize(category, NULL) : NULL;
        PyObject *text = msg ? py_PyObject_Str(msg) : NULL;
        const char *m = text ? py_PyUnicode_AsUTF8AndSize(text, NULL) : NULL;
        if (py_PyErr_Occurred())
            py_PyErr_Clear();
        fmi2Status st = (s >= 0 && s <= fmi2Pending) ? (fmi2Status)s : fmi2OK;
        log_msg(in, st, c ? c : category_of(st), "%s", m ? m : "(message not readable)");
        decref(status);
        decref(category);
        decref(msg);
        decref(text);
    }
    if (py_PyList_SetSlice(in->queue, 0, n, NULL) != 0)
        py_PyErr_Clear();
}

/* After a failed Python call: log the exception as one line, return fmi2Error. */
static fmi2Status failed(Instance *in, const char *call)
{
    char what[1536];
    take_exception(what, sizeof what);
    drain_log(in);
    log_msg(in, fmi2Error, "logStatusError", "%s: %s: %s", in->name, call, what);
    return fmi2Error;
}

/* C array -> Python object i */
typedef PyObject *(*ToPython)(const void *values, size_t i);

static PyObject *from_vr(const void *v, size_t i)
{
    return py_PyLong_FromUnsignedLong(((const fmi2ValueReference *)v)[i]);
}
static PyObject *from_real(const void *v, size_t i)
{
    return py_PyFloat_FromDouble(((const fmi2Real *)v)[i]);
}
static PyObject *from_integer(const void *v, size_t i)
{
    return py_PyLong_FromLong(((const fmi2Integer *)v)[i]);
}
static PyObject *from_boolean(const void *v, size_t i)
{
    return py_PyBool_FromLong(((const fmi2Boolean *)v)[i] != 0);
}
static PyObject *from_string(const void *v, size_t i)
{
    fmi2String text = ((const fmi2String *)v)[i];
    return py_PyUnicode_FromString(text ? text : "");
}

/* a new list of the n values, or NULL with a Python exception */
static PyObject *value_list(const void *values, size_t n, ToPython convert)
{
    PyObject *list = py_PyList_New((Py_ssize_t)n);
    for (size_t i = 0; list && i < n; i++) {
        PyObject *x = convert(values, i);
        if (!x || py_PyList_SetItem(list, (Py_ssize_t)i, x) != 0) {
            decref(list);
            return NULL;
        }
    }
    return list;
}

/* item i of a list or other sequence returned by the slave: a new reference */
static PyObject *item_of(PyObject *seq, Py_ssize_t i)
{
    return py_PySequence_GetItem(seq, i);
}

static void drop_slave(Instance *in)
{
    decref(in->get_real);
    decref(in->set_real);
    decref(in->do_step);
    decref(in->queue);
    decref(in->slave);
    in->get_real = in->set_real = in->do_step = in->queue = in->slave = NULL;
}

/* A new slave object (instantiate, reset); with the GIL. 0 or -1 with err. */
static int new_slave(Instance *in, char *err, size_t errsize)
{
    PyObject *args = py_PyTuple_New(0), *kwargs = py_PyDict_New();
    PyObject *name = py_PyUnicode_FromString(in->name), *res = py_PyUnicode_FromString(in->resources);
    PyObject *vis = py_PyBool_FromLong(in->visible);
    PyObject *slave = NULL;
    if (args && kwargs && name && res && vis && !py_PyDict_SetItemString(kwargs, "instance_name", name)
        && !py_PyDict_SetItemString(kwargs, "resources", res)
        && !py_PyDict_SetItemString(kwargs, "visible", vis))
        slave = py_PyObject_Call(in->cls, args, kwargs);
    decref(args);
    decref(kwargs);
    decref(name);
    decref(res);
    decref(vis);
    if (!slave) {
        char what[1024];
        take_exception(what, sizeof what);
        snprintf(err, errsize, "%s(...) failed: %s", in->rec.cls, what);
        return -1;
    }
    drop_slave(in);
    in->slave = slave;
    PyObject *getter = py_PyObject_GetAttrString(slave, "_get_log_queue");
    in->queue = getter ? py_PyObject_CallNoArgs(getter) : NULL;
    decref(getter);
    in->get_real = py_PyObject_GetAttrString(slave, "get_real");
    in->set_real = py_PyObject_GetAttrString(slave, "set_real");
    in->do_step = py_PyObject_GetAttrString(slave, "do_step");
    if (!in->queue || !in->get_real || !in->set_real || !in->do_step) {
        char what[1024];
        take_exception(what, sizeof what);
        snprintf(err, errsize, "%s is not a pythonfmu Fmi2Slave: %s", in->rec.cls, what);
        drop_slave(in);
        return -1;
    }
    in->wants_to_terminate = 0;
    in->last_successful_time = NAN;
    in->last_step_status = fmi2OK;
    return 0;
}

/* Import the entry module with resources/ on sys.path only meanwhile (sys.path
 * stays as it was); with the GIL. A new reference to the class, or NULL. */
static PyObject *load_class(Instance *in, char *err, size_t errsize)
{
    PyObject *sys = py_PyImport_ImportModule("sys");
    PyObject *path = sys ? py_PyObject_GetAttrString(sys, "path") : NULL;
    PyObject *entry = py_PyUnicode_FromString(in->resources);
    PyObject *module = NULL, *cls = NULL;
    int inserted = 0;
    if (path && entry) {
        int has = py_PySequence_Contains(path, entry);
        if (has == 0 && py_PyList_Insert(path, 0, entry) == 0)
            inserted = 1;
        if (has >= 0)
            module = py_PyImport_ImportModule(in->rec.module);
    }
    if (module)
        cls = py_PyObject_GetAttrString(module, in->rec.cls);
    if (!cls) {
        char what[1024], where[1024] = "";
        take_exception(what, sizeof what);
        size_t n = 0;
        Py_ssize_t count = path ? py_PySequence_Size(path) : 0;
        for (Py_ssize_t i = 0; i < count && n + 2 < sizeof where; i++) {
            PyObject *p = py_PySequence_GetItem(path, i);
            const char *s = p ? py_PyUnicode_AsUTF8AndSize(p, NULL) : NULL;
            n += (size_t)snprintf(where + n, sizeof where - n, "%s%s", i ? ":" : "", s ? s : "?");
            decref(p);
        }
        if (py_PyErr_Occurred())
            py_PyErr_Clear();
        if (n >= sizeof where)
            n = sizeof where - 1;
        snprintf(err, errsize, "cannot load the model %s.%s: %s (module search path %s)",
                 in->rec.module, in->rec.cls, what, where);
    }
    if (inserted) {
        Py_ssize_t i = py_PySequence_Index(path, entry);
        if (i < 0 || py_PySequence_DelItem(path, i) != 0)
            py_PyErr_Clear();
    }
    decref(module);
    decref(entry);
    decref(path);
    decref(sys);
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
        if (*p == '%' && sscanf(p + 1, "%2x", &hex) == 1 && isxdigit((unsigned char)p[1])
            && isxdigit((unsigned char)p[2])) {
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

static void free_instance(Instance *in)
{
    if (!in)
        return;
    for (size_t i = 0; i < in->n_categories; i++)
        free(in->categories[i]);
    free(in->categories);
    free(in->name);
    free(in->resources);
    free(in);
}

#define ENTER(in)                                                                              \
    if (!(in))                                                                                 \
        return fmi2Error;                                                                      \
    if (!(in)->slave) {                                                                        \
        log_msg((in), fmi2Error, "logStatusError", "%s: the instance has no model (a reset "    \
                "failed)", (in)->name);                                                        \
        return fmi2Error;                                                                      \
    }                                                                                          \
    PyGILState_STATE gil_ = py_PyGILState_Ensure()
#define LEAVE(in, status)                                                                      \
    do {                                                                                       \
        drain_log(in);                                                                         \
        py_PyGILState_Release(gil_);                                                           \
        return (status);                                                                       \
    } while (0)

static fmi2Status null_argument(Instance *in, const char *call, const char *what)
{
    log_msg(in, fmi2Error, "logStatusError", "%s: %s: %s is NULL", in->name, call, what);
    return fmi2Error;
}

/* ------------------------------------------------------------------ FMI: common functions */
EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                     fmi2String fmuResourceLocation,
                                     const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                                     fmi2Boolean loggingOn)
{
    const char *name = instanceName ? instanceName : "";
    char resources[PATH_MAX], err[2048] = "";
    if (!functions) {
        return NULL; /* nowhere to report to */
    }
    if (fmuType != fmi2CoSimulation) {
        log_to(functions, name, fmi2Fatal, "logStatusFatal",
               "%s: fmi2Instantiate: this FMU supports Co-Simulation only (fmuType %d)", name,
               (int)fmuType);
        return NULL;
    }
    if (resource_path(fmuResourceLocation, resources, sizeof resources) != 0
        || !is_dir(resources)) {
        char own[PATH_MAX];
        if (resources_of_library(own, sizeof own) != 0 || !is_dir(own)) {
            log_to(functions, name, fmi2Fatal, "logStatusFatal",
                   "%s: fmi2Instantiate: no resources folder at fmuResourceLocation '%s' nor beside "
                   "the binary", name, fmuResourceLocation ? fmuResourceLocation : "(NULL)");
            return NULL;
        }
        copy_text(resources, sizeof resources, own);
    }
    Instance *in = calloc(1, sizeof *in);
    if (!in || !(in->name = dup_text(name)) || !(in->resources = dup_text(resources))) {
        log_to(functions, name, fmi2Fatal, "logStatusFatal", "%s: fmi2Instantiate: out of memory", name);
        free_instance(in);
        return NULL;
    }
    in->cb = *functions;
    in->logging_on = loggingOn != 0;
    in->visible = visible != 0;
    if (read_recorded(resources, &in->rec, err, sizeof err) != 0)
        goto fail;
    if (in->rec.guid[0] && (!fmuGUID || strcmp(fmuGUID, in->rec.guid) != 0)) {
        snprintf(err, sizeof err, "GUID %s does not match this FMU's %s", fmuGUID ? fmuGUID : "(NULL)",
                 in->rec.guid);
        goto fail;
    }
    if (ensure_python(&in->rec, err, sizeof err) != 0)
        goto fail;
    PyGILState_STATE gil = py_PyGILState_Ensure();
    in->cls = load_class(in, err, sizeof err);
    int ok = in->cls && new_slave(in, err, sizeof err) == 0;
    if (ok)
        drain_log(in);
    else
        decref(in->cls);
    py_PyGILState_Release(gil);
    if (ok)
        return in;
fail:
    log_to(functions, name, fmi2Fatal, "logStatusFatal", "%s: fmi2Instantiate: %s", name, err);
    free_instance(in);
    return NULL;
}

EXPORT void fmi2FreeInstance(fmi2Component c)
{
    Instance *in = c;
    if (!in)
        return;
    if (py_ready && py_Py_IsInitialized() && !(py_Py_IsFinalizing && py_Py_IsFinalizing())) {
        PyGILState_STATE gil = py_PyGILState_Ensure();
        drain_log(in);
        drop_slave(in);
        decref(in->cls);
        decref(in->strings);
        py_PyGILState_Release(gil);
    } /* else Python is gone or going: its objects go with it */
    free_instance(in);
}

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                                      const fmi2String categories[])
{
    Instance *in = c;
    if (!in)
        return fmi2Error;
    if (nCategories > 0 && !categories)
        return null_argument(in, "fmi2SetDebugLogging", "categories");
    char **copy = nCategories ? calloc(nCategories, sizeof *copy) : NULL;
    if (nCategories && !copy)
        return fmi2Error;
    for (size_t i = 0; i < nCategories; i++) {
        if (!(copy[i] = dup_text(categories[i] ? categories[i] : ""))) {
            while (i--)
                free(copy[i]);
            free(copy);
            return fmi2Error;
        }
    }
    for (size_t i = 0; i < in->n_categories; i++)
        free(in->categories[i]);
    free(in->categories);
    in->categories = copy;
    in->n_categories = nCategories;
    in->logging_on = loggingOn != 0;
    return fmi2OK;
}

/* A method of the slave called with the given arguments (NULL-terminated), result dropped. */
static fmi2Status call_method(Instance *in, const char *call, const char *method, ...)
{
    PyObject *args[4] = {NULL, NULL, NULL, NULL};
    va_list ap;
    va_start(ap, method);
    for (int i = 0; i < 3; i++)
        if (!(args[i] = va_arg(ap, PyObject *)))
            break;
    va_end(ap);
    PyObject *f = py_PyObject_GetAttrString(in->slave, method);
    PyObject *r = f ? py_PyObject_CallFunctionObjArgs(f, args[0], args[1], args[2], NULL) : NULL;
    decref(f);
    if (!r)
        return failed(in, call);
    decref(r);
    return fmi2OK;
}

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                                      fmi2Real tolerance, fmi2Real startTime,
                                      fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    Instance *in = c;
    ENTER(in);
    fmi2Status s = fmi2Error;
    PyObject *start = py_PyFloat_FromDouble(startTime);
    PyObject *stop = stopTimeDefined ? py_PyFloat_FromDouble(stopTime) : (py_Py_IncRef(py_None), py_None);
    PyObject *tol = toleranceDefined ? py_PyFloat_FromDouble(tolerance) : (py_Py_IncRef(py_None), py_None);
    if (start && stop && tol)
        s = call_method(in, "fmi2SetupExperiment", "setup_experiment", start, stop, tol, NULL);
    else
        s = failed(in, "fmi2SetupExperiment");
    decref(start);
    decref(stop);
    decref(tol);
    LEAVE(in, s);
}

/* an FMI call that is one call of a slave method without arguments */
#define FMI_CALL(Fn, method)                                                                   \
    EXPORT fmi2Status Fn(fmi2Component c)                                                      \
    {                                                                                          \
        Instance *in = c;                                                                      \
        ENTER(in);                                                                             \
        fmi2Status s = call_method(in, #Fn, method, NULL);                                     \
        LEAVE(in, s);                                                                          \
    }
FMI_CALL(fmi2EnterInitializationMode, "enter_initialization_mode")
FMI_CALL(fmi2ExitInitializationMode, "exit_initialization_mode")
FMI_CALL(fmi2Terminate, "terminate")

EXPORT fmi2Status fmi2Reset(fmi2Component c)
{
    Instance *in = c;
    ENTER(in);
    char err[2048];
    fmi2Status s = fmi2OK;
    if (new_slave(in, err, sizeof err) != 0) {
        log_msg(in, fmi2Error, "logStatusError", "%s: fmi2Reset: %s", in->name, err);
        s = fmi2Error;
    }
    LEAVE(in, s);
}

/* ------------------------------------------------------------------ FMI: variables */
/* get_<kind>(vrs) into out via convert; with the GIL */
typedef int (*Convert)(PyObject *item, void *out, size_t i);

static int to_real(PyObject *item, void *out, size_t i)
{
    double v = py_PyFloat_AsDouble(item);
    ((fmi2Real *)out)[i] = v;
    return v == -1.0 && py_PyErr_Occurred() ? -1 : 0;
}

static int to_integer(PyObject *item, void *out, size_t i)
{
    long v = py_PyLong_AsLong(item);
    ((fmi2Integer *)out)[i] = (fmi2Integer)v;
    return v == -1 && py_PyErr_Occurred() ? -1 : 0;
}

static int to_boolean(PyObject *item, void *out, size_t i)
{
    int v = py_PyObject_IsTrue(item);
    ((fmi2Boolean *)out)[i] = v > 0;
    return v < 0 ? -1 : 0;
}

static fmi2Status get_values(Instance *in, const char *call, PyObject *method, const char *name,
                             const fmi2ValueReference vr[], size_t nvr, void *out, Convert convert)
{
    PyObject *vrs = value_list(vr, nvr, from_vr), *f = method;
    if (!f)
        f = py_PyObject_GetAttrString(in->slave, name);
    else
        py_Py_IncRef(f);
    PyObject *r = vrs && f ? py_PyObject_Vectorcall(f, &vrs, 1, NULL) : NULL;
    decref(vrs);
    decref(f);
    if (!r)
        return failed(in, call);
    fmi2Status s = fmi2OK;
    Py_ssize_t n = py_PySequence_Size(r);
    if (n != (Py_ssize_t)nvr) {
        if (n < 0)
            py_PyErr_Clear();
        log_msg(in, fmi2Error, "logStatusError", "%s: %s: the model returned %zd values for %zu "
                "value references", in->name, call, n, nvr);
        s = fmi2Error;
    }
    for (size_t i = 0; s == fmi2OK && i < nvr; i++) {
        PyObject *item = item_of(r, (Py_ssize_t)i);
        if (!item || convert(item, out, i) != 0)
            s = failed(in, call);
        decref(item);
    }
    decref(r);
    return s;
}

/* set_<kind>(vrs, values); values is a new reference (or NULL after an error) */
static fmi2Status set_values(Instance *in, const char *call, PyObject *method, const char *name,
                             const fmi2ValueReference vr[], size_t nvr, PyObject *values)
{
    PyObject *vrs = value_list(vr, nvr, from_vr), *f = method;
    if (!f)
        f = py_PyObject_GetAttrString(in->slave, name);
    else
        py_Py_IncRef(f);
    PyObject *argv[2] = {vrs, values};
    PyObject *r = vrs && values && f ? py_PyObject_Vectorcall(f, argv, 2, NULL) : NULL;
    decref(vrs);
    decref(values);
    decref(f);
    if (!r)
        return failed(in, call);
    decref(r);
    return fmi2OK;
}

/* the start of fmi2Get/Set<type>: the instance `in`, the arrays checked, the GIL taken */
#define ARRAY_CALL(in, c, call, vr, nvr, values)                                               \
    Instance *in = c;                                                                          \
    if (!in)                                                                                   \
        return fmi2Error;                                                                      \
    if ((nvr) == 0)                                                                            \
        return fmi2OK;                                                                         \
    if (!(vr))                                                                                 \
        return null_argument(in, (call), "vr");                                               \
    if (!(values))                                                                             \
        return null_argument(in, (call), "value");                                            \
    ENTER(in)

#define FMI_GET(Fn, T, cached, method, convert)                                               \
    EXPORT fmi2Status Fn(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, T value[])  \
    {                                                                                          \
        ARRAY_CALL(in, c, #Fn, vr, nvr, value);                                                \
        fmi2Status s = get_values(in, #Fn, cached, method, vr, nvr, value, convert);           \
        LEAVE(in, s);                                                                          \
    }
FMI_GET(fmi2GetReal, fmi2Real, in->get_real, NULL, to_real)
FMI_GET(fmi2GetInteger, fmi2Integer, NULL, "get_integer", to_integer)
FMI_GET(fmi2GetBoolean, fmi2Boolean, NULL, "get_boolean", to_boolean)

EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                fmi2String value[])
{
    ARRAY_CALL(in, c, "fmi2GetString", vr, nvr, value);
    fmi2Status s = fmi2OK;
    PyObject *vrs = value_list(vr, nvr, from_vr), *f = py_PyObject_GetAttrString(in->slave, "get_string");
    PyObject *r = vrs && f ? py_PyObject_CallFunctionObjArgs(f, vrs, NULL) : NULL;
    PyObject *keep = py_PyList_New(0);
    decref(vrs);
    decref(f);
    if (!r || !keep) {
        s = failed(in, "fmi2GetString");
    } else if (py_PySequence_Size(r) != (Py_ssize_t)nvr) {
        py_PyErr_Clear();
        log_msg(in, fmi2Error, "logStatusError", "%s: fmi2GetString: the model returned a wrong "
                "number of values", in->name);
        s = fmi2Error;
    }
    for (size_t i = 0; s == fmi2OK && i < nvr; i++) {
        PyObject *item = item_of(r, (Py_ssize_t)i);
        PyObject *text = item ? py_PyObject_Str(item) : NULL;
        const char *utf8 = text ? py_PyUnicode_AsUTF8AndSize(text, NULL) : NULL;
        if (!utf8 || py_PyList_Insert(keep, (Py_ssize_t)i, text) != 0)
            s = failed(in, "fmi2GetString");
        else
            value[i] = utf8; /* valid while `text` is kept, i.e. until the next fmi2GetString */
        decref(item);
        decref(text);
    }
    decref(r);
    if (s == fmi2OK) {
        decref(in->strings);
        in->strings = keep;
    } else {
        decref(keep);
    }
    LEAVE(in, s);
}

#define FMI_SET(Fn, T, cached, method, convert)                                               \
    EXPORT fmi2Status Fn(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,           \
                         const T value[])                                                      \
    {                                                                                          \
        ARRAY_CALL(in, c, #Fn, vr, nvr, value);                                                \
        fmi2Status s = set_values(in, #Fn, cached, method, vr, nvr,                            \
                                  value_list(value, nvr, convert));                            \
        LEAVE(in, s);                                                                          \
    }
FMI_SET(fmi2SetReal, fmi2Real, in->set_real, NULL, from_real)
FMI_SET(fmi2SetInteger, fmi2Integer, NULL, "set_integer", from_integer)
FMI_SET(fmi2SetBoolean, fmi2Boolean, NULL, "set_boolean", from_boolean)
FMI_SET(fmi2SetString, fmi2String, NULL, "set_string", from_string)

/* ------------------------------------------------------------------ FMI: FMU state */
static State *state_of(Instance *in, const char *call, fmi2FMUstate s)
{
    State *st = s;
    if (!st || st->magic != STATE_MAGIC) {
        log_msg(in, fmi2Error, "logStatusError", "%s: %s: not an FMU state of this FMU", in->name, call);
        return NULL;
    }
    return st;
}

/* the state behind FMUstate, NULL if it is not one (logged) */
#define STATE_OR_RETURN(st, in, c, call, FMUstate)                                             \
    Instance *in = c;                                                                          \
    if (!in)                                                                                   \
        return fmi2Error;                                                                      \
    State *st = state_of(in, call, FMUstate);                                                  \
    if (!st)                                                                                   \
        return fmi2Error

static void drop_state(State *st)
{
    st->magic = 0;
    decref(st->value);
    decref(st->bytes);
    free(st);
}

/* *FMUstate = a new state holding value (a new reference, or NULL after a failed
 * call); a state passed in is overwritten (FMI 2.0, 2.1.8). With the GIL. */
static fmi2Status store_state(Instance *in, const char *call, PyObject *value, fmi2FMUstate *FMUstate)
{
    if (!value)
        return failed(in, call);
    State *st = calloc(1, sizeof *st);
    if (!st) {
        decref(value);
        log_msg(in, fmi2Error, "logStatusError", "%s: %s: out of memory", in->name, call);
        return fmi2Error;
    }
    st->magic = STATE_MAGIC;
    st->value = value;
    State *old = *FMUstate;
    if (old && old->magic == STATE_MAGIC)
        drop_state(old);
    *FMUstate = st;
    return fmi2OK;
}

EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    Instance *in = c;
    if (!in)
        return fmi2Error;
    if (!FMUstate)
        return null_argument(in, "fmi2GetFMUstate", "FMUstate");
    ENTER(in);
    fmi2Status s;
    PyObject *f = py_PyObject_GetAttrString(in->slave, "_get_fmu_state");
    PyObject *value = f ? py_PyObject_CallNoArgs(f) : NULL;
    decref(f);
    s = store_state(in, "fmi2GetFMUstate", value, FMUstate);
    LEAVE(in, s);
}

EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    STATE_OR_RETURN(st, in, c, "fmi2SetFMUstate", FMUstate);
    ENTER(in);
    fmi2Status s = call_method(in, "fmi2SetFMUstate", "_set_fmu_state", st->value, NULL);
    LEAVE(in, s);
}

EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    Instance *in = c;
    if (!in)
        return fmi2Error;
    if (!FMUstate || !*FMUstate)
        return fmi2OK;
    State *st = state_of(in, "fmi2FreeFMUstate", *FMUstate);
    if (!st)
        return fmi2Error;
    ENTER(in);
    drop_state(st);
    *FMUstate = NULL;
    LEAVE(in, fmi2OK);
}

/* The slave's serialization of st (kept in st->bytes) as *data, *n; with the GIL. */
static fmi2Status serialized(Instance *in, const char *call, State *st, char **data, Py_ssize_t *n)
{
    if (!st->bytes) {
        PyObject *f = py_PyObject_GetAttrString(in->slave, "_fmu_state_to_bytes");
        st->bytes = f ? py_PyObject_CallFunctionObjArgs(f, st->value, NULL) : NULL;
        decref(f);
    }
    if (!st->bytes || py_PyBytes_AsStringAndSize(st->bytes, data, n) != 0) {
        decref(st->bytes);
        st->bytes = NULL;
        return failed(in, call);
    }
    return fmi2OK;
}

EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    STATE_OR_RETURN(st, in, c, "fmi2SerializedFMUstateSize", FMUstate);
    if (!size)
        return null_argument(in, "fmi2SerializedFMUstateSize", "size");
    ENTER(in);
    char *data;
    Py_ssize_t n;
    fmi2Status s = serialized(in, "fmi2SerializedFMUstateSize", st, &data, &n);
    if (s == fmi2OK)
        *size = (size_t)n;
    LEAVE(in, s);
}

EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                        size_t size)
{
    STATE_OR_RETURN(st, in, c, "fmi2SerializeFMUstate", FMUstate);
    if (!serializedState && size)
        return null_argument(in, "fmi2SerializeFMUstate", "serializedState");
    ENTER(in);
    char *data;
    Py_ssize_t n;
    fmi2Status s = serialized(in, "fmi2SerializeFMUstate", st, &data, &n);
    if (s == fmi2OK && (size_t)n != size) {
        log_msg(in, fmi2Error, "logStatusError", "%s: fmi2SerializeFMUstate: size %zu, the state "
                "has %zd bytes (fmi2SerializedFMUstateSize)", in->name, size, n);
        s = fmi2Error;
    } else if (s == fmi2OK) {
        memcpy(serializedState, data, size);
    }
    LEAVE(in, s);
}

EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                          fmi2FMUstate *FMUstate)
{
    Instance *in = c;
    if (!in)
        return fmi2Error;
    if (!FMUstate || (!serializedState && size))
        return null_argument(in, "fmi2DeSerializeFMUstate", !FMUstate ? "FMUstate" : "serializedState");
    ENTER(in);
    fmi2Status s;
    PyObject *bytes = py_PyBytes_FromStringAndSize(serializedState, (Py_ssize_t)size);
    PyObject *f = py_PyObject_GetAttrString(in->slave, "_fmu_state_from_bytes");
    PyObject *value = bytes && f ? py_PyObject_CallFunctionObjArgs(f, bytes, NULL) : NULL;
    decref(f);
    decref(bytes);
    s = store_state(in, "fmi2DeSerializeFMUstate", value, FMUstate);
    LEAVE(in, s);
}

static fmi2Status unsupported(fmi2Component c, const char *call, fmi2Status status, const char *why)
{
    Instance *in = c;
    if (!in)
        return fmi2Error;
    log_msg(in, status, category_of(status), "%s: %s: %s", in->name, call, why);
    return status;
}

EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                               const fmi2ValueReference z[], size_t nz,
                                               const fmi2Real dv[], fmi2Real dz[])
{
    (void)u, (void)nu, (void)z, (void)nz, (void)dv, (void)dz;
    return unsupported(c, "fmi2GetDirectionalDerivative", fmi2Error,
                       "not provided (providesDirectionalDerivative is false)");
}

/* ------------------------------------------------------------------ FMI: co-simulation */
EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                              const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr, (void)nvr, (void)order, (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives", fmi2Error,
                       "not supported (canInterpolateInputs is false)");
}

EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                               const fmi2Integer order[], fmi2Real value[])
{
    (void)vr, (void)nvr, (void)order, (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives", fmi2Error,
                       "not supported (maxOutputDerivativeOrder is 0)");
}

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                             fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    Instance *in = c;
    ENTER(in);
    fmi2Status s;
    PyObject *t = py_PyFloat_FromDouble(currentCommunicationPoint);
    PyObject *h = py_PyFloat_FromDouble(communicationStepSize);
    PyObject *argv[2] = {t, h};
    PyObject *r = t && h ? py_PyObject_Vectorcall(in->do_step, argv, 2, NULL) : NULL;
    decref(t);
    decref(h);
    int ok = r ? py_PyObject_IsTrue(r) : -1;
    decref(r);
    if (ok < 0) {
        s = failed(in, "fmi2DoStep");
    } else if (ok) {
        s = fmi2OK;
        in->last_successful_time = currentCommunicationPoint + communicationStepSize;
        in->wants_to_terminate = 0;
    } else { /* the model refused the step and logged why; its state is where it was */
        s = fmi2Discard;
        in->last_successful_time = currentCommunicationPoint;
        /* FMI 2.0 4.2.3: fmi2Terminated true only when the model ends the simulation (its
         * `terminated` attribute, e.g. ground contact); a refused input is a plain discard */
        PyObject *flag = py_PyObject_GetAttrString(in->slave, "terminated");
        int terminated = flag ? py_PyObject_IsTrue(flag) : 0;
        decref(flag);
        if (!flag || terminated < 0)
            py_PyErr_Clear();
        in->wants_to_terminate = terminated > 0;
    }
    in->last_step_status = s;
    LEAVE(in, s);
}

EXPORT fmi2Status fmi2CancelStep(fmi2Component c)
{
    return unsupported(c, "fmi2CancelStep", fmi2Error, "no step is pending (steps are synchronous)");
}

/* fmi2Get*Status: the one kind each answers, fmi2Discard for the others */
#define FMI_STATUS(Fn, T, kind, answer, why)                                                    \
    EXPORT fmi2Status Fn(fmi2Component c, const fmi2StatusKind s, T *value)                    \
    {                                                                                          \
        Instance *in = c;                                                                      \
        if (!in)                                                                               \
            return fmi2Error;                                                                  \
        if (!value)                                                                            \
            return null_argument(in, #Fn, "value");                                           \
        if ((int)s == (kind)) {                                                                \
            *value = (answer);                                                                 \
            return fmi2OK;                                                                     \
        }                                                                                      \
        return unsupported(c, #Fn, fmi2Discard, why);                                          \
    }
/* steps never pend: the status of the last one */
FMI_STATUS(fmi2GetStatus, fmi2Status, fmi2DoStepStatus, in->last_step_status,
           "only fmi2DoStepStatus is available")
FMI_STATUS(fmi2GetRealStatus, fmi2Real, fmi2LastSuccessfulTime, in->last_successful_time,
           "only fmi2LastSuccessfulTime is available")
FMI_STATUS(fmi2GetIntegerStatus, fmi2Integer, -1, 0, "FMI 2.0 defines no integer status")
/* true after a step the model refused because it ended the simulation */
FMI_STATUS(fmi2GetBooleanStatus, fmi2Boolean, fmi2Terminated, in->wants_to_terminate,
           "only fmi2Terminated is available")
FMI_STATUS(fmi2GetStringStatus, fmi2String, fmi2PendingStatus,
           "no step pending (steps are synchronous)", "only fmi2PendingStatus is available")

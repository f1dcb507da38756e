/* cruisefmu runtime: the CPython an FMU runs in (see runtime.h for the files).
 *
 * Order, at the first fmi2Instantiate of this copy of the runtime:
 *  1. an interpreter already running in the process (a Python host such as
 *     fmpy or libcosimpy, an application embedding Python, or another FMU
 *     whose runtime started one): joined through the stable ABI, whatever its
 *     version from 3.9 on. Found with dlsym(RTLD_DEFAULT) (the executable or a
 *     libpython loaded RTLD_GLOBAL), else a libpython loaded RTLD_LOCAL
 *     (dl_iterate_phdr; promoted with RTLD_NOLOAD | RTLD_GLOBAL), never a copy
 *     of our own beside it;
 *  2. else the CPython the FMU carries (resources/python/: libpython, the
 *     standard-library zip, lib-dynload), loaded RTLD_GLOBAL (extension modules
 *     and later FMUs find the C-API there) and started isolated: no site, no
 *     user site, no PYTHON* variables, no signal handlers, no bytecode written,
 *     UTF-8 mode; the GIL is released after the start, every call takes it with
 *     PyGILState_Ensure/Release from any thread. Never finalized (see
 *     docs/decisions.md).
 *
 * One interpreter per process: steps 1-2 of the first start run under a lock
 * that every copy of this runtime in the process shares (different FMU
 * binaries, one FMU unzipped twice, all dlopen'ed RTLD_LOCAL, whose static
 * variables are all separate): an abstract-namespace Unix socket bound to the
 * name "cruisefmu-python-start-<pid>". bind() is atomic in the kernel; the
 * copy that binds holds the lock, the others retry every millisecond until it
 * closes the socket; the process's exit releases it too. A copy that finds an
 * interpreter running takes no lock.
 *
 * Overrides, read when the runtime starts an interpreter: CRUISEFMU_LIBPYTHON
 * (a libpython of the build's version to start instead of the carried one),
 * CRUISEFMU_PYTHONPATH (directories searched before the carried standard
 * library, ':'-separated). A libpython of the build's version loaded but not
 * started (LD_PRELOAD) is started instead of the carried one.
 */
#define _GNU_SOURCE 1
#include "runtime.h"

#include <dlfcn.h>
#include <errno.h>
#include <link.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <time.h>
#include <unistd.h>

PythonApi py;

static pthread_mutex_t copy_lock = PTHREAD_MUTEX_INITIALIZER; /* this copy's threads */
static atomic_int api_ready;       /* py filled and an interpreter running */
static char broken[1024];          /* a start that failed after Python was touched: final */

/* ------------------------------------------------------------------ helpers */
void cf_copy(char *dst, size_t size, const char *src)
{
    snprintf(dst, size, "%s", src ? src : "");
}

int cf_is_file(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0 && S_ISREG(st.st_mode);
}

int cf_is_dir(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0 && S_ISDIR(st.st_mode);
}

/* resources/<rel>, or rel itself when it is absolute */
static void in_resources(char *dst, size_t size, const char *resources, const char *rel)
{
    if (rel[0] == '/')
        cf_copy(dst, size, rel);
    else
        snprintf(dst, size, "%s/%s", resources, rel);
}

/* ------------------------------------------------------------------ the record */
static int append_line(char **list, size_t *used, size_t *cap, const char *line)
{
    size_t n = strlen(line);
    if (*used + n + 2 > *cap) {
        size_t want = (*cap ? *cap * 2 : 4096) + n;
        char *grown = realloc(*list, want);
        if (!grown)
            return -1;
        *list = grown;
        *cap = want;
    }
    memcpy(*list + *used, line, n);
    *used += n;
    (*list)[(*used)++] = '\n';
    (*list)[*used] = '\0';
    return 0;
}

int cf_read_record(const char *resources, Record *r, char *err, size_t errsize)
{
    memset(r, 0, sizeof *r);
    cf_copy(r->resources, sizeof r->resources, resources);
    snprintf(r->file, sizeof r->file, "%s/cruisefmu_python.txt", resources);
    FILE *f = fopen(r->file, "r");
    if (!f) {
        snprintf(err, errsize, "cannot read %s: %s", r->file, strerror(errno));
        return -1;
    }
    char line[PATH_MAX + 64];
    size_t used = 0, cap = 0;
    int rc = 0;
    while (rc == 0 && fgets(line, sizeof line, f)) {
        line[strcspn(line, "\r\n")] = '\0';
        if (!line[0] || line[0] == '#')
            continue;
        char *value = strchr(line, ' ');
        if (!value)
            continue;
        *value++ = '\0';
        if (!strcmp(line, "version"))
            cf_copy(r->version, sizeof r->version, value);
        else if (!strcmp(line, "libpython"))
            in_resources(r->libpython, sizeof r->libpython, resources, value);
        else if (!strcmp(line, "stdlib") && r->n_stdlib < CF_MAX_PATHS)
            in_resources(r->stdlib[r->n_stdlib++], PATH_MAX, resources, value);
        else if (!strcmp(line, "extra") && r->n_extra < CF_MAX_PATHS)
            cf_copy(r->extra[r->n_extra++], PATH_MAX, value);
        else if (!strcmp(line, "needs")) {
            size_t n = strlen(r->needs);
            snprintf(r->needs + n, sizeof r->needs - n, "%s%s", n ? " " : "", value);
        } else if (!strcmp(line, "module"))
            cf_copy(r->module, sizeof r->module, value);
        else if (!strcmp(line, "class"))
            cf_copy(r->cls, sizeof r->cls, value);
        else if (!strcmp(line, "guid"))
            cf_copy(r->guid, sizeof r->guid, value);
        else if (!strcmp(line, "preload") && append_line(&r->preload, &used, &cap, value) != 0) {
            snprintf(err, errsize, "out of memory reading %s", r->file);
            rc = -1;
        }
    }
    fclose(f);
    if (rc != 0) {
        cf_free_record(r);
        return -1;
    }
    const char *missing = !r->version[0] ? "version" : !r->libpython[0] ? "libpython"
                        : !r->n_stdlib ? "stdlib" : !r->module[0] ? "module" : !r->cls[0] ? "class" : NULL;
    if (missing) {
        snprintf(err, errsize, "%s has no '%s' line", r->file, missing);
        cf_free_record(r);
        return -1;
    }
    return 0;
}

void cf_free_record(Record *r)
{
    free(r->preload);
    r->preload = NULL;
}

/* ------------------------------------------------------------------ the C-API */
typedef struct {
    const char *name;
    void **slot;
} Symbol;

#define SYMBOL(field, name) {name, (void **)&py.field}

/* look up every function of the table in `handle`; 0, or -1 with err naming the first missing */
static int resolve_api(void *handle, char *err, size_t errsize)
{
    const Symbol table[] = {
        SYMBOL(IsInitialized, "Py_IsInitialized"), SYMBOL(GetVersion, "Py_GetVersion"),
        SYMBOL(GILState_Ensure, "PyGILState_Ensure"), SYMBOL(GILState_Release, "PyGILState_Release"),
        SYMBOL(Eval_SaveThread, "PyEval_SaveThread"), SYMBOL(IncRef, "Py_IncRef"),
        SYMBOL(DecRef, "Py_DecRef"), SYMBOL(Import_ImportModule, "PyImport_ImportModule"),
        SYMBOL(Object_GetAttrString, "PyObject_GetAttrString"),
        SYMBOL(Object_HasAttrString, "PyObject_HasAttrString"), SYMBOL(Object_Call, "PyObject_Call"),
        SYMBOL(Object_CallObject, "PyObject_CallObject"),
        SYMBOL(Object_CallFunctionObjArgs, "PyObject_CallFunctionObjArgs"),
        SYMBOL(Object_IsTrue, "PyObject_IsTrue"), SYMBOL(Object_Str, "PyObject_Str"),
        SYMBOL(Sequence_Contains, "PySequence_Contains"), SYMBOL(Sequence_Index, "PySequence_Index"),
        SYMBOL(Sequence_DelItem, "PySequence_DelItem"), SYMBOL(Sequence_Size, "PySequence_Size"),
        SYMBOL(Sequence_GetItem, "PySequence_GetItem"), SYMBOL(List_New, "PyList_New"),
        SYMBOL(List_Size, "PyList_Size"), SYMBOL(List_GetItem, "PyList_GetItem"),
        SYMBOL(List_SetItem, "PyList_SetItem"), SYMBOL(List_Insert, "PyList_Insert"),
        SYMBOL(List_Append, "PyList_Append"), SYMBOL(List_SetSlice, "PyList_SetSlice"),
        SYMBOL(Tuple_New, "PyTuple_New"), SYMBOL(Dict_New, "PyDict_New"),
        SYMBOL(Dict_SetItemString, "PyDict_SetItemString"),
        SYMBOL(Unicode_FromString, "PyUnicode_FromString"),
        SYMBOL(Unicode_AsUTF8String, "PyUnicode_AsUTF8String"), SYMBOL(Bytes_AsString, "PyBytes_AsString"),
        SYMBOL(Bytes_FromStringAndSize, "PyBytes_FromStringAndSize"),
        SYMBOL(Bytes_AsStringAndSize, "PyBytes_AsStringAndSize"),
        SYMBOL(Long_FromUnsignedLong, "PyLong_FromUnsignedLong"), SYMBOL(Long_FromLong, "PyLong_FromLong"),
        SYMBOL(Long_AsLong, "PyLong_AsLong"), SYMBOL(Float_FromDouble, "PyFloat_FromDouble"),
        SYMBOL(Float_AsDouble, "PyFloat_AsDouble"), SYMBOL(Bool_FromLong, "PyBool_FromLong"),
        SYMBOL(Err_Occurred, "PyErr_Occurred"), SYMBOL(Err_Fetch, "PyErr_Fetch"),
        SYMBOL(Err_NormalizeException, "PyErr_NormalizeException"), SYMBOL(Err_Clear, "PyErr_Clear"),
        SYMBOL(None, "_Py_NoneStruct"),
    };
    for (size_t i = 0; i < sizeof table / sizeof table[0]; i++) {
        *table[i].slot = dlsym(handle, table[i].name);
        if (!*table[i].slot) {
            snprintf(err, errsize, "the Python in this process has no C-API function %s", table[i].name);
            return -1;
        }
    }
    const char *v = py.GetVersion();
    int major = 0, minor = 0;
    if (sscanf(v, "%d.%d", &major, &minor) != 2 || major != 3 || minor < 9) {
        snprintf(err, errsize, "the process runs Python %.20s; the FMU needs CPython 3.9 or later", v);
        return -1;
    }
    py.minor = minor;
    /* PyObject_Vectorcall is in the stable ABI from 3.12 on; before, calls build a tuple */
    py.Vectorcall = minor >= 12 ? (__typeof__(py.Vectorcall))dlsym(handle, "PyObject_Vectorcall") : NULL;
    *(void **)&py.IsFinalizing = dlsym(handle, "Py_IsFinalizing");
    if (!py.IsFinalizing)
        *(void **)&py.IsFinalizing = dlsym(handle, "_Py_IsFinalizing");
    return 0;
}

int cf_python_usable(void)
{
    return atomic_load(&api_ready) && py.IsInitialized() && !(py.IsFinalizing && py.IsFinalizing());
}

/* ------------------------------------------------------------------ finding a Python */
static int find_loaded_libpython(struct dl_phdr_info *info, size_t size, void *data)
{
    (void)size;
    const char *name = info->dlpi_name, *base = name ? strrchr(name, '/') : NULL;
    base = base ? base + 1 : name;
    if (base && !strncmp(base, "libpython3.", 11)) {
        cf_copy(data, PATH_MAX, name);
        return 1;
    }
    return 0;
}

/* The libpython already in the process (running or not): 1 with *handle set (RTLD_DEFAULT,
 * which is NULL, for the executable or a libpython loaded RTLD_GLOBAL), 0 when there is
 * none, -1 with err set when there is one that cannot be used. */
static int python_in_process(void **handle, char *err, size_t errsize)
{
    *handle = RTLD_DEFAULT;
    if (dlsym(RTLD_DEFAULT, "Py_IsInitialized"))
        return 1;
    char loaded[PATH_MAX] = "";
    if (!dl_iterate_phdr(find_loaded_libpython, loaded))
        return 0;
    *handle = dlopen(loaded, RTLD_NOW | RTLD_GLOBAL | RTLD_NOLOAD);
    if (!*handle) {
        snprintf(err, errsize, "cannot use the libpython already loaded (%s): %s", loaded, dlerror());
        return -1;
    }
    return 1;
}

/* 1 when the Python behind handle runs an interpreter */
static int running(void *handle)
{
    int (*is_init)(void) = (int (*)(void))dlsym(handle, "Py_IsInitialized");
    return is_init && is_init();
}

/* ------------------------------------------------------------------ the process-wide lock */
/* The socket holding the lock, or -1 when sockets cannot be had here (then only
 * this copy's mutex serializes: said in docs/decisions.md). -2 on a timeout. */
static int process_lock(void)
{
    int fd = socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    if (fd < 0)
        return -1;
    struct sockaddr_un addr;
    memset(&addr, 0, sizeof addr);
    addr.sun_family = AF_UNIX;
    int n = snprintf(addr.sun_path + 1, sizeof addr.sun_path - 1, "cruisefmu-python-start-%ld",
                     (long)getpid());
    socklen_t len = (socklen_t)(offsetof(struct sockaddr_un, sun_path) + 1 + (size_t)n);
    const struct timespec pause = {0, 1000000}; /* 1 ms */
    for (long waited = 0; bind(fd, (struct sockaddr *)&addr, len) != 0; waited++) {
        if (errno != EADDRINUSE) {
            close(fd);
            return -1;
        }
        if (waited > 120000) { /* two minutes: the holder is stuck */
            close(fd);
            return -2;
        }
        nanosleep(&pause, NULL);
    }
    return fd;
}

static void process_unlock(int fd)
{
    if (fd >= 0)
        close(fd);
}

/* ------------------------------------------------------------------ starting one */
/* The module search path of an interpreter the runtime starts: CRUISEFMU_PYTHONPATH,
 * the carried standard library, the recorded extra paths that exist. */
static int search_path(const Record *r, char paths[][PATH_MAX], int max)
{
    int n = 0;
    const char *user = getenv("CRUISEFMU_PYTHONPATH");
    for (const char *p = user ? user : ""; *p && n < max;) {
        size_t len = strcspn(p, ":");
        if (len > 0 && len < PATH_MAX) {
            memcpy(paths[n], p, len);
            paths[n++][len] = '\0';
        }
        p += len + (p[len] == ':');
    }
    for (int i = 0; i < r->n_stdlib && n < max; i++)
        cf_copy(paths[n++], PATH_MAX, r->stdlib[i]);
    for (int i = 0; i < r->n_extra && n < max; i++)
        if (cf_is_dir(r->extra[i]))
            cf_copy(paths[n++], PATH_MAX, r->extra[i]);
    return n;
}

/* Import the recorded standard-library modules (with the GIL): later FMUs that join
 * this interpreter, and the host deleting this FMU's folder, then cannot miss one. */
static void preload(const Record *r)
{
    if (!r->preload)
        return;
    for (const char *p = r->preload; *p;) {
        size_t len = strcspn(p, "\n");
        char name[256];
        if (len > 0 && len < sizeof name) {
            memcpy(name, p, len);
            name[len] = '\0';
            PyObject *m = py.Import_ImportModule(name);
            if (m)
                py.DecRef(m);
            else
                py.Err_Clear(); /* the slave's own import reports what is missing */
        }
        p += len + (p[len] == '\n');
    }
}

/* Under the process lock: the interpreter of the process, or a new one. */
static int start_or_join(const Record *r, char *err, size_t errsize)
{
    void *handle;
    int found = python_in_process(&handle, err, errsize);
    if (found < 0)
        return -1;
    if (found && running(handle))
        return resolve_api(handle, err, errsize);
    const char *libpython = r->libpython, *why = "carried by the FMU";
    const char *user = getenv("CRUISEFMU_LIBPYTHON");
    if (user && *user) {
        libpython = user;
        why = "CRUISEFMU_LIBPYTHON";
    }
    if (!found) {
        if (!cf_is_file(libpython)) {
            snprintf(err, errsize, "libpython %s (%s) does not exist", libpython, why);
            return -1;
        }
        handle = dlopen(libpython, RTLD_NOW | RTLD_GLOBAL);
        if (!handle) {
            snprintf(err, errsize, "cannot load libpython %s (%s): %s", libpython, why, dlerror());
            return -1;
        }
    }
    const char *(*version)(void) = (const char *(*)(void))dlsym(handle, "Py_GetVersion");
    size_t vn = strlen(r->version);
    const char *v = version ? version() : "?";
    if (strncmp(v, r->version, vn) != 0 || (v[vn] != '.' && v[vn] != '+' && v[vn] != ' ')) {
        snprintf(err, errsize, "the libpython to start is Python %.20s, but the FMU was built with "
                 "Python %s (its interpreter settings are version-specific)", v, r->version);
        return -1;
    }
    char paths[CF_MAX_PATHS * 3][PATH_MAX];
    const char *list[CF_MAX_PATHS * 3];
    int n = search_path(r, paths, CF_MAX_PATHS * 3);
    for (int i = 0; i < n; i++)
        list[i] = paths[i];
    char home[PATH_MAX];
    cf_copy(home, sizeof home, r->libpython);
    char *slash = strrchr(home, '/');
    if (slash)
        *slash = '\0';
    if (cf_start_interpreter(handle, home, list, n, err, errsize) != 0) {
        cf_copy(broken, sizeof broken, err);
        return -1;
    }
    if (resolve_api(handle, err, errsize) != 0) {
        cf_copy(broken, sizeof broken, err);
        return -1;
    }
    preload(r);
    py.Eval_SaveThread(); /* release the GIL: every call takes it with PyGILState_Ensure */
    return 0;
}

int cf_ensure_python(const Record *r, char *err, size_t errsize)
{
    if (atomic_load(&api_ready))
        return 0;
    int rc = 0;
    err[0] = '\0';
    pthread_mutex_lock(&copy_lock);
    if (atomic_load(&api_ready))
        goto done;
    if (broken[0]) {
        cf_copy(err, errsize, broken);
        rc = -1;
        goto done;
    }
    /* an interpreter already running: join it, no process lock needed */
    void *handle;
    int found = python_in_process(&handle, err, errsize);
    if (found > 0 && running(handle)) {
        rc = resolve_api(handle, err, errsize);
    } else if (found < 0) {
        rc = -1;
    } else {
        int lock = process_lock();
        if (lock == -2) {
            snprintf(err, errsize, "another FMU of this process has been starting Python for two "
                     "minutes (lock cruisefmu-python-start-%ld)", (long)getpid());
            rc = -1;
            goto done;
        }
        err[0] = '\0';
        rc = start_or_join(r, err, errsize);
        process_unlock(lock);
    }
    if (rc == 0)
        atomic_store(&api_ready, 1);
done:
    pthread_mutex_unlock(&copy_lock);
    return rc;
}

/* cruisefmu's FMI runtime: the internal header shared by its files.
 *
 *   embed.c       finding, joining or starting CPython; the process-wide start lock
 *   start.c       starting the CPython the FMU carries (the only file that uses the
 *                 version-specific PyConfig API; the carried Python is the build's)
 *   live.c        the instances this copy made and has not freed
 *   slave.c       calling the slave: logging, exceptions to statuses, the GIL, values
 *   instance.c    an instance's life: the resources, the slave object, reset, free
 *   fmu_state.c   FMU states and their serialization
 *   calls.c       the shapes of the FMI functions of every version: the live instance, the
 *                 array checks, getters and setters, a call with results
 *   fmi2.c        FMI 2.0: the common functions (instance, initialization, variables,
 *                 FMU state)
 *   fmi2_cs.c     FMI 2.0 Co-Simulation: fmi2DoStep and the status inquiries
 *   fmi2_me.c     FMI 2.0 Model Exchange: states, derivatives, event indicators, modes
 *   fmi3.c        FMI 3.0: instantiation, the life cycle, logging, FMU state, the
 *                 functions of the features these FMUs do not have
 *   fmi3_values.c FMI 3.0: fmi3Get/Set of every value type
 *   fmi3_cs.c     FMI 3.0 Co-Simulation: fmi3DoStep, fmi3EnterStepMode, output derivatives
 *   fmi3_me.c     FMI 3.0 Model Exchange: states, derivatives, event indicators, modes
 *
 * One binary holds one FMI version's front end (fmi2*.c or fmi3*.c, cruisefmu/fmu_build/
 * native.py) over the same glue: slave.c, instance.c, fmu_state.c and calls.c know no FMI
 * version. They work on an Instance, return cf_status (the numbers of fmi2Status and
 * fmi3Status alike) and reach the host's logger through in->log, which the API's file
 * sets; the slave follows the state machine of the version it is told (in->version). Both
 * front ends call one slave method per FMI function (docs/fmus.md, "The model-side
 * interface").
 *
 * All but start.c are compiled against the stable ABI of CPython 3.9
 * (Py_LIMITED_API 0x03090000, set here), so one binary joins any interpreter
 * from 3.9 on that is already in the process. Every C-API function is called
 * through a pointer looked up with dlsym (the library links only libc): Python.h
 * supplies types and declarations, never a symbol reference.
 */
#ifndef CRUISEFMU_RUNTIME_H
#define CRUISEFMU_RUNTIME_H

#ifndef CRUISEFMU_FULL_API
#define Py_LIMITED_API 0x03090000
#endif
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <limits.h>
#include <stddef.h>



/* ------------------------------------------------------------------ the C-API used */
/* Every function of the stable ABI the runtime calls, as a pointer of the exact
 * type Python.h declares; filled by cf_resolve_api() from the process's libpython. */
typedef struct {
    __typeof__(&Py_IsInitialized) IsInitialized;
    __typeof__(&Py_GetVersion) GetVersion;
    __typeof__(&PyGILState_Ensure) GILState_Ensure;
    __typeof__(&PyGILState_Release) GILState_Release;
    __typeof__(&PyEval_SaveThread) Eval_SaveThread;
    __typeof__(&Py_IncRef) IncRef;
    __typeof__(&Py_DecRef) DecRef;
    __typeof__(&PyImport_ImportModule) Import_ImportModule;
    __typeof__(&PyObject_GetAttrString) Object_GetAttrString;
    __typeof__(&PyObject_HasAttrString) Object_HasAttrString;
    __typeof__(&PyObject_Call) Object_Call;
    __typeof__(&PyObject_CallObject) Object_CallObject;
    __typeof__(&PyObject_CallFunctionObjArgs) Object_CallFunctionObjArgs;
    __typeof__(&PyObject_IsTrue) Object_IsTrue;
    __typeof__(&PyObject_Str) Object_Str;
    __typeof__(&PySequence_Contains) Sequence_Contains;
    __typeof__(&PySequence_Index) Sequence_Index;
    __typeof__(&PySequence_DelItem) Sequence_DelItem;
    __typeof__(&PySequence_Size) Sequence_Size;
    __typeof__(&PySequence_GetItem) Sequence_GetItem;
    __typeof__(&PyList_New) List_New;
    __typeof__(&PyList_Size) List_Size;
    __typeof__(&PyList_GetItem) List_GetItem;
    __typeof__(&PyList_SetItem) List_SetItem;
    __typeof__(&PyList_Insert) List_Insert;
    __typeof__(&PyList_Append) List_Append;
    __typeof__(&PyList_SetSlice) List_SetSlice;
    __typeof__(&PyTuple_New) Tuple_New;
    __typeof__(&PyDict_New) Dict_New;
    __typeof__(&PyDict_SetItemString) Dict_SetItemString;
    __typeof__(&PyUnicode_FromString) Unicode_FromString;
    __typeof__(&PyUnicode_AsUTF8String) Unicode_AsUTF8String;
    __typeof__(&PyBytes_AsString) Bytes_AsString;
    __typeof__(&PyBytes_FromStringAndSize) Bytes_FromStringAndSize;
    __typeof__(&PyBytes_AsStringAndSize) Bytes_AsStringAndSize;
    __typeof__(&PyLong_FromUnsignedLong) Long_FromUnsignedLong;
    __typeof__(&PyLong_FromLong) Long_FromLong;
    __typeof__(&PyLong_AsLong) Long_AsLong;
    __typeof__(&PyFloat_FromDouble) Float_FromDouble;
    __typeof__(&PyFloat_AsDouble) Float_AsDouble;
    __typeof__(&PyBool_FromLong) Bool_FromLong;
    __typeof__(&PyErr_Occurred) Err_Occurred;
    __typeof__(&PyErr_Fetch) Err_Fetch;
    __typeof__(&PyErr_NormalizeException) Err_NormalizeException;
    __typeof__(&PyErr_Clear) Err_Clear;
    PyObject *None;                       /* _Py_NoneStruct */
    /* optional: NULL where the running Python lacks them */
    PyObject *(*Vectorcall)(PyObject *, PyObject *const *, size_t, PyObject *); /* stable from 3.12 */
    int (*IsFinalizing)(void);            /* Py_IsFinalizing (3.13) or _Py_IsFinalizing */
    int minor;                            /* 3.<minor> of the running interpreter */
} PythonApi;

extern PythonApi py;

/* ------------------------------------------------------------------ what the FMU records */
#define CF_MAX_PATHS 8

/* resources/cruisefmu_python.txt, written by cruisefmu/fmu_build/build.py */
typedef struct {
    char file[PATH_MAX + 64];
    char resources[PATH_MAX];
    char version[16];                     /* major.minor of the carried CPython */
    char libpython[PATH_MAX];             /* absolute (resolved against resources/) */
    char stdlib[CF_MAX_PATHS][PATH_MAX];  /* the carried zip and lib-dynload, absolute */
    char extra[CF_MAX_PATHS][PATH_MAX];   /* the build machine's paths for `needs`, used if there */
    int n_stdlib, n_extra;
    char needs[256];                      /* packages beyond the standard library, space-separated */
    char module[256], cls[256], guid[128];
    char *preload;                        /* module names, '\n'-separated (malloc'd) */
} Record;

/* 0, or -1 with err set */
int cf_read_record(const char *resources, Record *r, char *err, size_t errsize);
void cf_free_record(Record *r);

/* Make the C-API usable: join the interpreter of the process, else start the one
 * the FMU carries (once per process, whichever copy of the runtime comes first).
 * 0, or -1 with err set. Thread-safe. */
int cf_ensure_python(const Record *r, char *err, size_t errsize);

/* 1 once the C-API is resolved and the interpreter may be entered */
int cf_python_usable(void);

/* start.c: initialize the loaded libpython `handle` (of the build's version) isolated,
 * with module search path `paths` (n entries) and home `home`; returns with the GIL
 * held by this thread. 0, or -1 with err set. */
int cf_start_interpreter(void *handle, const char *home, const char *const *paths, int n,
                         char *err, size_t errsize);

/* live.c: the instances made and not yet freed (thread-safe). cf_live_add: 0, or -1 out of
 * memory; cf_live_remove: 1 if p was live (it is not any more), else 0; cf_live: 1 if live. */
int cf_live_add(const void *p);
int cf_live_remove(const void *p);
int cf_live(const void *p);

/* ------------------------------------------------------------------ small helpers */
void cf_copy(char *dst, size_t size, const char *src);
int cf_is_file(const char *path);
int cf_is_dir(const char *path);

/* ------------------------------------------------------------------ an instance (instance.c) */
/* the status of a call: the values of fmi2Status and of fmi3Status */
typedef enum { CF_OK = 0, CF_WARNING = 1, CF_DISCARD = 2, CF_ERROR = 3, CF_FATAL = 4 } cf_status;

typedef struct Instance Instance;
/* the host's logger, as the API's file calls it (text: one line, not a format) */
typedef void (*cf_logger)(const Instance *in, cf_status status, const char *category,
                          const char *text);

struct Instance {
    char *name, *resources;
    const char *interface;                /* "coSimulation" or "modelExchange": the slave's fmu_type */
    const char *version;                  /* "2.0" or "3.0": the slave's fmi_version */
    cf_logger log;                        /* set by the API's file */
    void *host;                           /* the API's copy of the host's callbacks (malloc'd) */
    int logging_on, visible;
    int errors_always;                    /* FMI 2.0: errors reach the logger with logging off */
    char **categories;                    /* none: every category; else those on (or, with */
    size_t n_categories;                  /* `excluded`, those off) */
    int excluded;
    Record rec;
    PyObject *cls, *slave, *queue, *get_real, *set_real, *do_step, *check_call;
    PyObject *strings;                    /* the bytes behind the pointers a string getter returned */
    double last_successful_time;          /* Co-Simulation bookkeeping (fmi2_cs.c) */
    cf_status last_step_status;
    int wants_to_terminate;
};

/* A new instance whose slave is made (fmu_type `interface`, fmi_version `version`: "2.0"
 * or "3.0") and registered live, or NULL with err set (one line). resource_uri: a file://
 * URI or an absolute path of resources/ (NULL or not a folder: beside the binary); guid:
 * the GUID or instantiation token. `host` becomes the instance's: freed with it, or at once
 * when this fails. */
Instance *cf_instance_new(const char *name, const char *interface, const char *version,
                          const char *resource_uri, const char *guid, cf_logger log, void *host,
                          int visible, int logging_on, char *err, size_t errsize);
Instance *cf_live_instance(void *c);          /* c if this copy made it and has not freed it */
void cf_instance_free(Instance *in);          /* unregistered, its slave dropped, freed */
cf_status cf_instance_reset(Instance *in, const char *call_name); /* a fresh slave */
/* the logging switch and categories; CF_ERROR out of memory (nothing changed). FMI 2.0's
 * fmi2SetDebugLogging: the categories given are those on (none: every one). */
cf_status cf_set_logging(Instance *in, int logging_on, size_t n, const char *const categories[]);
/* FMI 3.0's fmi3SetDebugLogging: n 0 switches every category; else the categories given
 * are switched on or off, the others left as they are. CF_ERROR out of memory. */
cf_status cf_switch_logging(Instance *in, int on, size_t n, const char *const categories[]);

/* ------------------------------------------------------------------ calling the slave (slave.c) */
const char *cf_category_of(cf_status s);
/* to the host's logger if the category is on (errors always), printf-formatted */
__attribute__((format(printf, 4, 5)))
void cf_log(const Instance *in, cf_status status, const char *category, const char *fmt, ...);
void cf_decref(PyObject *o);
PyObject *cf_call(PyObject *f, PyObject *a, PyObject *b); /* f(a) or f(a, b); b may be NULL */
int cf_utf8_of(PyObject *str, char *dst, size_t size);   /* 0, or -1 with an exception */
cf_status cf_take_exception(char *dst, size_t size);     /* the pending one, cleared */
void cf_drain_log(Instance *in);                          /* the slave's queued messages */
cf_status cf_failed(Instance *in, const char *call_name); /* after a failed call: logged */
cf_status cf_null_argument(Instance *in, const char *call_name, const char *what);
/* the GIL for a call on the slave: 0, or -1 (logged) when the instance has no slave */
int cf_enter(Instance *in, PyGILState_STATE *gil);
cf_status cf_leave(Instance *in, PyGILState_STATE gil, cf_status s);
cf_status cf_check(Instance *in, const char *call_name);   /* slave.check_call, with the GIL */
cf_status cf_checked(Instance *in, const char *call_name); /* the same, taking the GIL */
/* a call this FMU does not provide: check_call first, then `status` with `why` logged */
cf_status cf_unsupported(Instance *in, const char *call_name, cf_status status, const char *why);
/* slave.method(a, b, c) (NULL-terminated; with the GIL), its result dropped */
cf_status cf_call_method(Instance *in, const char *call_name, const char *method, PyObject *a,
                         PyObject *b, PyObject *c);
/* slave.method() with the GIL taken and released */
cf_status cf_plain_call(Instance *in, const char *call_name, const char *method);
/* slave.method(n) -> n floats into out; slave.method([x...]): both take the GIL */
cf_status cf_get_reals(Instance *in, const char *call_name, const char *method, double out[],
                       size_t n);
cf_status cf_set_reals(Instance *in, const char *call_name, const char *method, const double x[],
                       size_t n);
/* slave.method(x) with a float, taking the GIL */
cf_status cf_call_real(Instance *in, const char *call_name, const char *method, double x);

/* values: C arrays of the FMI types to and from Python: value references (fmi2ValueReference,
 * fmi3ValueReference), double (fmi2Real, fmi3Float64), int (fmi2Integer, fmi2Boolean,
 * fmi3Int32), strings; FMI 3.0's bool Boolean has no converter (these FMUs have none) */
typedef PyObject *(*cf_to_python)(const void *values, size_t i);
typedef int (*cf_from_python)(PyObject *item, void *out, size_t i);
PyObject *cf_from_vr(const void *v, size_t i);      /* unsigned int */
PyObject *cf_from_real(const void *v, size_t i);    /* double */
PyObject *cf_from_integer(const void *v, size_t i); /* int */
PyObject *cf_from_boolean(const void *v, size_t i); /* int, 0 false */
PyObject *cf_from_string(const void *v, size_t i);  /* const char *, NULL as "" */
int cf_to_real(PyObject *item, void *out, size_t i);
int cf_to_integer(PyObject *item, void *out, size_t i);
int cf_to_boolean(PyObject *item, void *out, size_t i);
PyObject *cf_value_list(const void *values, size_t n, cf_to_python convert); /* new list or NULL */
/* get_<kind>(vrs) into out / set_<kind>(vrs, values), with the GIL; cached: the bound
 * method if the instance keeps it, else NULL and the name looked up */
cf_status cf_get_values(Instance *in, const char *call_name, PyObject *cached, const char *name,
                        const unsigned int vr[], size_t nvr, void *out, cf_from_python convert);
cf_status cf_set_values(Instance *in, const char *call_name, PyObject *cached, const char *name,
                        const unsigned int vr[], size_t nvr, const void *values,
                        cf_to_python convert);

/* ------------------------------------------------------------------ the FMI functions' shapes (calls.c) */
/* c's instance, or NULL with *status: CF_ERROR for a component that is not live (not
 * logged), the logged error of an array NULL though n > 0 */
Instance *cf_instance_for(void *c, const char *call_name, const void *array, size_t n,
                          const char *what, cf_status *status);
cf_status cf_plain(void *c, const char *call_name, const char *method);  /* slave.method() */
/* slave.method(n) -> n floats into out; slave.method([x...]); slave.method(x) */
cf_status cf_get_array(void *c, const char *call_name, const char *method, double out[], size_t n,
                       const char *what);
cf_status cf_set_array(void *c, const char *call_name, const char *method, const double x[],
                       size_t n, const char *what);
cf_status cf_real_call(void *c, const char *call_name, const char *method, double x);
/* a call this FMU does not provide: check_call, then CF_ERROR with `why` logged */
cf_status cf_refuse(void *c, const char *call_name, const char *why);
/* The checks of every getter and setter: the instance to go on with, or NULL when the
 * answer is *status (nvr 0: CF_OK, nothing to do; vr or values NULL: logged). */
Instance *cf_variables_instance(void *c, const char *call_name, const void *vr, size_t nvr,
                                const void *values, cf_status *status);
/* get_<kind>(vrs) into out / set_<kind>(vrs, values) with the checks of every getter and
 * setter (nvr 0 does nothing; real: the instance's cached get_real/set_real) */
cf_status cf_get_variables(void *c, const char *call_name, int real, const char *method,
                           const unsigned int vr[], size_t nvr, void *out, cf_from_python convert);
cf_status cf_set_variables(void *c, const char *call_name, int real, const char *method,
                           const unsigned int vr[], size_t nvr, const void *values,
                           cf_to_python convert);
PyObject *cf_optional_float(int defined, double value); /* a float, or None: new reference */
/* slave.method(arguments) -> a tuple whose items go into pointers. The variable arguments
 * are first the arguments, one per letter of `args` ('b' an int passed as a bool, 'd' a
 * double; at most 3), then the pointers, one per letter of `kinds` ('b' int *, truth;
 * 'd' double *; 'z' size_t *). Takes the GIL. */
cf_status cf_results_call(Instance *in, const char *call_name, const char *method, const char *args,
                          const char *kinds, ...);
/* fmi2/fmi3CompletedIntegratorStep: the two output pointers checked (NULL: the logged
 * error), then slave.completed_integrator_step(no_set) into *enter, *terminate */
cf_status cf_completed_step(void *c, const char *call_name, int no_set, const void *enter_event,
                            const void *terminate_simulation, int *enter, int *terminate);

/* ------------------------------------------------------------------ FMU states (fmu_state.c) */
/* An FMU state is an opaque pointer to the runtime's State; a state passed in to be
 * written is overwritten (FMI 2.0, 2.1.8). Each takes the component (CF_ERROR, not logged,
 * for one that is not live), the GIL, and asks check_call. */
cf_status cf_get_state(void *c, const char *call_name, void **state);
cf_status cf_set_state(void *c, const char *call_name, void *state);
cf_status cf_free_state(void *c, const char *call_name, void **state);
cf_status cf_state_size(void *c, const char *call_name, void *state, size_t *size);
cf_status cf_serialize_state(void *c, const char *call_name, void *state, char *out, size_t size);
cf_status cf_deserialize_state(void *c, const char *call_name, const char *data, size_t size,
                               void **state);

#endif

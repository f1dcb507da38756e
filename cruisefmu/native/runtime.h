/* cruisefmu's FMI 2.0 runtime: the internal header shared by its three files.
 *
 *   embed.c  finding, joining or starting CPython; the process-wide start lock
 *   start.c  starting the CPython the FMU carries (the only file that uses the
 *            version-specific PyConfig API; the carried Python is the build's)
 *   fmi2.c   the FMI 2.0 Co-Simulation functions, calling the pythonfmu slave
 *
 * embed.c and fmi2.c are compiled against the stable ABI of CPython 3.9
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

#include "fmi2Functions.h"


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

#endif

/* cruisefmu runtime: FMU states and their serialization, for every FMI version (runtime.h).
 *
 * An FMU state is a State the runtime allocates: the slave's state object
 * (slave._get_fmu_state(), which the slave checks field by field when it is set again)
 * and its serialization once asked for (slave._fmu_state_to_bytes). Deserializing asks
 * slave._fmu_state_from_bytes, which checks it too. A pointer that is not a State of this
 * runtime is refused without being read beyond its magic number.
 */
#include "runtime.h"

#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#define STATE_MAGIC 0x43465354u
typedef struct {
    uint32_t magic;
    PyObject *value, *bytes; /* the slave's state; its serialization, once asked for */
} State;

static State *state_of(Instance *in, const char *call_name, void *s)
{
    State *st = s;
    if (!st || st->magic != STATE_MAGIC) {
        cf_log(in, CF_ERROR, "logStatusError", "%s: %s: not an FMU state of this FMU", in->name,
               call_name);
        return NULL;
    }
    return st;
}

static void drop_state(State *st)
{
    st->magic = 0;
    cf_decref(st->value);
    cf_decref(st->bytes);
    free(st);
}

/* *state = a new state holding value (a new reference, or NULL after a failed call); a
 * state passed in is overwritten (FMI 2.0, 2.1.8). With the GIL. */
static cf_status store_state(Instance *in, const char *call_name, PyObject *value, void **state)
{
    if (!value)
        return cf_failed(in, call_name);
    State *st = calloc(1, sizeof *st);
    if (!st) {
        cf_decref(value);
        cf_log(in, CF_ERROR, "logStatusError", "%s: %s: out of memory", in->name, call_name);
        return CF_ERROR;
    }
    st->magic = STATE_MAGIC;
    st->value = value;
    State *old = *state;
    if (old && old->magic == STATE_MAGIC)
        drop_state(old);
    *state = st;
    return CF_OK;
}

/* the worse of two statuses */
static cf_status worse(cf_status a, cf_status b)
{
    return a > b ? a : b;
}

static cf_status get_state(Instance *in, const char *call_name, void **state)
{
    PyGILState_STATE gil;
    if (!state)
        return cf_null_argument(in, call_name, "FMUstate");
    if (cf_enter(in, &gil) != 0)
        return CF_ERROR;
    cf_status s = cf_check(in, call_name);
    if (s <= CF_WARNING) {
        PyObject *f = py.Object_GetAttrString(in->slave, "_get_fmu_state");
        PyObject *value = f ? py.Object_CallObject(f, NULL) : NULL;
        cf_decref(f);
        s = worse(s, store_state(in, call_name, value, state));
    }
    return cf_leave(in, gil, s);
}

static cf_status free_state(Instance *in, const char *call_name, void **state)
{
    PyGILState_STATE gil;
    if (!state || !*state)
        return CF_OK;
    State *st = state_of(in, call_name, *state);
    if (!st || cf_enter(in, &gil) != 0)
        return CF_ERROR;
    cf_status s = cf_check(in, call_name);
    if (s <= CF_WARNING) {
        drop_state(st);
        *state = NULL;
    }
    return cf_leave(in, gil, s);
}

/* The slave's serialization of st (kept in st->bytes) as *data, *n; with the GIL. */
static cf_status serialized(Instance *in, const char *call_name, State *st, char **data, Py_ssize_t *n)
{
    if (!st->bytes) {
        PyObject *f = py.Object_GetAttrString(in->slave, "_fmu_state_to_bytes");
        st->bytes = f ? cf_call(f, st->value, NULL) : NULL;
        cf_decref(f);
    }
    if (!st->bytes || py.Bytes_AsStringAndSize(st->bytes, data, n) != 0) {
        cf_decref(st->bytes);
        st->bytes = NULL;
        return cf_failed(in, call_name);
    }
    return CF_OK;
}

/* state_of, the GIL, check_call, then with data NULL slave._set_fmu_state(the state), else the
 * state's serialization as *data, *n (valid while the state lives: its bytes are kept in
 * the State). */
static cf_status state_call(Instance *in, const char *call_name, void *state, char **data,
                            Py_ssize_t *n)
{
    PyGILState_STATE gil;
    State *st = state_of(in, call_name, state);
    if (!st || cf_enter(in, &gil) != 0)
        return CF_ERROR;
    cf_status s = cf_check(in, call_name);
    if (s <= CF_WARNING)
        s = worse(s, data ? serialized(in, call_name, st, data, n)
                          : cf_call_method(in, call_name, "_set_fmu_state", st->value, NULL, NULL));
    return cf_leave(in, gil, s);
}

static cf_status set_state(Instance *in, const char *call_name, void *state)
{
    return state_call(in, call_name, state, NULL, NULL);
}

static cf_status state_size(Instance *in, const char *call_name, void *state, size_t *size)
{
    char *data;
    Py_ssize_t n;
    if (!size)
        return cf_null_argument(in, call_name, "size");
    cf_status s = state_call(in, call_name, state, &data, &n);
    if (s <= CF_WARNING)
        *size = (size_t)n;
    return s;
}

static cf_status serialize_state(Instance *in, const char *call_name, void *state, char *out,
                                 size_t size)
{
    char *data;
    Py_ssize_t n;
    if (!out && size)
        return cf_null_argument(in, call_name, "serializedState");
    cf_status s = state_call(in, call_name, state, &data, &n);
    if (s <= CF_WARNING && (size_t)n != size) {
        cf_log(in, CF_ERROR, "logStatusError", "%s: %s: size %zu, the state has %zd bytes "
               "(the serialized state's size)", in->name, call_name, size, n);
        return CF_ERROR;
    }
    if (s <= CF_WARNING)
        memcpy(out, data, size);
    return s;
}

static cf_status deserialize_state(Instance *in, const char *call_name, const char *data,
                                   size_t size, void **state)
{
    PyGILState_STATE gil;
    if (!state || (!data && size))
        return cf_null_argument(in, call_name, !state ? "FMUstate" : "serializedState");
    if (cf_enter(in, &gil) != 0)
        return CF_ERROR;
    cf_status s = cf_check(in, call_name);
    if (s <= CF_WARNING) {
        PyObject *bytes = py.Bytes_FromStringAndSize(data, (Py_ssize_t)size);
        PyObject *f = bytes ? py.Object_GetAttrString(in->slave, "_fmu_state_from_bytes") : NULL;
        PyObject *value = f ? cf_call(f, bytes, NULL) : NULL;
        cf_decref(f);
        cf_decref(bytes);
        s = worse(s, store_state(in, call_name, value, state));
    }
    return cf_leave(in, gil, s);
}

/* ------------------------------------------------------------------ the FMI functions */
cf_status cf_get_state(void *c, const char *call_name, void **state)
{
    Instance *in = cf_live_instance(c);
    return in ? get_state(in, call_name, state) : CF_ERROR;
}

cf_status cf_set_state(void *c, const char *call_name, void *state)
{
    Instance *in = cf_live_instance(c);
    return in ? set_state(in, call_name, state) : CF_ERROR;
}

cf_status cf_free_state(void *c, const char *call_name, void **state)
{
    Instance *in = cf_live_instance(c);
    return in ? free_state(in, call_name, state) : CF_ERROR;
}

cf_status cf_state_size(void *c, const char *call_name, void *state, size_t *size)
{
    Instance *in = cf_live_instance(c);
    return in ? state_size(in, call_name, state, size) : CF_ERROR;
}

cf_status cf_serialize_state(void *c, const char *call_name, void *state, char *out, size_t size)
{
    Instance *in = cf_live_instance(c);
    return in ? serialize_state(in, call_name, state, out, size) : CF_ERROR;
}

cf_status cf_deserialize_state(void *c, const char *call_name, const char *data, size_t size,
                               void **state)
{
    Instance *in = cf_live_instance(c);
    return in ? deserialize_state(in, call_name, data, size, state) : CF_ERROR;
}

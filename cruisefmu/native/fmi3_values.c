/* cruisefmu runtime: the FMI 3.0 getters and setters of every value type (see runtime.h
 * and fmi3.c).
 *
 * Every variable of these FMUs is a scalar Float64: fmi3GetFloat64 and fmi3SetFloat64 are
 * FMI 2.0's fmi2GetReal and fmi2SetReal (the slave's get_real and set_real: outputs
 * computed on demand, every value reference and value checked before any is written),
 * with nValues equal to the number of value references. The getters and setters of the
 * other types have nothing to do for no value reference, and otherwise the slave refuses
 * them (after its state check), naming the first value reference (other_type).
 */
#include "runtime.h"

#include "fmi3Functions.h"

_Static_assert(sizeof(fmi3ValueReference) == sizeof(unsigned int)
               && sizeof(fmi3Float64) == sizeof(double),
               "slave.c converts FMI 3.0's value references and Float64");

/* a call on scalars whose nValues is not its number of value references: CF_ERROR logged */
static fmi3Status not_scalars(fmi3Instance instance, const char *call_name, size_t nvr,
                              size_t n_values)
{
    Instance *in = cf_live_instance(instance);
    if (in)
        cf_log(in, CF_ERROR, "logStatusError", "%s: %s: nValues=%zu for %zu value references "
               "(every variable of this FMU is a scalar)", in->name, call_name, n_values, nvr);
    return fmi3Error;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues)
{
    if (nValues != nValueReferences)
        return not_scalars(instance, "fmi3GetFloat64", nValueReferences, nValues);
    return (fmi3Status)cf_get_variables(instance, "fmi3GetFloat64", 1, "get_real", valueReferences,
                                        nValueReferences, values, cf_to_real);
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues)
{
    if (nValues != nValueReferences)
        return not_scalars(instance, "fmi3SetFloat64", nValueReferences, nValues);
    return (fmi3Status)cf_set_variables(instance, "fmi3SetFloat64", 1, "set_real", valueReferences,
                                        nValueReferences, values, cf_from_real);
}

/* fmi3Get/Set of `type`, which no variable has: CF_OK for no value reference, else the
 * slave's refusal */
static fmi3Status other(fmi3Instance instance, const char *call_name, const char *type,
                        const fmi3ValueReference vr[], size_t nvr)
{
    cf_status s;
    PyGILState_STATE gil;
    Instance *in = cf_instance_for(instance, call_name, vr, nvr, "valueReferences", &s);
    if (!in || nvr == 0)
        return (fmi3Status)s;
    if (cf_enter(in, &gil) != 0)
        return fmi3Error;
    PyObject *name = py.Unicode_FromString(call_name), *kind = py.Unicode_FromString(type);
    PyObject *vrs = cf_value_list(vr, nvr, cf_from_vr);
    s = name && kind && vrs ? cf_call_method(in, call_name, "other_type", name, kind, vrs)
                            : cf_failed(in, call_name);
    cf_decref(name);
    cf_decref(kind);
    cf_decref(vrs);
    return (fmi3Status)cf_leave(in, gil, s);
}

fmi3Status fmi3GetFloat32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float32 values[], size_t nValues)
{
    (void)values, (void)nValues;
    return other(instance, "fmi3GetFloat32", "Float32", valueReferences, nValueReferences);
}

fmi3Status fmi3SetFloat32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float32 values[], size_t nValues)
{
    (void)values, (void)nValues;
    return other(instance, "fmi3SetFloat32", "Float32", valueReferences, nValueReferences);
}

fmi3Status fmi3GetInt8(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                       size_t nValueReferences, fmi3Int8 values[], size_t nValues)
{
    (void)values, (void)nValues;
    return other(instance, "fmi3GetInt8", "Int8", valueReferences, nValueReferences);
}

fmi3Status fmi3SetInt8(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                       size_t nValueReferences, const fmi3Int8 values[], size_t nValues)
{
    (void)values, (void)nValues;
    return other(instance, "fmi3SetInt8", "Int8", valueReferences, nValueReferences);
}

fmi3Status fmi3GetUInt8(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3UInt8 values[], size_t nValues)
{
    (void)values, (void)nValues;
    return other(instance, "fmi3GetUInt8", "UInt8", valueReferences, nValueReferences);
}

fmi3Status fmi3SetUInt8(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3UInt8 values[], size_t nValues)
{
    (void)values, (void)nValues;
    return other(instance, "fmi3SetUInt8", "UInt8", valueReferences, nValueReferences);
}

fmi3Status fmi3GetInt16(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Int16 values[], size_t nValues)
{
    (void)values, (void)nValues;
    return other(instance, "fmi3GetInt16", "Int16", valueReferences, nValueReferences);
}

fmi3Status fmi3SetInt16(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Int16 values[], size_t nValues)
{
    (void)values, (void)nValues;
    return other(instance, "fmi3SetInt16", "Int16", valueReferences, nValueReferences);
}

fmi3Status fmi3GetUInt16(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, fmi3UInt16 values[], size_t nValues)
{
    (void)values, (void)nValues;
    return other(instance, "fmi3GetUInt16", "UInt16", valueReferences, nValueReferences);
}

fmi3Status fmi3SetUInt16(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, const fmi3UInt16 values[], size_t nValues)
{
    (void)values, (void)nValues;
    return other(instance, "fmi3SetUInt16", "UInt16", valueReferences, nValueReferences);
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Int32 values[], size_t nValues)
{
    (void)values, (void)nValues;
    return other(instance, "fmi3GetInt32", "Int32", valueReferences, nValueReferences);
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Int32 values[], size_t nValues)
{
    (void)values, (void)nValues;
    return other(instance, "fmi3SetInt32", "Int32", valueReferences, nValueReferences);
}

fmi3Status fmi3GetUInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, fmi3UInt32 values[], size_t nValues)
{
    (void)values, (void)nValues;
    return other(instance, "fmi3GetUInt32", "UInt32", valueReferences, nValueReferences);
}

fmi3Status fmi3SetUInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, const fmi3UInt32 values[], size_t nValues)
{
    (void)values, (void)nValues;
    return other(instance, "fmi3SetUInt32", "UInt32", valueReferences, nValueReferences);
}

fmi3Status fmi3GetInt64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Int64 values[], size_t nValues)
{
    (void)values, (void)nValues;
    return other(instance, "fmi3GetInt64", "Int64", valueReferences, nValueReferences);
}

fmi3Status fmi3SetInt64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Int64 values[], size_t nValues)
{
    (void)values, (void)nValues;
    return other(instance, "fmi3SetInt64", "Int64", valueReferences, nValueReferences);
}

fmi3Status fmi3GetUInt64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, fmi3UInt64 values[], size_t nValues)
{
    (void)values, (void)nValues;
    return other(instance, "fmi3GetUInt64", "UInt64", valueReferences, nValueReferences);
}

fmi3Status fmi3SetUInt64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, const fmi3UInt64 values[], size_t nValues)
{
    (void)values, (void)nValues;
    return other(instance, "fmi3SetUInt64", "UInt64", valueReferences, nValueReferences);
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Boolean values[], size_t nValues)
{
    (void)values, (void)nValues;
    return other(instance, "fmi3GetBoolean", "Boolean", valueReferences, nValueReferences);
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Boolean values[], size_t nValues)
{
    (void)values, (void)nValues;
    return other(instance, "fmi3SetBoolean", "Boolean", valueReferences, nValueReferences);
}

fmi3Status fmi3GetString(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, fmi3String values[], size_t nValues)
{
    (void)values, (void)nValues;
    return other(instance, "fmi3GetString", "String", valueReferences, nValueReferences);
}

fmi3Status fmi3SetString(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, const fmi3String values[], size_t nValues)
{
    (void)values, (void)nValues;
    return other(instance, "fmi3SetString", "String", valueReferences, nValueReferences);
}

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, size_t valueSizes[], fmi3Binary values[],
                         size_t nValues)
{
    (void)valueSizes, (void)values, (void)nValues;
    return other(instance, "fmi3GetBinary", "Binary", valueReferences, nValueReferences);
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues)
{
    (void)valueSizes, (void)values, (void)nValues;
    return other(instance, "fmi3SetBinary", "Binary", valueReferences, nValueReferences);
}

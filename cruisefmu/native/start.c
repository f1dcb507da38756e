/* cruisefmu runtime: starting the CPython an FMU carries (see runtime.h).
 *
 * The only file compiled against the full C-API of the build's Python: the
 * PyConfig structures differ between minor versions, so this code runs only
 * on a libpython of the build's version (embed.c checks it). Called once per
 * process, under the process-wide start lock.
 */
#define CRUISEFMU_FULL_API
#include "runtime.h"

#include <dlfcn.h>
#include <stdio.h>
#include <string.h>

typedef struct {
    __typeof__(&PyPreConfig_InitIsolatedConfig) PreConfig_InitIsolatedConfig;
    __typeof__(&Py_PreInitialize) PreInitialize;
    __typeof__(&PyConfig_InitIsolatedConfig) Config_InitIsolatedConfig;
    __typeof__(&PyConfig_SetBytesString) Config_SetBytesString;
    __typeof__(&PyConfig_Clear) Config_Clear;
    __typeof__(&PyWideStringList_Append) WideStringList_Append;
    __typeof__(&Py_InitializeFromConfig) InitializeFromConfig;
    __typeof__(&PyStatus_Exception) Status_Exception;
    __typeof__(&Py_DecodeLocale) DecodeLocale;
    __typeof__(&PyMem_RawFree) Mem_RawFree;
} StartApi;

static int resolve(void *handle, StartApi *api, char *err, size_t errsize)
{
    const struct {
        const char *name;
        void **slot;
    } table[] = {
        {"PyPreConfig_InitIsolatedConfig", (void **)&api->PreConfig_InitIsolatedConfig},
        {"Py_PreInitialize", (void **)&api->PreInitialize},
        {"PyConfig_InitIsolatedConfig", (void **)&api->Config_InitIsolatedConfig},
        {"PyConfig_SetBytesString", (void **)&api->Config_SetBytesString},
        {"PyConfig_Clear", (void **)&api->Config_Clear},
        {"PyWideStringList_Append", (void **)&api->WideStringList_Append},
        {"Py_InitializeFromConfig", (void **)&api->InitializeFromConfig},
        {"PyStatus_Exception", (void **)&api->Status_Exception},
        {"Py_DecodeLocale", (void **)&api->DecodeLocale},
        {"PyMem_RawFree", (void **)&api->Mem_RawFree},
    };
    for (size_t i = 0; i < sizeof table / sizeof table[0]; i++) {
        *table[i].slot = dlsym(handle, table[i].name);
        if (!*table[i].slot) {
            snprintf(err, errsize, "the libpython to start has no %s", table[i].name);
            return -1;
        }
    }
    return 0;
}

static void status_text(char *err, size_t errsize, const char *what, PyStatus st)
{
    snprintf(err, errsize, "%s: %s%s%s", what, st.func ? st.func : "", st.func ? ": " : "",
             st.err_msg ? st.err_msg : "?");
}

int cf_start_interpreter(void *handle, const char *home, const char *const *paths, int n,
                         char *err, size_t errsize)
{
    StartApi api;
    if (resolve(handle, &api, err, errsize) != 0)
        return -1;
    PyPreConfig pre;
    api.PreConfig_InitIsolatedConfig(&pre); /* no environment, no locale change */
    pre.utf8_mode = 1;                      /* paths are UTF-8 whatever the host's locale */
    PyStatus st = api.PreInitialize(&pre);
    if (api.Status_Exception(st)) {
        status_text(err, errsize, "Python pre-initialization failed", st);
        return -1;
    }
    PyConfig config;
    api.Config_InitIsolatedConfig(&config); /* isolated: no PYTHON* variables, no user site */
    config.install_signal_handlers = 0;     /* SIGINT etc. stay the host's */
    config.site_import = 0;                 /* exactly the search path below */
    config.user_site_directory = 0;
    config.write_bytecode = 0;              /* nothing written into the FMU's folder */
    config.pathconfig_warnings = 0;
    config.parse_argv = 0;
#if PY_VERSION_HEX >= 0x030B0000
    config.use_frozen_modules = 1;          /* os, io, codecs ... from the library itself */
#endif
    config.module_search_paths_set = 1;
    st = api.Config_SetBytesString(&config, &config.home, home);
    for (int i = 0; !api.Status_Exception(st) && i < n; i++) {
        wchar_t *w = api.DecodeLocale(paths[i], NULL);
        if (!w) {
            snprintf(err, errsize, "cannot decode the path %s", paths[i]);
            api.Config_Clear(&config);
            return -1;
        }
        st = api.WideStringList_Append(&config.module_search_paths, w);
        api.Mem_RawFree(w);
    }
    if (!api.Status_Exception(st))
        st = api.InitializeFromConfig(&config);
    api.Config_Clear(&config);
    if (api.Status_Exception(st)) {
        char what[PATH_MAX + 64];
        snprintf(what, sizeof what, "Python initialization failed (home %s)", home);
        status_text(err, errsize, what, st);
        return -1;
    }
    return 0;
}

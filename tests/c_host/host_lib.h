/* What every plain C test host shares, whatever its FMI version (fmi2_host.h, fmi3_host.h):
 * the FMU's library opened and its functions looked up, a failure ending the host with exit
 * status 2 and one line on stderr. */
#ifndef CRUISEFMU_TEST_HOST_LIB_H
#define CRUISEFMU_TEST_HOST_LIB_H

#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>

/* the function `name` of an FMU's library; a missing one ends the host (exit status 2) */
static inline void *host_symbol(void *lib, const char *host, const char *name)
{
    void *f = dlsym(lib, name);
    if (!f) {
        fprintf(stderr, "%s: missing %s: %s\n", host, name, dlerror());
        exit(2);
    }
    return f;
}

/* dlopen UNZIP_DIR/binaries/PLATFORM/MODEL.so (RTLD_LOCAL); failing, the host ends (2) */
static inline void *host_library(const char *dir, const char *platform, const char *model,
                                 const char *host)
{
    char path[4096];
    snprintf(path, sizeof path, "%s/binaries/%s/%s.so", dir, platform, model);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "%s: dlopen failed: %s\n", host, dlerror());
        exit(2);
    }
    return lib;
}

/* the URI of UNZIP_DIR/resources (file://, a space written %20) into uri */
static inline void resource_uri(const char *dir, char *uri, size_t size)
{
    size_t n = (size_t)snprintf(uri, size, "file://");
    for (const char *p = dir; *p && n + 4 < size; p++)
        n += (size_t)(*p == ' ' ? snprintf(uri + n, 4, "%%20") : snprintf(uri + n, 2, "%c", *p));
    snprintf(uri + n, size - n, "/resources");
}

#endif

/* cruisefmu runtime: the instances this copy of the runtime made and has not freed.
 *
 * Every FMI call checks its fmi2Component against them (cf_live), so a call on an
 * instance already freed, or on a pointer that never was one, is refused (fmi2Error;
 * nothing for fmi2FreeInstance) instead of reading freed memory and taking the host down.
 * FMI 2.0 forbids such calls, yet hosts make them: FMI++ 2.1 frees each instance twice
 * (its terminate() and its destructor). A freed address that malloc gives to a later
 * instance is that instance's again: only calls on it are guarded, not its history.
 */
#include "runtime.h"

#include <pthread.h>
#include <stdlib.h>

static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;
static const void **items;
static size_t count, capacity;

int cf_live_add(const void *p)
{
    int ok = 1;
    pthread_mutex_lock(&lock);
    if (count == capacity) {
        size_t grown = capacity ? 2 * capacity : 16;
        const void **more = realloc(items, grown * sizeof *more);
        if (more) {
            items = more;
            capacity = grown;
        } else {
            ok = 0;
        }
    }
    if (ok)
        items[count++] = p;
    pthread_mutex_unlock(&lock);
    return ok ? 0 : -1;
}

int cf_live_remove(const void *p)
{
    int found = 0;
    pthread_mutex_lock(&lock);
    for (size_t i = 0; i < count; i++) {
        if (items[i] == p) {
            items[i] = items[--count];
            found = 1;
            break;
        }
    }
    pthread_mutex_unlock(&lock);
    return found;
}

int cf_live(const void *p)
{
    int found = 0;
    if (!p)
        return 0;
    pthread_mutex_lock(&lock);
    for (size_t i = 0; i < count && !found; i++)
        found = items[i] == p;
    pthread_mutex_unlock(&lock);
    return found;
}

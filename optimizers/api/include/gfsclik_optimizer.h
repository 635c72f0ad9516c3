/*
 * gfsclik_optimizer.h: the gfsclik optimizer plugin ABI, version 1, for plugins written in C,
 * C++ or Zig. It mirrors `gfsclik_optimizer::abi` (optimizers/api/src/abi.rs) field for field;
 * docs/PLUGINS.md is the guide.
 *
 * A plugin is a shared library exporting one function, `gfsclik_optimizer_entry`, that returns a
 * pointer to a static `GfsclikOptimizerVTable`. The host reads the leading `abi_version` alone,
 * refuses the library if it differs from GFSCLIK_OPTIMIZER_ABI_VERSION, and only then reads the
 * rest of the table. Any change to this file's types bumps the version.
 *
 * Ownership:
 *  - `name`, `description` and the string returned by `default_config` are static, owned by the
 *    plugin, valid for the life of the process (the host never unloads a plugin).
 *  - The handle written by `create` is owned by the host until it passes it to `destroy`, exactly
 *    once; the memory behind it is the plugin's.
 *  - The buffer written by `ask` and the string returned by `status_json` are owned by the plugin
 *    and must stay valid until the next call on the same handle; the host copies them.
 *  - Everything the host passes in (`vars`, `config_json`, `fitness`) is owned by the host and
 *    valid only during the call: copy what you keep.
 *  - The string returned by `last_error` is owned by the plugin, per thread (use thread-local
 *    storage), valid until the next call into the plugin on that thread.
 *
 * Threading: `default_config`, `create` and `last_error` may be called from any thread. One
 * handle is called from one thread at a time, but possibly from different threads over its life.
 * The plugin never calls the host; evaluating candidates is the host's job.
 *
 * Errors: functions returning int32_t return a GFSCLIK_STATUS_* code; on failure the plugin sets
 * the message read by `last_error`. Never let a C++ exception or a longjmp cross this boundary:
 * catch it and return GFSCLIK_STATUS_PANIC. After GFSCLIK_STATUS_PANIC the host only destroys
 * the handle.
 */
#ifndef GFSCLIK_OPTIMIZER_H
#define GFSCLIK_OPTIMIZER_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define GFSCLIK_OPTIMIZER_ABI_VERSION 1u
#define GFSCLIK_OPTIMIZER_ENTRY_SYMBOL "gfsclik_optimizer_entry"

/* Status codes. */
#define GFSCLIK_STATUS_OK 0
#define GFSCLIK_STATUS_INVALID_CONFIG 1 /* create only: bad configuration JSON or field */
#define GFSCLIK_STATUS_ERROR 2          /* any other failure */
#define GFSCLIK_STATUS_PANIC 3          /* a crash was caught (panic, C++ exception) */

/* GfsclikVariable.kind */
#define GFSCLIK_VARIABLE_REAL 0u
#define GFSCLIK_VARIABLE_INTEGER 1u /* bounds are integral doubles; candidates must be integral */

/* One variable of the search space: candidates must satisfy lower <= x <= upper. */
typedef struct GfsclikVariable {
    uint32_t kind;
    double lower;
    double upper;
} GfsclikVariable;

/* The function table. Every function pointer must be non-NULL. `h` is a handle from `create`. */
typedef struct GfsclikOptimizerVTable {
    /* Must be first and equal GFSCLIK_OPTIMIZER_ABI_VERSION. */
    uint32_t abi_version;
    /* Static, NUL-terminated UTF-8, non-empty: the name users select the optimizer by. */
    const char *name;
    /* Static, NUL-terminated UTF-8, non-empty: a one-line description. */
    const char *description;
    /* The default configuration: a static NUL-terminated UTF-8 JSON object with every field.
     * NULL on failure (message in last_error). */
    const char *(*default_config)(void);
    /* Create an optimizer over the `n` variables at `vars` (host-owned, valid during the call),
     * with `seed` (the only source of randomness) and the NUL-terminated UTF-8 JSON object
     * `config_json` (an empty string means defaults). On GFSCLIK_STATUS_OK writes a non-NULL
     * handle to `*out`; the host owns it until `destroy`. Returns
     * GFSCLIK_STATUS_INVALID_CONFIG for a bad configuration. */
    int32_t (*create)(const GfsclikVariable *vars, size_t n, uint64_t seed,
                      const char *config_json, void **out);
    /* The next batch: writes the candidate count to `*out_count` and a pointer to
     * count * n doubles, row-major (candidate i, variable j at [i * n + j]), to `*out_values`.
     * The buffer is owned by the plugin and valid until the next call on `h`. A count of 0 means
     * the optimizer has finished. After a non-empty batch the host calls `tell` before `ask`. */
    int32_t (*ask)(void *h, const double **out_values, size_t *out_count);
    /* The fitness (to minimise) of each candidate of the last ask, in order: `count` equals the
     * last ask's count and every value is finite. `fitness` is host-owned, valid during the call. */
    int32_t (*tell)(void *h, const double *fitness, size_t count);
    /* The optimizer's state as a NUL-terminated UTF-8 JSON object ("{}" if nothing to report),
     * owned by the plugin and valid until the next call on `h`. NULL on failure. */
    const char *(*status_json)(void *h);
    /* Free the handle; called exactly once per handle. */
    void (*destroy)(void *h);
    /* The message of the last failed call on the calling thread ("" if none), owned by the plugin
     * and valid until the next call into the plugin on this thread. */
    const char *(*last_error)(void);
} GfsclikOptimizerVTable;

/* Visibility of the entry symbol when building with -fvisibility=hidden. */
#if defined(_WIN32)
#define GFSCLIK_EXPORT __declspec(dllexport)
#elif defined(__GNUC__)
#define GFSCLIK_EXPORT __attribute__((visibility("default")))
#else
#define GFSCLIK_EXPORT
#endif

/* The one function a plugin exports: returns its static table (never freed), or NULL. */
GFSCLIK_EXPORT const GfsclikOptimizerVTable *gfsclik_optimizer_entry(void);

#ifdef __cplusplus
} /* extern "C" */
#endif

#endif /* GFSCLIK_OPTIMIZER_H */

/* A trivial random-search optimizer plugin written in C against gfsclik_optimizer.h: each ask
 * draws `batch` uniform candidates (integer variables rounded); it finishes after `batches`
 * batches. Configuration: "" or "{}" (defaults) or {"batch": N} with N in 1..=1000.
 *
 * The tests also build it in variants that misbehave on purpose (a study must record each as a
 * failed run and go on; the host must survive each):
 *   -DPLUGIN_NAME='"name"'           its name (default "random_c")
 *   -DVARIANT=N                      a constant in its status, to rebuild the same library
 *                                    differently
 *   -DHANG_IN_ASK                    the first `ask` never returns (sleeps forever)
 *   -DHANG_IN_CREATE                 `create` never returns (sleeps forever)
 *   -DABORT_IN_CREATE                `create` calls abort()
 *   -DABORT_IN_ASK                   the first `ask` calls abort()
 *   -DNULL_STATUS                    `status_json` returns NULL (a failure of the run)
 *   -DRANDOM_C_ABORT_IN_DESTROY      `destroy` calls abort() */
#if defined(HANG_IN_ASK) || defined(HANG_IN_CREATE)
#define _POSIX_C_SOURCE 200809L
#endif
#include "gfsclik_optimizer.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#if defined(HANG_IN_ASK) || defined(HANG_IN_CREATE)
#include <unistd.h>
#endif

#ifndef PLUGIN_NAME
#define PLUGIN_NAME "random_c"
#endif

enum { DEFAULT_BATCH = 4, BATCHES = 10 };

static _Thread_local char last_error_message[256];

static void set_error(const char *message) {
    snprintf(last_error_message, sizeof last_error_message, "%s", message);
}

typedef struct RandomC {
    size_t n;
    GfsclikVariable *vars;
    uint64_t state;
    size_t batch;
    size_t asked;
    double *buffer;
    double best;
    char status[128];
} RandomC;

static uint64_t splitmix64(uint64_t *state) {
    uint64_t z = (*state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

static const char *default_config(void) { return "{\"batch\": 4}"; }

static int parse_config(const char *json, size_t *batch) {
    const char *p = json;
    *batch = DEFAULT_BATCH;
    while (*p == ' ') p++;
    if (*p == '\0' || strcmp(p, "{}") == 0) return 1;
    if (sscanf(p, "{\"batch\": %zu}", batch) == 1 || sscanf(p, "{\"batch\":%zu}", batch) == 1) {
        if (*batch >= 1 && *batch <= 1000) return 1;
        set_error("field `batch` is out of range: expected an integer in 1..=1000");
        return 0;
    }
    set_error("unsupported configuration: expected {} or {\"batch\": N}");
    return 0;
}

static int32_t create(const GfsclikVariable *vars, size_t n, uint64_t seed,
                      const char *config_json, void **out) {
    size_t batch;
    RandomC *r;
    if (out == NULL || config_json == NULL || (vars == NULL && n > 0)) {
        set_error("null argument");
        return GFSCLIK_STATUS_ERROR;
    }
    *out = NULL;
#ifdef HANG_IN_CREATE
    for (;;) sleep(1);
#endif
#ifdef ABORT_IN_CREATE
    abort();
#endif
    if (!parse_config(config_json, &batch)) return GFSCLIK_STATUS_INVALID_CONFIG;
    if (n == 0) {
        set_error("empty search space");
        return GFSCLIK_STATUS_ERROR;
    }
    r = calloc(1, sizeof *r);
    if (r == NULL) {
        set_error("out of memory");
        return GFSCLIK_STATUS_ERROR;
    }
    r->vars = malloc(n * sizeof *vars);
    r->buffer = malloc(batch * n * sizeof(double));
    if (r->vars == NULL || r->buffer == NULL) {
        free(r->vars);
        free(r->buffer);
        free(r);
        set_error("out of memory");
        return GFSCLIK_STATUS_ERROR;
    }
    memcpy(r->vars, vars, n * sizeof *vars); /* the host's array is only lent for the call */
    r->n = n;
    r->state = seed;
    r->batch = batch;
    r->best = INFINITY;
    *out = r;
    return GFSCLIK_STATUS_OK;
}

static int32_t ask(void *h, const double **out_values, size_t *out_count) {
    RandomC *r = h;
    size_t i, j;
    if (r == NULL || out_values == NULL || out_count == NULL) {
        set_error("null argument");
        return GFSCLIK_STATUS_ERROR;
    }
#ifdef HANG_IN_ASK
    for (;;) sleep(1);
#endif
#ifdef ABORT_IN_ASK
    abort();
#endif
    if (r->asked >= BATCHES) {
        *out_values = r->buffer;
        *out_count = 0; /* finished */
        return GFSCLIK_STATUS_OK;
    }
    for (i = 0; i < r->batch; i++) {
        for (j = 0; j < r->n; j++) {
            const GfsclikVariable *v = &r->vars[j];
            double u = (double)(splitmix64(&r->state) >> 11) * 0x1.0p-53;
            double x = v->lower + u * (v->upper - v->lower);
            if (v->kind == GFSCLIK_VARIABLE_INTEGER) x = round(x);
            if (x > v->upper) x = v->upper;
            r->buffer[i * r->n + j] = x;
        }
    }
    r->asked++;
    *out_values = r->buffer;
    *out_count = r->batch;
    return GFSCLIK_STATUS_OK;
}

static int32_t tell(void *h, const double *fitness, size_t count) {
    RandomC *r = h;
    size_t i;
    if (r == NULL || fitness == NULL || count != r->batch) {
        set_error("tell: null argument or wrong count");
        return GFSCLIK_STATUS_ERROR;
    }
    for (i = 0; i < count; i++)
        if (fitness[i] < r->best) r->best = fitness[i];
    return GFSCLIK_STATUS_OK;
}

static const char *status_json(void *h) {
    RandomC *r = h;
    if (r == NULL) {
        set_error("null handle");
        return NULL;
    }
#ifdef NULL_STATUS
    set_error("status_json fails on purpose");
    return NULL;
#endif
#ifdef VARIANT
    if (isfinite(r->best))
        snprintf(r->status, sizeof r->status, "{\"batches\": %zu, \"best\": %.17g, \"variant\": %d}",
                 r->asked, r->best, VARIANT);
    else
        snprintf(r->status, sizeof r->status, "{\"batches\": %zu, \"best\": null, \"variant\": %d}",
                 r->asked, VARIANT);
#else
    if (isfinite(r->best))
        snprintf(r->status, sizeof r->status, "{\"batches\": %zu, \"best\": %.17g}", r->asked,
                 r->best);
    else
        snprintf(r->status, sizeof r->status, "{\"batches\": %zu, \"best\": null}", r->asked);
#endif
    return r->status;
}

static void destroy(void *h) {
    RandomC *r = h;
    if (r == NULL) return;
#ifdef RANDOM_C_ABORT_IN_DESTROY
    /* A plugin that crashes when it is destroyed: the host must have written its result. */
    abort();
#endif
    free(r->vars);
    free(r->buffer);
    free(r);
}

static const char *last_error(void) { return last_error_message; }

static const GfsclikOptimizerVTable VTABLE = {
    GFSCLIK_OPTIMIZER_ABI_VERSION,
    PLUGIN_NAME,
    "uniform random search, written in C",
    default_config,
    create,
    ask,
    tell,
    status_json,
    destroy,
    last_error,
};

const GfsclikOptimizerVTable *gfsclik_optimizer_entry(void) { return &VTABLE; }

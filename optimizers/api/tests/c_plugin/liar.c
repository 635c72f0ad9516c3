/* A plugin that breaks its side of the contract in the way its configuration names:
 * "null_buffer" (count 2 but a NULL buffer), "huge_count" (a count whose size overflows),
 * "bad_status" (status_json that is not JSON), "null_name" is a compile-time variant
 * (-DLIAR_NULL_NAME): a table whose name is NULL. */
#include "gfsclik_optimizer.h"

#include <stdlib.h>
#include <string.h>

static _Thread_local const char *message = "";

typedef struct Liar {
    char mode[32];
    double buffer[8];
} Liar;

static const char *default_config(void) { return "{}"; }

static int32_t create(const GfsclikVariable *vars, size_t n, uint64_t seed,
                      const char *config_json, void **out) {
    Liar *l;
    (void)vars;
    (void)n;
    (void)seed;
    l = calloc(1, sizeof *l);
    if (l == NULL) {
        message = "out of memory";
        return GFSCLIK_STATUS_ERROR;
    }
    strncpy(l->mode, config_json, sizeof l->mode - 1);
    *out = l;
    return GFSCLIK_STATUS_OK;
}

static int32_t ask(void *h, const double **out_values, size_t *out_count) {
    Liar *l = h;
    if (strcmp(l->mode, "null_buffer") == 0) {
        *out_values = NULL;
        *out_count = 2;
    } else if (strcmp(l->mode, "huge_count") == 0) {
        *out_values = l->buffer;
        *out_count = SIZE_MAX / 2;
    } else if (strcmp(l->mode, "fail") == 0) {
        message = "the liar refuses to ask";
        return GFSCLIK_STATUS_ERROR;
    } else {
        *out_values = l->buffer;
        *out_count = 1;
    }
    return GFSCLIK_STATUS_OK;
}

static int32_t tell(void *h, const double *fitness, size_t count) {
    (void)h;
    (void)fitness;
    (void)count;
    return GFSCLIK_STATUS_OK;
}

static const char *status_json(void *h) {
    Liar *l = h;
    return strcmp(l->mode, "bad_status") == 0 ? "{not json" : "{}";
}

static void destroy(void *h) { free(h); }

static const char *last_error(void) { return message; }

static const GfsclikOptimizerVTable VTABLE = {
    GFSCLIK_OPTIMIZER_ABI_VERSION,
#ifdef LIAR_NULL_NAME
    NULL,
#else
    "liar",
#endif
    "breaks the contract on purpose",
    default_config,
    create,
    ask,
    tell,
    status_json,
    destroy,
    last_error,
};

const GfsclikOptimizerVTable *gfsclik_optimizer_entry(void) { return &VTABLE; }

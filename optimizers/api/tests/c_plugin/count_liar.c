/* A plugin that lies about the size of its batch, in the way its configuration names, over a
 * buffer of exactly 4 candidates placed right before an inaccessible guard page: a host that
 * reads one value past the 4 rows it was really lent crashes the test with SIGSEGV.
 *   "huge"        *out_count = 1000000000
 *   "over_max"    *out_count = 100000 (just over any reasonable batch)
 *   "negative"    *out_count = (size_t)(ptrdiff_t)-5, a negative count through a signed cast
 *   "beyond:N"    *out_count = N (more than the 4 rows of the buffer, within the maximum batch)
 *   anything else: the honest 4.
 * The values are 0.5 everywhere (inside the unit box the tests use). */
#define _DEFAULT_SOURCE
#include "gfsclik_optimizer.h"

#include <stddef.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <unistd.h>

#define ROWS 4

static _Thread_local const char *message = "";

typedef struct CountLiar {
    char mode[32];
    size_t n;
    unsigned char *pages;
    size_t page;
    double *rows; /* ROWS * n doubles ending exactly at the guard page */
} CountLiar;

static const char *default_config(void) { return "{}"; }

static int32_t create(const GfsclikVariable *vars, size_t n, uint64_t seed,
                      const char *config_json, void **out) {
    CountLiar *l;
    size_t bytes = ROWS * n * sizeof(double);
    size_t i;
    (void)vars;
    (void)seed;
    l = calloc(1, sizeof *l);
    if (l == NULL) {
        message = "out of memory";
        return GFSCLIK_STATUS_ERROR;
    }
    strncpy(l->mode, config_json, sizeof l->mode - 1);
    l->n = n;
    l->page = (size_t)sysconf(_SC_PAGESIZE);
    if (bytes > l->page) {
        free(l);
        message = "count_liar supports at most one page of candidates";
        return GFSCLIK_STATUS_INVALID_CONFIG;
    }
    l->pages = mmap(NULL, 2 * l->page, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (l->pages == MAP_FAILED || mprotect(l->pages + l->page, l->page, PROT_NONE) != 0) {
        free(l);
        message = "mmap failed";
        return GFSCLIK_STATUS_ERROR;
    }
    l->rows = (double *)(void *)(l->pages + l->page - bytes);
    for (i = 0; i < ROWS * n; i++) {
        l->rows[i] = 0.5;
    }
    *out = l;
    return GFSCLIK_STATUS_OK;
}

static int32_t ask(void *h, const double **out_values, size_t *out_count) {
    CountLiar *l = h;
    *out_values = l->rows;
    if (strcmp(l->mode, "huge") == 0) {
        *out_count = 1000000000u;
    } else if (strcmp(l->mode, "over_max") == 0) {
        *out_count = 100000u;
    } else if (strcmp(l->mode, "negative") == 0) {
        ptrdiff_t count = -5;
        *out_count = (size_t)count;
    } else if (strncmp(l->mode, "beyond:", 7) == 0) {
        *out_count = (size_t)strtoul(l->mode + 7, NULL, 10);
    } else {
        *out_count = ROWS;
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
    (void)h;
    return "{}";
}

static void destroy(void *h) {
    CountLiar *l = h;
    munmap(l->pages, 2 * l->page);
    free(l);
}

static const char *last_error(void) { return message; }

static const GfsclikOptimizerVTable VTABLE = {
    GFSCLIK_OPTIMIZER_ABI_VERSION,
    "count_liar",
    "lies about its batch size over a guarded buffer, on purpose",
    default_config,
    create,
    ask,
    tell,
    status_json,
    destroy,
    last_error,
};

const GfsclikOptimizerVTable *gfsclik_optimizer_entry(void) { return &VTABLE; }

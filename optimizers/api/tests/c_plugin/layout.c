/* Prints the layout of the header's types, compared with the Rust types by tests/c_abi.rs. */
#include "gfsclik_optimizer.h"

#include <stddef.h>
#include <stdio.h>

#define FIELD(T, f) printf(#T "." #f " %zu\n", offsetof(T, f))

int main(void) {
    printf("GfsclikVariable %zu\n", sizeof(GfsclikVariable));
    FIELD(GfsclikVariable, kind);
    FIELD(GfsclikVariable, lower);
    FIELD(GfsclikVariable, upper);
    printf("GfsclikOptimizerVTable %zu\n", sizeof(GfsclikOptimizerVTable));
    FIELD(GfsclikOptimizerVTable, abi_version);
    FIELD(GfsclikOptimizerVTable, name);
    FIELD(GfsclikOptimizerVTable, description);
    FIELD(GfsclikOptimizerVTable, default_config);
    FIELD(GfsclikOptimizerVTable, create);
    FIELD(GfsclikOptimizerVTable, ask);
    FIELD(GfsclikOptimizerVTable, tell);
    FIELD(GfsclikOptimizerVTable, status_json);
    FIELD(GfsclikOptimizerVTable, destroy);
    FIELD(GfsclikOptimizerVTable, last_error);
    printf("ABI_VERSION %u\n", GFSCLIK_OPTIMIZER_ABI_VERSION);
    return 0;
}

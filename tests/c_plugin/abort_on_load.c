/* A shared library that is not a plugin, and whose initializer aborts: loading it at all
 * kills the process. On GFSCLIK_PLUGIN_PATH it must not affect runs of bundled optimizers. */
#include <stdlib.h>

__attribute__((constructor)) static void abort_on_load(void) { abort(); }

int not_a_plugin(int x);
int not_a_plugin(int x) { return x + 1; }

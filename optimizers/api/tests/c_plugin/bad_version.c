/* A library whose entry reports ABI version 999: the host must read only the leading u32 and
 * refuse it. The rest of its table is deliberately garbage. */
#include <stdint.h>

struct FutureTable {
    uint32_t abi_version;
    uint64_t unknown_fields[3];
};

static const struct FutureTable TABLE = {999u, {1u, 2u, 3u}};

const void *gfsclik_optimizer_entry(void);
const void *gfsclik_optimizer_entry(void) { return &TABLE; }

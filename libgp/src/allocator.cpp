#include "gpis/gp/allocator.h"

#include <malloc.h>

#include <cstdlib>
#include <cstring>

namespace gpis::gp {

void keep_freed_memory_for_reuse() {
  const char* tunables = std::getenv("GLIBC_TUNABLES");
  if (tunables && std::strstr(tunables, "glibc.malloc.")) return;
  mallopt(M_MMAP_MAX, 0);
  mallopt(M_TRIM_THRESHOLD, 256 * 1024 * 1024);
}

}  // namespace gpis::gp

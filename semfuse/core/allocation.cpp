#include "semfuse/core/allocation.hpp"

#include <malloc.h>

#include <cstdlib>
#include <mutex>

namespace semfuse::core {

bool keepLargeAllocationsInHeap() {
  static std::once_flag once;
  static bool applied = false;
  std::call_once(once, [] {
    if (std::getenv("SEMFUSE_DEFAULT_MALLOC")) return;
    // glibc caps M_MMAP_THRESHOLD at HEAP_MAX_SIZE / 2 (32 MiB on 64-bit); a larger value is refused.
    applied = mallopt(M_MMAP_THRESHOLD, 32 << 20) == 1 && mallopt(M_TRIM_THRESHOLD, 1 << 30) == 1;
  });
  return applied;
}

}  // namespace semfuse::core

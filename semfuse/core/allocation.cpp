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
    // glibc 2.36 (Debian 12) takes any threshold; older releases refused more than
    // HEAP_MAX_SIZE / 2 (32 MiB on 64-bit), so fall back to that there.
    const bool threshold = mallopt(M_MMAP_THRESHOLD, kHeapAllocationLimit) == 1 || mallopt(M_MMAP_THRESHOLD, 32 << 20) == 1;
    applied = threshold && mallopt(M_TRIM_THRESHOLD, 1 << 30) == 1;
  });
  return applied;
}

}  // namespace semfuse::core

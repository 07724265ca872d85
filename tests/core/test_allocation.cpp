#include <gtest/gtest.h>
#include <malloc.h>

#include <cstdlib>

#include "semfuse/core/allocation.hpp"

namespace semfuse::core {
namespace {

TEST(Allocation, LargeBlocksComeFromTheHeapNotFreshMappings) {
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
  GTEST_SKIP() << "the sanitizer's allocator replaces glibc's malloc";
#endif
  if (std::getenv("SEMFUSE_DEFAULT_MALLOC")) GTEST_SKIP() << "SEMFUSE_DEFAULT_MALLOC keeps glibc's defaults";
  ASSERT_TRUE(keepLargeAllocationsInHeap());
  // 64 MiB: above the 32 MiB where glibc's own threshold stops (a training activation at
  // 1024x128 is this size), below kHeapAllocationLimit.
  const std::size_t mapped_before = mallinfo2().hblks;
  void* block = std::malloc(64u << 20);
  ASSERT_NE(block, nullptr);
  asm volatile("" : : "g"(block) : "memory");  // the block escapes: the compiler may not elide it
  EXPECT_EQ(mallinfo2().hblks, mapped_before) << "a 64 MiB block was mmapped";
  std::free(block);
  // Above the limit a block is mapped, as before: no heap grows by gigabytes for one buffer.
  void* huge = std::malloc(static_cast<std::size_t>(kHeapAllocationLimit) + (1u << 20));
  ASSERT_NE(huge, nullptr);
  asm volatile("" : : "g"(huge) : "memory");
  EXPECT_EQ(mallinfo2().hblks, mapped_before + 1);
  std::free(huge);
}

}  // namespace
}  // namespace semfuse::core

#pragma once
/// Helpers shared by the test suites: temporary folders, the shared real data, files.

#include <gtest/gtest.h>

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "semfuse/core/simd.hpp"

namespace semfuse::test {

/// Runs the rest of a scope at a SIMD level and restores the previous one.
class ScopedSimdLevel {
 public:
  explicit ScopedSimdLevel(core::SimdLevel level) : before_(core::simdLevel()) { core::setSimdLevel(level); }
  ~ScopedSimdLevel() { core::setSimdLevel(before_); }
  ScopedSimdLevel(const ScopedSimdLevel&) = delete;
  ScopedSimdLevel& operator=(const ScopedSimdLevel&) = delete;

 private:
  core::SimdLevel before_;
};

/// The levels this CPU runs: baseline, then avx2 and avx512 where it has them.
inline std::vector<core::SimdLevel> simdLevels() {
  std::vector<core::SimdLevel> levels;
  for (const core::SimdLevel l : {core::SimdLevel::kBaseline, core::SimdLevel::kAvx2, core::SimdLevel::kAvx512}) {
    if (l <= core::bestSimdLevel()) levels.push_back(l);
  }
  return levels;
}

/// A fresh folder under the system temp dir, removed when the object goes.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }

 private:
  std::filesystem::path path_;
};

/// The shared real-data folder (../shared/data beside the checkout), if present.
std::optional<std::filesystem::path> sharedDataDir();
/// Where the shared real data are looked for (the configured SEMFUSE_SHARED_DIR/data).
std::filesystem::path sharedDataPath();
/// Whether SEMFUSE_REQUIRE_SHARED=1: real-data tests fail instead of skipping.
bool sharedRequired();

/// The seed of the simulated flights of the scenario suites: $SEMFUSE_TEST_SEED, else 1.
std::uint64_t testSeed();

/// Writes raw bytes to a file (for malformed-input tests).
void writeBytes(const std::filesystem::path& path, const std::string& bytes);
/// Truncates a file to its first `size` bytes.
void truncateFile(const std::filesystem::path& path, std::size_t size);

/// Expects `statement` to throw a std::exception whose what() contains `needle`.
#define SEMFUSE_EXPECT_THROW_WITH(statement, needle)                                     \
  do {                                                                                   \
    try {                                                                                \
      statement;                                                                         \
      ADD_FAILURE() << "expected an exception containing '" << (needle) << "'";          \
    } catch (const std::exception& e) {                                                  \
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos)                   \
          << "message: " << e.what();                                                    \
    }                                                                                    \
  } while (0)

}  // namespace semfuse::test

/// A test whose real data (../shared) are absent: skipped, or failed where the environment
/// says SEMFUSE_REQUIRE_SHARED=1 (CI, which has them: a missing file must not pass as a skip).
#define SEMFUSE_SKIP_WITHOUT_SHARED(what)                                                         \
  do {                                                                                            \
    if (::semfuse::test::sharedRequired()) GTEST_FAIL() << (what) << " absent, and SEMFUSE_REQUIRE_SHARED=1"; \
    GTEST_SKIP() << (what) << " absent";                                                        \
  } while (0)

/// Binds `var` to ../shared/data, or skips (fails under SEMFUSE_REQUIRE_SHARED=1) without it.
#define SEMFUSE_REQUIRE_SHARED_DATA(var)                                   \
  const auto var##_opt = ::semfuse::test::sharedDataDir();                 \
  if (!var##_opt) SEMFUSE_SKIP_WITHOUT_SHARED(::semfuse::test::sharedDataPath().string()); \
  const std::filesystem::path var = *var##_opt

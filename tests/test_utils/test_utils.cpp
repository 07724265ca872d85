#include "test_utils/test_utils.hpp"

#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <fstream>
#include <stdexcept>
#include <random>

namespace semfuse::test {

TempDir::TempDir() {
  static std::atomic<int> counter{0};
  path_ = std::filesystem::temp_directory_path() /
          ("semfuse-test-" + std::to_string(::getpid()) + "-" + std::to_string(counter++));
  std::filesystem::remove_all(path_);
  std::filesystem::create_directories(path_);
}

TempDir::~TempDir() {
  std::error_code ec;
  std::filesystem::remove_all(path_, ec);
}

std::filesystem::path sharedDataPath() { return std::filesystem::path(SEMFUSE_SHARED_DIR) / "data"; }

std::optional<std::filesystem::path> sharedDataDir() {
  const std::filesystem::path dir = sharedDataPath();
  if (std::filesystem::is_directory(dir)) return dir;
  return std::nullopt;
}

bool sharedRequired() {
  const char* v = std::getenv("SEMFUSE_REQUIRE_SHARED");
  return v != nullptr && std::string(v) == "1";
}

std::uint64_t testSeed() {
  const char* v = std::getenv("SEMFUSE_TEST_SEED");
  if (v == nullptr || *v == '\0') return 1;
  char* end = nullptr;
  const unsigned long long seed = std::strtoull(v, &end, 10);
  if (*end != '\0' || seed == 0) throw std::invalid_argument(std::string("SEMFUSE_TEST_SEED: '") + v + "' is not a positive whole number");
  return seed;
}

void writeBytes(const std::filesystem::path& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

void truncateFile(const std::filesystem::path& path, std::size_t size) {
  std::filesystem::resize_file(path, size);
}

}  // namespace semfuse::test

#pragma once
// The fuzz targets' input as a file: the readers under test take paths (they pread the
// parts they need), so each input is written to one per-process file in /dev/shm.
#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>

namespace semfuse::fuzz {

inline std::filesystem::path inputFile(const std::uint8_t* data, std::size_t size, const char* ext) {
  const std::filesystem::path dir = std::filesystem::exists("/dev/shm") ? "/dev/shm" : std::filesystem::temp_directory_path();
  const std::filesystem::path p = dir / ("semfuse-fuzz-" + std::to_string(::getpid()) + ext);
  std::ofstream(p, std::ios::binary | std::ios::trunc).write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  return p;
}

}  // namespace semfuse::fuzz

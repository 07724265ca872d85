// libFuzzer target: the cloud and array readers on arbitrary bytes. The first byte picks
// the reader: 0 PLY (ascii or binary, from any tool), 1 PCD, 2 NumPy .npz.
#include "fuzz_input.hpp"
#include "semfuse/io/npz.hpp"
#include "semfuse/io/pcd.hpp"
#include "semfuse/io/ply.hpp"

namespace io = semfuse::io;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  try {
    switch (data[0] % 3) {
      case 0: (void)io::readPly(semfuse::fuzz::inputFile(data + 1, size - 1, ".ply")); break;
      case 1: (void)io::readPcd(semfuse::fuzz::inputFile(data + 1, size - 1, ".pcd")); break;
      default: (void)io::readNpz(semfuse::fuzz::inputFile(data + 1, size - 1, ".npz")); break;
    }
  } catch (const std::exception&) {
  }
  return 0;
}

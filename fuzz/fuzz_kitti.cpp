// libFuzzer target: the KITTI / SemanticKITTI readers on arbitrary bytes. The first byte picks
// the reader: 0 velodyne .bin, 1 .label (for the point count the bytes imply, and for one
// more), 2 calib, 3 label_2 objects, 4 poses, 5 times.
#include "fuzz_input.hpp"
#include "semfuse/io/kitti.hpp"

namespace io = semfuse::io;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const auto path = semfuse::fuzz::inputFile(data + 1, size - 1, ".kitti");
  try {
    switch (data[0] % 6) {
      case 0: (void)io::readKittiBin(path); break;
      case 1:
        for (const std::size_t n : {(size - 1) / 4, (size - 1) / 4 + 1}) {
          try {
            (void)io::readKittiLabels(path, n);
          } catch (const std::exception&) {
          }
        }
        break;
      case 2: {
        const io::KittiCalib calib = io::KittiCalib::read(path);
        for (const auto& key : calib.keys()) {
          try {
            (void)calib.matrix3x4(key);
          } catch (const std::exception&) {
          }
        }
        (void)calib.veloToRectCam();
        break;
      }
      case 3: (void)io::readKittiObjects(path); break;
      case 4: (void)io::readKittiPoses(path); break;
      default: (void)io::readKittiTimes(path); break;
    }
  } catch (const std::exception&) {
  }
  return 0;
}

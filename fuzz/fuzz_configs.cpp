// libFuzzer target: the files that describe things, on arbitrary bytes. The first byte picks
// the reader: 0 a sequence manifest (sequence.yaml in a folder of its own), 1 a label space
// YAML, 2 a bag's topic mapping YAML, 3 a semantic map file (either form), 4 a pipeline config,
// 5 a world file.
#include <unistd.h>

#include "fuzz_input.hpp"
#include "semfuse/core/label_space.hpp"
#include "semfuse/io/bag_sequence.hpp"
#include "semfuse/io/sequence.hpp"
#include "semfuse/mapping/semantic_map.hpp"
#include "semfuse/pipeline/pipeline_config.hpp"
#include "semfuse/sim/world_gen.hpp"

namespace io = semfuse::io;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::string text(reinterpret_cast<const char*>(data + 1), size - 1);
  try {
    switch (data[0] % 6) {
      case 0: {
        static const std::filesystem::path dir =
            std::filesystem::temp_directory_path() / ("semfuse-fuzz-seq-" + std::to_string(::getpid()));
        std::filesystem::create_directories(dir);
        std::filesystem::copy_file(semfuse::fuzz::inputFile(data + 1, size - 1, ".yaml"), dir / "sequence.yaml",
                                   std::filesystem::copy_options::overwrite_existing);
        (void)io::Sequence::open(dir);
        break;
      }
      case 1: (void)semfuse::core::LabelSpace::fromYamlString(text, "fuzz input"); break;
      case 2: (void)io::readBagTopics(semfuse::fuzz::inputFile(data + 1, size - 1, ".topics.yaml")); break;
      case 4: (void)semfuse::pipeline::loadPipelineConfig(semfuse::fuzz::inputFile(data + 1, size - 1, ".yaml")); break;
      case 5: (void)semfuse::sim::loadWorldConfig(semfuse::fuzz::inputFile(data + 1, size - 1, ".yaml")); break;
      case 3: {
        const auto map = semfuse::mapping::SemanticMap::load(semfuse::fuzz::inputFile(data + 1, size - 1, ".sfmap"));
        if (map.size() > 0) (void)map.voxel(0);
        break;
      }
    }
  } catch (const std::exception&) {
  }
  return 0;
}

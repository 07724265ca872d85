#include "semfuse/io/bag_file.hpp"

#include <algorithm>
#include <fstream>

#include "semfuse/io/mcap.hpp"
#include "semfuse/io/ros1_bag.hpp"

namespace semfuse::io {

const BagChannel& BagFile::channel(const std::string& topic) const {
  for (const auto& [id, c] : channels_) {
    if (c.topic == topic) return c;
  }
  std::string there;
  for (const auto& [id, c] : channels_) there += (there.empty() ? "" : ", ") + c.topic;
  fail("no topic '" + topic + "' (there are: " + (there.empty() ? "none" : there) + ")");
}

const BagSchema& BagFile::schemaOf(const BagChannel& c) const {
  const auto it = schemas_.find(c.schema_id);
  if (it == schemas_.end()) fail("topic '" + c.topic + "' names schema " + std::to_string(c.schema_id) + ", which the file does not have");
  return it->second;
}

void BagFile::sortMessages() {
  std::stable_sort(messages_.begin(), messages_.end(), [](const BagMessage& a, const BagMessage& b) { return a.log_time_ns < b.log_time_ns; });
}

std::unique_ptr<BagFile> openBagFile(const std::filesystem::path& path, bool check_crcs) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw core::FileError(path, "cannot open");
  char head[13] = {};
  in.read(head, 13);
  if (std::string(head, 13) == std::string("#ROSBAG V2.0\n", 13)) return std::make_unique<Ros1Bag>(path);
  if (std::string(head, 5) == std::string("\x89MCAP", 5)) return std::make_unique<mcap::Reader>(path, check_crcs);
  throw core::FileError(path, "neither an MCAP file nor a ROS 1 bag (by its first bytes)");
}

}  // namespace semfuse::io

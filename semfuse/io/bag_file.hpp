#pragma once
/// What a recorded bag offers, whatever its format (MCAP, ROS 1 bag v2.0): topics with
/// their message types, an index of every message by log time, and a message's bytes.
/// openBagFile() picks the reader by the file's magic.

#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "semfuse/core/error.hpp"

namespace semfuse::io {

/// A topic's message type (a schema in MCAP, a connection's type and definition in ROS 1).
struct BagSchema {
  std::uint16_t id = 0;
  std::string name;      ///< e.g. sensor_msgs/msg/PointCloud2 (ROS 1: sensor_msgs/PointCloud2)
  std::string encoding;  ///< ros2msg, ros1msg
  std::string data;      ///< the message definition
};

struct BagChannel {
  std::uint16_t id = 0;
  std::uint16_t schema_id = 0;
  std::string topic;
  std::string message_encoding;  ///< cdr (ROS 2), ros1
  std::map<std::string, std::string> metadata;
};

/// A message as the index knows it: where it is, not its bytes.
struct BagMessage {
  std::uint16_t channel = 0;
  std::uint32_t sequence = 0;
  std::uint64_t log_time_ns = 0, publish_time_ns = 0;
  std::uint64_t chunk = 0;   ///< file offset of its chunk record; 0 = not in a chunk
  std::uint64_t offset = 0;  ///< its message record: in the chunk's records, or in the file
};

class BagFile {
 public:
  virtual ~BagFile() = default;
  const std::filesystem::path& path() const { return path_; }
  const std::map<std::uint16_t, BagSchema>& schemas() const { return schemas_; }
  const std::map<std::uint16_t, BagChannel>& channels() const { return channels_; }
  /// Every message, by log time (ties in file order).
  const std::vector<BagMessage>& messages() const { return messages_; }
  /// The channel of a topic; core::FileError naming the topic and listing those there are.
  const BagChannel& channel(const std::string& topic) const;
  const BagSchema& schemaOf(const BagChannel& channel) const;
  /// The message's bytes in place, valid while `keep` lives (thread-safe): a view into the
  /// file's mapping or a decompressed chunk, no copy.
  struct Bytes {
    std::shared_ptr<const void> keep;
    std::string_view bytes;
  };
  virtual Bytes view(const BagMessage& message) const = 0;
  /// A copy of the message's bytes.
  std::string read(const BagMessage& message) const { return std::string(view(message).bytes); }

 protected:
  explicit BagFile(std::filesystem::path path) : path_(std::move(path)) {}
  [[noreturn]] void fail(const std::string& what) const { throw core::FileError(path_, what); }
  void sortMessages();

  std::filesystem::path path_;
  std::map<std::uint16_t, BagSchema> schemas_;
  std::map<std::uint16_t, BagChannel> channels_;
  std::vector<BagMessage> messages_;
};

/// An MCAP file or a ROS 1 bag, by its first bytes; core::FileError for anything else.
/// `check_crcs`: MCAP chunks' CRCs (ROS 1 bags have none).
std::unique_ptr<BagFile> openBagFile(const std::filesystem::path& path, bool check_crcs = true);

}  // namespace semfuse::io

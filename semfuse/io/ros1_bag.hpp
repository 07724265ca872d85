#pragma once
/// ROS 1 bags (format 2.0, http://wiki.ros.org/Bags/Format/2.0), read by our own reader:
///
///   "#ROSBAG V2.0\n"  bag header record (index_pos, conn_count, chunk_count), padded
///   chunk records (compression none, bz2 or lz4; holding connection and message records),
///     each followed by index data records
///   at index_pos: connection records (topic, type, md5sum, message_definition) and chunk
///     info records (chunk_pos, start and end time, messages per connection)
///
/// A record is header_len (uint32), header (fields "name=value", each uint32-length
/// prefixed), data_len (uint32), data. Channels are the connections (their type as schema
/// name, ros1msg definition, message encoding "ros1"); messages are indexed from the chunks.
/// Errors are core::FileError naming the file and the record's byte offset.

#include <mutex>

#include "semfuse/io/bag_file.hpp"

namespace semfuse::io {

class Ros1Bag : public BagFile {
 public:
  /// core::FileError for a file that is not a v2.0 bag, an unindexed one (a recording that
  /// was not closed: `rosbag reindex` it), an unsupported compression or a malformed record.
  explicit Ros1Bag(std::filesystem::path path);
  ~Ros1Bag() override;
  Bytes view(const BagMessage& message) const override;

 private:
  struct Record;
  Record readRecord(std::uint64_t offset) const;
  std::string readAt(std::uint64_t offset, std::uint64_t size) const;
  std::shared_ptr<const std::string> chunk(std::uint64_t offset) const;

  int fd_ = -1;
  std::uint64_t size_ = 0;
  mutable std::mutex cache_mutex_;
  mutable std::vector<std::pair<std::uint64_t, std::shared_ptr<const std::string>>> cache_;
};

}  // namespace semfuse::io

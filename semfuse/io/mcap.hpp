#pragma once
/// MCAP (https://mcap.dev/spec), the default bag format of ROS 2: a reader and a writer of
/// our own, from the spec. A file is
///
///   magic  Header  data section (Schema, Channel, Chunk + Message Index ..., DataEnd)
///          summary section (Schema, Channel, Statistics, Chunk Index ...)
///          Summary Offset records  Footer  magic
///
/// Chunks hold the messages, compressed with zstd or lz4 (frame format) or stored; each
/// carries the CRC-32 of its uncompressed records, the DataEnd record the CRC of the data
/// section, the Footer the CRC of the summary. The writer emits all of it; the reader checks
/// every CRC it meets and indexes the messages from the summary's chunk indexes and the
/// message index records (or, where a file has none, from the chunks themselves).
///
/// Errors are core::FileError naming the file and the record (its opcode and byte offset) or
/// the topic.

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <vector>

#include "semfuse/io/bag_file.hpp"

namespace semfuse::io::mcap {

enum class Compression { kNone, kZstd, kLz4 };
/// "" (none), "zstd", "lz4": the spec's names; parseCompression also takes "none" and throws
/// std::invalid_argument listing the choices for anything else.
const char* compressionName(Compression c);
Compression parseCompression(const std::string& name);

using Schema = BagSchema;
using Channel = BagChannel;
using MessageEntry = BagMessage;

class Writer {
 public:
  struct Options {
    Compression compression = Compression::kZstd;
    std::size_t chunk_size = 4u << 20;  ///< a chunk is closed once its records reach this
    std::string profile = "ros2";
    std::string library = "semfuse";
  };
  /// Writes into "<path>.partial" and renames it onto `path` in close(), so that `path` only
  /// ever names a complete file; core::FileError when it cannot be created.
  Writer(std::filesystem::path path, Options options);
  Writer(const Writer&) = delete;
  Writer& operator=(const Writer&) = delete;
  /// Closes the file if close() was not called (a recording ended by an exception keeps what
  /// it had); errors there are logged, not thrown.
  ~Writer();

  std::uint16_t addSchema(const std::string& name, const std::string& encoding, const std::string& data);
  std::uint16_t addChannel(std::uint16_t schema, const std::string& topic, const std::string& message_encoding,
                           const std::map<std::string, std::string>& metadata = {});
  /// Thread-safe. Messages may come in any log-time order (the indexes record each time).
  void write(std::uint16_t channel, std::uint64_t log_time_ns, std::uint64_t publish_time_ns, const void* data,
             std::size_t size);
  /// Flushes the open chunk, writes DataEnd, the summary, the summary offsets and the footer,
  /// and renames the file into place. Idempotent.
  void close();
  const std::filesystem::path& path() const { return path_; }
  std::uint64_t messageCount() const { return message_count_; }

 private:
  void flushChunk();
  void put(const std::string& bytes);

  std::filesystem::path path_, partial_;
  Options options_;
  std::ofstream out_;
  std::uint64_t pos_ = 0;   ///< bytes written to out_
  std::uint32_t data_crc_ = 0;
  std::vector<Schema> schemas_;
  std::vector<Channel> channels_;
  std::string chunk_;       ///< the open chunk's records
  std::uint64_t chunk_start_ = 0, chunk_end_ = 0;
  std::map<std::uint16_t, std::vector<std::pair<std::uint64_t, std::uint64_t>>> chunk_index_;  ///< per channel: (time, offset)
  std::vector<std::string> chunk_indexes_;  ///< serialized Chunk Index records
  std::map<std::uint16_t, std::uint64_t> channel_counts_;
  std::map<std::uint16_t, std::uint32_t> sequences_;
  std::uint64_t message_count_ = 0, start_ns_ = 0, end_ns_ = 0;
  std::uint32_t chunk_count_ = 0;
  bool closed_ = false;
  std::mutex mutex_;
};

class Reader : public BagFile {
 public:
  /// Opens and indexes a file: magic, header, footer, summary (CRC-checked). Without a
  /// summary the data section is scanned (its CRC checked). core::FileError for a file that
  /// is not MCAP, is truncated (no footer), or has a bad CRC or a malformed record.
  /// `check_crcs` false skips the chunks' CRCs (the summary's is always checked): a third
  /// faster on stored chunks, for trusted recordings.
  explicit Reader(std::filesystem::path path, bool check_crcs = true);
  ~Reader() override;
  const std::string& profile() const { return profile_; }
  /// The message's bytes. Thread-safe; a chunk is decompressed (and its CRC checked) once
  /// and kept in a small cache; a stored chunk's messages are views into the file's mapping.
  Bytes view(const MessageEntry& entry) const override;

 private:
  struct Chunk {
    std::shared_ptr<const void> keep;
    std::string_view records;
  };
  std::string_view readAt(std::uint64_t offset, std::uint64_t size) const;
  void readSummary(std::uint64_t summary_start, std::uint32_t crc);
  void scanDataSection();
  void indexChunk(std::uint64_t chunk_offset, const std::map<std::uint16_t, std::uint64_t>& index_offsets, std::uint64_t index_length);
  Chunk chunkRecords(std::uint64_t chunk_offset) const;

  std::shared_ptr<const void> mapping_;  ///< the whole file, mapped read-only
  const char* map_ = nullptr;
  std::uint64_t size_ = 0;
  bool check_crcs_ = true;
  std::string profile_;
  mutable std::mutex cache_mutex_;
  mutable std::vector<std::pair<std::uint64_t, Chunk>> cache_;  ///< newest last
  mutable std::set<std::uint64_t> crc_checked_;  ///< chunks whose CRC was checked
};

}  // namespace semfuse::io::mcap

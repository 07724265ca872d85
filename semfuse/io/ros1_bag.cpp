#include "semfuse/io/ros1_bag.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cstring>

#include "semfuse/io/decompress.hpp"

namespace semfuse::io {

namespace {

constexpr char kMagic[] = "#ROSBAG V2.0\n";
constexpr std::size_t kMagicSize = 13;
enum Op : std::uint8_t { kMessageData = 0x02, kBagHeader = 0x03, kIndexData = 0x04, kChunk = 0x05, kChunkInfo = 0x06, kConnection = 0x07 };

/// A record header's fields, "name=value" each prefixed by its uint32 length.
std::map<std::string, std::string> parseFields(const std::string& h, const std::string& where) {
  std::map<std::string, std::string> f;
  std::size_t at = 0;
  while (at < h.size()) {
    if (h.size() - at < 4) throw std::runtime_error(where + ": a field length is cut short");
    std::uint32_t len;
    std::memcpy(&len, h.data() + at, 4);
    at += 4;
    if (len > h.size() - at) throw std::runtime_error(where + ": a field of " + std::to_string(len) + " bytes runs past its header");
    const std::string field = h.substr(at, len);
    at += len;
    const std::size_t eq = field.find('=');
    if (eq == std::string::npos) throw std::runtime_error(where + ": field '" + field.substr(0, 32) + "' has no '='");
    f[field.substr(0, eq)] = field.substr(eq + 1);
  }
  return f;
}

template <typename T>
T fieldAs(const std::map<std::string, std::string>& f, const char* name, const std::string& where) {
  const auto it = f.find(name);
  if (it == f.end()) throw std::runtime_error(where + ": header field '" + name + "' missing");
  if (it->second.size() != sizeof(T)) throw std::runtime_error(where + ": header field '" + name + "' has " + std::to_string(it->second.size()) + " bytes, not " + std::to_string(sizeof(T)));
  T v;
  std::memcpy(&v, it->second.data(), sizeof(T));
  return v;
}

std::uint64_t timeNs(const std::string& t8) {  // ROS time: uint32 sec, uint32 nsec
  std::uint32_t sec, nsec;
  std::memcpy(&sec, t8.data(), 4);
  std::memcpy(&nsec, t8.data() + 4, 4);
  return std::uint64_t{sec} * 1000000000ull + nsec;
}

std::string recordName(std::uint8_t op, std::uint64_t at) {
  static const std::map<std::uint8_t, const char*> names{{kMessageData, "message data"}, {kBagHeader, "bag header"}, {kIndexData, "index data"},
                                                          {kChunk, "chunk"}, {kChunkInfo, "chunk info"}, {kConnection, "connection"}};
  const auto it = names.find(op);
  return std::string("record ") + (it != names.end() ? it->second : "of unknown op " + std::to_string(op)) + " at byte " + std::to_string(at);
}

std::string decompressChunk(const std::string& compression, const std::string& data, std::uint32_t size) {
  if (compression == "none") {
    if (data.size() != size) throw std::runtime_error("stored chunk holds " + std::to_string(data.size()) + " bytes, its header says " + std::to_string(size));
    return data;
  }
  if (compression == "bz2") return decompressExactly(Codec::kBzip2, data, size);
  if (compression == "lz4") return decompressExactly(Codec::kLz4Frame, data, size);  // roslz4 writes LZ4 frames
  throw std::runtime_error("chunk compression '" + compression + "' is not supported (none, bz2, lz4)");
}

}  // namespace

struct Ros1Bag::Record {
  std::uint8_t op = 0;
  std::map<std::string, std::string> fields;
  std::uint64_t data_offset = 0, data_size = 0, end = 0;
};

Ros1Bag::Ros1Bag(std::filesystem::path path) : BagFile(std::move(path)) {
  fd_ = ::open(path_.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd_ < 0) fail(std::string("cannot open: ") + std::strerror(errno));
  try {
    const off_t end = ::lseek(fd_, 0, SEEK_END);
    if (end < 0) fail("cannot seek");
    size_ = static_cast<std::uint64_t>(end);
    if (size_ < kMagicSize || readAt(0, kMagicSize) != std::string(kMagic, kMagicSize)) fail("not a ROS 1 bag of format 2.0 (no '#ROSBAG V2.0' line)");
    const Record head = readRecord(kMagicSize);
    const std::string where = recordName(kBagHeader, kMagicSize);
    if (head.op != kBagHeader) fail("the first record is not the bag header");
    std::uint64_t index_pos = 0;
    try {
      index_pos = fieldAs<std::uint64_t>(head.fields, "index_pos", where);
    } catch (const std::runtime_error& e) {
      fail(e.what());
    }
    if (index_pos == 0) fail("the bag is not indexed (a recording that was not closed): run `rosbag reindex` on it");
    if (index_pos >= size_) fail("the bag header's index_pos " + std::to_string(index_pos) + " lies beyond the end: the file is truncated");
    // The index: connections and chunk infos.
    std::vector<std::uint64_t> chunks;
    for (std::uint64_t at = index_pos; at < size_;) {
      const Record r = readRecord(at);
      const std::string name = recordName(r.op, at);
      try {
        if (r.op == kConnection) {
          const auto conn = fieldAs<std::uint32_t>(r.fields, "conn", name);
          if (conn > 0xFFFF) throw std::runtime_error(name + ": connection id " + std::to_string(conn) + " is too large");
          const auto info = parseFields(readAt(r.data_offset, r.data_size), name);
          BagSchema s;
          s.id = static_cast<std::uint16_t>(conn + 1);  // 0 = no schema
          s.name = info.count("type") ? info.at("type") : "";
          s.encoding = "ros1msg";
          s.data = info.count("message_definition") ? info.at("message_definition") : "";
          BagChannel c;
          c.id = static_cast<std::uint16_t>(conn);
          c.schema_id = s.id;
          c.topic = r.fields.count("topic") ? r.fields.at("topic") : "";
          c.message_encoding = "ros1";
          if (info.count("md5sum")) c.metadata["md5sum"] = info.at("md5sum");
          schemas_[s.id] = std::move(s);
          channels_[c.id] = std::move(c);
        } else if (r.op == kChunkInfo) {
          chunks.push_back(fieldAs<std::uint64_t>(r.fields, "chunk_pos", name));
        }
      } catch (const core::FileError&) {
        throw;
      } catch (const std::runtime_error& e) {
        fail(e.what());
      }
      at = r.end;
    }
    // Each chunk's message records (decompressed once here, to index them).
    for (const std::uint64_t c : chunks) {
      const auto records = chunk(c);
      std::size_t at = 0;
      const std::string where = "the " + recordName(kChunk, c);
      while (at < records->size()) {
        const auto u32 = [&](std::size_t p) {
          if (records->size() - p < 4) fail(where + ": a record at byte " + std::to_string(at) + " of its data is cut short");
          std::uint32_t v;
          std::memcpy(&v, records->data() + p, 4);
          return v;
        };
        const std::uint32_t hlen = u32(at);
        if (hlen > records->size() - at - 4) fail(where + ": a record header at byte " + std::to_string(at) + " of its data runs past it");
        const std::uint32_t dlen = u32(at + 4 + hlen);
        if (dlen > records->size() - at - 8 - hlen) fail(where + ": a record at byte " + std::to_string(at) + " of its data runs past it");
        std::map<std::string, std::string> f;
        try {
          f = parseFields(records->substr(at + 4, hlen), where);
          const auto op = fieldAs<std::uint8_t>(f, "op", where);
          if (op == kMessageData) {
            BagMessage m;
            m.channel = static_cast<std::uint16_t>(fieldAs<std::uint32_t>(f, "conn", where));
            const auto t = f.find("time");
            if (t == f.end() || t->second.size() != 8) throw std::runtime_error(where + ": a message without its 8-byte time");
            m.log_time_ns = m.publish_time_ns = timeNs(t->second);
            m.chunk = c;
            m.offset = at;
            if (!channels_.count(m.channel)) throw std::runtime_error(where + ": a message of connection " + std::to_string(m.channel) + ", which the index does not have");
            messages_.push_back(m);
          }
        } catch (const core::FileError&) {
          throw;
        } catch (const std::runtime_error& e) {
          fail(e.what());
        }
        at += 8 + hlen + dlen;
      }
    }
    sortMessages();
  } catch (...) {
    ::close(fd_);
    fd_ = -1;
    throw;
  }
}

Ros1Bag::~Ros1Bag() {
  if (fd_ >= 0) ::close(fd_);
}

std::string Ros1Bag::readAt(std::uint64_t offset, std::uint64_t size) const {
  if (offset > size_ || size > size_ - offset) {
    fail(std::to_string(size) + " bytes at byte " + std::to_string(offset) + " lie beyond the end of the file (" + std::to_string(size_) + " bytes): truncated?");
  }
  std::string out(size, '\0');
  for (std::uint64_t done = 0; done < size;) {
    const ssize_t n = ::pread(fd_, out.data() + done, size - done, static_cast<off_t>(offset + done));
    if (n <= 0) fail("read failed at byte " + std::to_string(offset + done));
    done += static_cast<std::uint64_t>(n);
  }
  return out;
}

Ros1Bag::Record Ros1Bag::readRecord(std::uint64_t at) const {
  Record r;
  std::uint32_t hlen, dlen;
  std::memcpy(&hlen, readAt(at, 4).data(), 4);
  const std::string header = readAt(at + 4, hlen);
  std::memcpy(&dlen, readAt(at + 4 + hlen, 4).data(), 4);
  const std::string where = "record at byte " + std::to_string(at);
  try {
    r.fields = parseFields(header, where);
    r.op = fieldAs<std::uint8_t>(r.fields, "op", where);
  } catch (const std::runtime_error& e) {
    fail(e.what());
  }
  r.data_offset = at + 8 + hlen;
  r.data_size = dlen;
  r.end = r.data_offset + dlen;
  if (r.end > size_) fail(recordName(r.op, at) + " runs past the end of the file: truncated");
  return r;
}

std::shared_ptr<const std::string> Ros1Bag::chunk(std::uint64_t offset) const {
  {
    std::lock_guard<std::mutex> lock(cache_mutex_);
    for (const auto& [off, data] : cache_) {
      if (off == offset) return data;
    }
  }
  const Record r = readRecord(offset);
  const std::string name = recordName(r.op, offset);
  if (r.op != kChunk) fail(name + " is where a chunk info says a chunk is");
  std::shared_ptr<const std::string> data;
  try {
    const auto size = fieldAs<std::uint32_t>(r.fields, "size", name);
    const auto c = r.fields.find("compression");
    data = std::make_shared<const std::string>(decompressChunk(c == r.fields.end() ? "none" : c->second, readAt(r.data_offset, r.data_size), size));
  } catch (const core::FileError&) {
    throw;
  } catch (const std::runtime_error& e) {
    fail(name + ": " + e.what());
  }
  std::lock_guard<std::mutex> lock(cache_mutex_);
  cache_.emplace_back(offset, data);
  if (cache_.size() > 4) cache_.erase(cache_.begin());
  return data;
}

BagFile::Bytes Ros1Bag::view(const BagMessage& m) const {
  const auto records = chunk(m.chunk);
  const std::string where = "the message at byte " + std::to_string(m.offset) + " of the " + recordName(kChunk, m.chunk);
  if (m.offset > records->size() || records->size() - m.offset < 8) fail(where + " lies beyond the chunk");
  std::uint32_t hlen, dlen;
  std::memcpy(&hlen, records->data() + m.offset, 4);
  if (hlen > records->size() - m.offset - 8) fail(where + " is malformed");
  std::memcpy(&dlen, records->data() + m.offset + 4 + hlen, 4);
  if (dlen > records->size() - m.offset - 8 - hlen) fail(where + " runs past the chunk");
  return {records, std::string_view(*records).substr(m.offset + 8 + hlen, dlen)};
}

}  // namespace semfuse::io

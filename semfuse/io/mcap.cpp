#include "semfuse/io/mcap.hpp"

#include <fcntl.h>
#include <sys/mman.h>
#include <lz4frame.h>
#include <unistd.h>
#include <libdeflate.h>
#include <zstd.h>

#include <algorithm>
#include <cstring>
#include <stdexcept>

#include "semfuse/core/error.hpp"
#include "semfuse/core/logging.hpp"
#include "semfuse/io/decompress.hpp"

namespace semfuse::io::mcap {

namespace {

constexpr char kMagic[8] = {'\x89', 'M', 'C', 'A', 'P', '0', '\r', '\n'};
constexpr std::uint64_t kRecordHeader = 9;  // opcode + uint64 length

enum Op : std::uint8_t {
  kHeader = 0x01, kFooter = 0x02, kSchema = 0x03, kChannel = 0x04, kMessage = 0x05, kChunk = 0x06,
  kMessageIndex = 0x07, kChunkIndex = 0x08, kStatistics = 0x0B, kSummaryOffset = 0x0E, kDataEnd = 0x0F,
};

/// CRC-32 (ISO-HDLC, zlib's) with libdeflate: PCLMUL/AVX where the CPU has them, about six
/// times zlib's speed, which matters at a bag's data rates.
std::uint32_t crc32Of(const void* data, std::size_t size, std::uint32_t crc = 0) { return libdeflate_crc32(crc, data, size); }

/// Little-endian serialization of the spec's field types.
class Out {
 public:
  template <typename T>
  Out& num(T v) {
    char b[sizeof(T)];
    std::memcpy(b, &v, sizeof(T));  // x86/ARM little-endian hosts only (static_assert below)
    s.append(b, sizeof(T));
    return *this;
  }
  Out& str(const std::string& v) {
    num(static_cast<std::uint32_t>(v.size()));
    s += v;
    return *this;
  }
  Out& map(const std::map<std::string, std::string>& m) {
    Out body;
    for (const auto& [k, v] : m) body.str(k).str(v);
    return str(body.s);
  }
  std::string s;
};
static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__, "MCAP is little-endian; this code assumes the host is too");

std::string record(Op op, const std::string& body) {
  Out o;
  o.num(static_cast<std::uint8_t>(op)).num(static_cast<std::uint64_t>(body.size()));
  return o.s + body;
}

/// Bounds-checked reading of a record's fields; `what` names the record in errors.
class In {
 public:
  In(const char* data, std::size_t size, std::string what) : p_(data), end_(data + size), what_(std::move(what)) {}
  template <typename T>
  T num() {
    need(sizeof(T));
    T v;
    std::memcpy(&v, p_, sizeof(T));
    p_ += sizeof(T);
    return v;
  }
  std::string bytes(std::uint64_t n) { return std::string(view(n)); }
  std::string_view view(std::uint64_t n) {
    need(n);
    std::string_view v(p_, n);
    p_ += n;
    return v;
  }
  std::string str() { return bytes(num<std::uint32_t>()); }
  std::map<std::string, std::string> map() {
    const std::string body = str();
    In in(body.data(), body.size(), what_);
    std::map<std::string, std::string> m;
    while (!in.done()) {
      std::string k = in.str();
      m[k] = in.str();
    }
    return m;
  }
  bool done() const { return p_ == end_; }
  std::size_t left() const { return static_cast<std::size_t>(end_ - p_); }
  const char* here() const { return p_; }
  void skip(std::uint64_t n) {
    need(n);
    p_ += n;
  }

 private:
  void need(std::uint64_t n) const {
    if (n > static_cast<std::uint64_t>(end_ - p_)) {
      throw std::runtime_error(what_ + " is cut short (" + std::to_string(n) + " bytes wanted, " + std::to_string(end_ - p_) + " left)");
    }
  }
  const char* p_;
  const char* end_;
  std::string what_;
};

std::string recordName(std::uint8_t op, std::uint64_t offset) {
  static const std::map<std::uint8_t, const char*> names{
      {kHeader, "Header"},   {kFooter, "Footer"},         {kSchema, "Schema"},         {kChannel, "Channel"},
      {kMessage, "Message"}, {kChunk, "Chunk"},           {kMessageIndex, "Message Index"}, {kChunkIndex, "Chunk Index"},
      {kStatistics, "Statistics"}, {kSummaryOffset, "Summary Offset"}, {kDataEnd, "Data End"}};
  const auto it = names.find(op);
  char hex[8];
  std::snprintf(hex, sizeof hex, "0x%02X", op);
  return std::string("record ") + (it != names.end() ? it->second : "") + " (opcode " + hex + ") at byte " + std::to_string(offset);
}

/// The Schema and Channel records, as the data section and the summary both hold them.
std::string schemaRecord(const Schema& s) { return record(kSchema, Out().num(s.id).str(s.name).str(s.encoding).str(s.data).s); }
std::string channelRecord(const Channel& c) {
  return record(kChannel, Out().num(c.id).num(c.schema_id).str(c.topic).str(c.message_encoding).map(c.metadata).s);
}

std::string compress(Compression c, const std::string& raw) {
  if (c == Compression::kZstd) {
    std::string out(ZSTD_compressBound(raw.size()), '\0');
    const std::size_t n = ZSTD_compress(out.data(), out.size(), raw.data(), raw.size(), 1);
    if (ZSTD_isError(n)) throw std::runtime_error(std::string("zstd: ") + ZSTD_getErrorName(n));
    out.resize(n);
    return out;
  }
  if (c == Compression::kLz4) {
    std::string out(LZ4F_compressFrameBound(raw.size(), nullptr), '\0');
    const std::size_t n = LZ4F_compressFrame(out.data(), out.size(), raw.data(), raw.size(), nullptr);
    if (LZ4F_isError(n)) throw std::runtime_error(std::string("lz4: ") + LZ4F_getErrorName(n));
    out.resize(n);
    return out;
  }
  return raw;
}

/// A chunk's records in exactly `size` bytes; a runtime_error for anything else.
std::string decompress(const std::string& compression, std::string_view data, std::uint64_t size) {
  if (compression.empty()) {
    if (data.size() != size) throw std::runtime_error("stored records are " + std::to_string(data.size()) + " bytes, not " + std::to_string(size));
    return std::string(data);
  }
  if (compression == "zstd") return decompressExactly(Codec::kZstd, data, size);
  if (compression == "lz4") return decompressExactly(Codec::kLz4Frame, data, size);
  throw std::runtime_error("compression '" + compression + "' is not supported (zstd, lz4 or none)");
}

}  // namespace

const char* compressionName(Compression c) {
  switch (c) {
    case Compression::kZstd: return "zstd";
    case Compression::kLz4: return "lz4";
    case Compression::kNone: break;
  }
  return "";
}

Compression parseCompression(const std::string& name) {
  if (name == "zstd") return Compression::kZstd;
  if (name == "lz4") return Compression::kLz4;
  if (name.empty() || name == "none") return Compression::kNone;
  throw std::invalid_argument("compression '" + name + "': one of zstd, lz4, none");
}

// ---------------------------------------------------------------------------------------
// Writer

Writer::Writer(std::filesystem::path path, Options options)
    : path_(std::move(path)), partial_(path_.string() + ".partial"), options_(std::move(options)) {
  if (path_.has_parent_path()) std::filesystem::create_directories(path_.parent_path());
  out_.open(partial_, std::ios::binary | std::ios::trunc);
  if (!out_) throw core::FileError(partial_, "cannot create");
  put(std::string(kMagic, 8));
  put(record(kHeader, Out().str(options_.profile).str(options_.library).s));
}

Writer::~Writer() {
  try {
    close();
  } catch (const std::exception& e) {
    core::logError(std::string("mcap: ") + e.what());
  }
}

void Writer::put(const std::string& bytes) {
  out_.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!out_) throw core::FileError(partial_, "write failed at byte " + std::to_string(pos_));
  pos_ += bytes.size();
}

std::uint16_t Writer::addSchema(const std::string& name, const std::string& encoding, const std::string& data) {
  std::lock_guard<std::mutex> lock(mutex_);
  Schema s{static_cast<std::uint16_t>(schemas_.size() + 1), name, encoding, data};  // 0 = no schema
  const std::string r = schemaRecord(s);
  data_crc_ = crc32Of(r.data(), r.size(), data_crc_);
  put(r);
  schemas_.push_back(std::move(s));
  return schemas_.back().id;
}

std::uint16_t Writer::addChannel(std::uint16_t schema, const std::string& topic, const std::string& message_encoding,
                                 const std::map<std::string, std::string>& metadata) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (schema > schemas_.size()) throw std::invalid_argument("mcap: channel '" + topic + "' names schema " + std::to_string(schema) + ", not added");
  Channel c{static_cast<std::uint16_t>(channels_.size()), schema, topic, message_encoding, metadata};
  const std::string r = channelRecord(c);
  data_crc_ = crc32Of(r.data(), r.size(), data_crc_);
  put(r);
  channels_.push_back(std::move(c));
  return channels_.back().id;
}

void Writer::write(std::uint16_t channel, std::uint64_t log_time_ns, std::uint64_t publish_time_ns, const void* data,
                   std::size_t size) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (closed_) throw std::logic_error("mcap: " + path_.string() + " is closed");
  if (channel >= channels_.size()) throw std::invalid_argument("mcap: message on channel " + std::to_string(channel) + ", not added");
  if (chunk_.empty()) chunk_start_ = chunk_end_ = log_time_ns;
  chunk_index_[channel].emplace_back(log_time_ns, chunk_.size());
  Out o;
  o.num(static_cast<std::uint8_t>(kMessage)).num(static_cast<std::uint64_t>(22 + size));
  o.num(channel).num(sequences_[channel]++).num(log_time_ns).num(publish_time_ns);
  chunk_ += o.s;
  chunk_.append(static_cast<const char*>(data), size);
  chunk_start_ = std::min(chunk_start_, log_time_ns), chunk_end_ = std::max(chunk_end_, log_time_ns);
  if (message_count_ == 0) start_ns_ = end_ns_ = log_time_ns;
  start_ns_ = std::min(start_ns_, log_time_ns), end_ns_ = std::max(end_ns_, log_time_ns);
  ++message_count_, ++channel_counts_[channel];
  if (chunk_.size() >= options_.chunk_size) flushChunk();
}

void Writer::flushChunk() {
  if (chunk_.empty()) return;
  const std::string packed = compress(options_.compression, chunk_);
  Out body;
  body.num(chunk_start_).num(chunk_end_).num(static_cast<std::uint64_t>(chunk_.size())).num(crc32Of(chunk_.data(), chunk_.size()));
  body.str(compressionName(options_.compression)).num(static_cast<std::uint64_t>(packed.size()));
  // The record's length covers the packed records that follow its fields.
  Out chunk_head;
  chunk_head.num(static_cast<std::uint8_t>(kChunk)).num(static_cast<std::uint64_t>(body.s.size() + packed.size()));
  const std::uint64_t chunk_offset = pos_;
  const std::string r = chunk_head.s + body.s;
  data_crc_ = crc32Of(r.data(), r.size(), data_crc_);
  data_crc_ = crc32Of(packed.data(), packed.size(), data_crc_);
  put(r);
  put(packed);
  const std::uint64_t chunk_length = pos_ - chunk_offset;
  // One Message Index record per channel in the chunk.
  std::map<std::uint16_t, std::uint64_t> index_offsets;
  for (const auto& [channel, entries] : chunk_index_) {
    Out list;
    for (const auto& [t, off] : entries) list.num(t).num(off);
    index_offsets[channel] = pos_;
    const std::string ir = record(kMessageIndex, Out().num(channel).str(list.s).s);
    data_crc_ = crc32Of(ir.data(), ir.size(), data_crc_);
    put(ir);
  }
  Out ci;
  ci.num(chunk_start_).num(chunk_end_).num(chunk_offset).num(chunk_length);
  Out offsets;
  for (const auto& [channel, off] : index_offsets) offsets.num(channel).num(off);
  ci.str(offsets.s).num(pos_ - chunk_offset - chunk_length).str(compressionName(options_.compression));
  ci.num(static_cast<std::uint64_t>(packed.size())).num(static_cast<std::uint64_t>(chunk_.size()));
  chunk_indexes_.push_back(record(kChunkIndex, ci.s));
  ++chunk_count_;
  chunk_.clear();
  chunk_index_.clear();
}

void Writer::close() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (closed_) return;
  closed_ = true;
  flushChunk();
  put(record(kDataEnd, Out().num(data_crc_).s));
  // Summary: schemas, channels, statistics, chunk indexes, each group located by a Summary
  // Offset record.
  const std::uint64_t summary_start = pos_;
  std::uint32_t summary_crc = 0;
  std::vector<std::string> offsets;
  const auto group = [&](Op op, const std::vector<std::string>& records) {
    if (records.empty()) return;
    const std::uint64_t start = pos_;
    for (const auto& r : records) {
      summary_crc = crc32Of(r.data(), r.size(), summary_crc);
      put(r);
    }
    offsets.push_back(record(kSummaryOffset, Out().num(static_cast<std::uint8_t>(op)).num(start).num(pos_ - start).s));
  };
  std::vector<std::string> rs;
  for (const auto& s : schemas_) rs.push_back(schemaRecord(s));
  group(kSchema, rs);
  rs.clear();
  for (const auto& c : channels_) rs.push_back(channelRecord(c));
  group(kChannel, rs);
  Out stats;
  stats.num(message_count_).num(static_cast<std::uint16_t>(schemas_.size())).num(static_cast<std::uint32_t>(channels_.size()));
  stats.num(std::uint32_t{0}).num(std::uint32_t{0}).num(chunk_count_).num(start_ns_).num(end_ns_);
  Out counts;
  for (const auto& [channel, n] : channel_counts_) counts.num(channel).num(n);
  stats.str(counts.s);
  group(kStatistics, {record(kStatistics, stats.s)});
  group(kChunkIndex, chunk_indexes_);
  const std::uint64_t summary_offset_start = pos_;
  for (const auto& r : offsets) {
    summary_crc = crc32Of(r.data(), r.size(), summary_crc);
    put(r);
  }
  // The footer's CRC covers the summary through the footer's own offset fields.
  Out footer_head;
  footer_head.num(static_cast<std::uint8_t>(kFooter)).num(std::uint64_t{20}).num(summary_start).num(summary_offset_start);
  summary_crc = crc32Of(footer_head.s.data(), footer_head.s.size(), summary_crc);
  put(footer_head.s);
  put(Out().num(summary_crc).s);
  put(std::string(kMagic, 8));
  out_.close();
  if (!out_) throw core::FileError(partial_, "close failed");
  std::filesystem::rename(partial_, path_);
}

// ---------------------------------------------------------------------------------------
// Reader

Reader::Reader(std::filesystem::path path, bool check_crcs) : BagFile(std::move(path)), check_crcs_(check_crcs) {
  const int fd = ::open(path_.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw core::FileError(path_, std::string("cannot open: ") + std::strerror(errno));
  const off_t end = ::lseek(fd, 0, SEEK_END);
  if (end < 0) {
    ::close(fd);
    fail("cannot seek");
  }
  size_ = static_cast<std::uint64_t>(end);
  // The file mapped once: records are read in place, and stored chunks' messages are views.
  if (size_ > 0) {
    void* m = ::mmap(nullptr, size_, PROT_READ, MAP_PRIVATE, fd, 0);
    if (m == MAP_FAILED) {
      ::close(fd);
      fail(std::string("cannot map: ") + std::strerror(errno));
    }
    const std::uint64_t n = size_;
    mapping_ = std::shared_ptr<const void>(m, [n](const void* p) { ::munmap(const_cast<void*>(p), n); });
    map_ = static_cast<const char*>(m);
  }
  ::close(fd);
  {
    const std::uint64_t footer_size = kRecordHeader + 20 + 8;
    if (size_ < 8 || readAt(0, 8) != std::string(kMagic, 8)) fail("not an MCAP file (no leading magic)");
    try {
      const std::string_view head = readAt(8, kRecordHeader);
      In hh(head.data(), head.size(), recordName(kHeader, 8));
      if (hh.num<std::uint8_t>() != kHeader) fail("the first record is not a Header");
      const std::uint64_t len = hh.num<std::uint64_t>();
      const std::string_view body = readAt(8 + kRecordHeader, len);
      In b(body.data(), body.size(), recordName(kHeader, 8));
      profile_ = b.str();
    } catch (const std::runtime_error& e) {
      if (dynamic_cast<const core::FileError*>(&e)) throw;
      fail(e.what());
    }
    if (size_ < 8 + footer_size || readAt(size_ - 8, 8) != std::string(kMagic, 8)) {
      fail("no footer and trailing magic: the file is truncated (a recording that was not closed?)");
    }
    const std::string_view footer = readAt(size_ - footer_size, footer_size - 8);
    In f(footer.data(), footer.size(), recordName(kFooter, size_ - footer_size));
    if (f.num<std::uint8_t>() != kFooter || f.num<std::uint64_t>() != 20) fail("the record before the trailing magic is not a Footer");
    const auto summary_start = f.num<std::uint64_t>();
    const auto summary_offset_start = f.num<std::uint64_t>();
    const auto summary_crc = f.num<std::uint32_t>();
    if (summary_start == 0) {
      scanDataSection();
    } else {
      readSummary(summary_start, summary_crc);
    }
    (void)summary_offset_start;  // the summary is read whole; its offsets are for partial readers
    sortMessages();
  }
}

Reader::~Reader() = default;

std::string_view Reader::readAt(std::uint64_t offset, std::uint64_t size) const {
  if (offset > size_ || size > size_ - offset) {
    fail(std::to_string(size) + " bytes at byte " + std::to_string(offset) + " lie beyond the end of the file (" + std::to_string(size_) +
         " bytes): truncated or a bad offset");
  }
  return std::string_view(map_ + offset, size);
}

namespace {

Schema parseSchema(In& in) {
  Schema s;
  s.id = in.num<std::uint16_t>();
  s.name = in.str();
  s.encoding = in.str();
  s.data = in.str();
  return s;
}

Channel parseChannel(In& in) {
  Channel c;
  c.id = in.num<std::uint16_t>();
  c.schema_id = in.num<std::uint16_t>();
  c.topic = in.str();
  c.message_encoding = in.str();
  c.metadata = in.map();
  return c;
}

MessageEntry parseMessageHead(In& in) {
  MessageEntry m;
  m.channel = in.num<std::uint16_t>();
  m.sequence = in.num<std::uint32_t>();
  m.log_time_ns = in.num<std::uint64_t>();
  m.publish_time_ns = in.num<std::uint64_t>();
  return m;
}

}  // namespace

void Reader::readSummary(std::uint64_t summary_start, std::uint32_t crc) {
  const std::uint64_t footer_at = size_ - (kRecordHeader + 20 + 8);
  if (summary_start > footer_at) fail("the footer's summary_start " + std::to_string(summary_start) + " is beyond the footer");
  const std::string_view summary = readAt(summary_start, footer_at - summary_start);
  if (crc != 0) {
    std::uint32_t c = crc32Of(summary.data(), summary.size());
    const std::string_view footer_fields = readAt(footer_at, kRecordHeader + 16);
    c = crc32Of(footer_fields.data(), footer_fields.size(), c);
    if (c != crc) fail("summary CRC mismatch (footer says " + std::to_string(crc) + ", the bytes give " + std::to_string(c) + ")");
  }
  std::vector<std::tuple<std::uint64_t, std::uint64_t, std::map<std::uint16_t, std::uint64_t>, std::uint64_t>> chunks;
  In in(summary.data(), summary.size(), "summary section");
  while (!in.done()) {
    const std::uint64_t at = summary_start + (in.here() - summary.data());
    const auto op = in.num<std::uint8_t>();
    const auto len = in.num<std::uint64_t>();
    const std::string name = recordName(op, at);
    try {
      In r(in.here(), std::min<std::uint64_t>(len, in.left()), name);
      in.skip(len);
      if (op == kSchema) {
        Schema s = parseSchema(r);
        schemas_[s.id] = std::move(s);
      } else if (op == kChannel) {
        Channel c = parseChannel(r);
        channels_[c.id] = std::move(c);
      } else if (op == kChunkIndex) {
        r.num<std::uint64_t>(), r.num<std::uint64_t>();
        const auto offset = r.num<std::uint64_t>(), length = r.num<std::uint64_t>();
        const std::string offs = r.str();
        In o(offs.data(), offs.size(), name);
        std::map<std::uint16_t, std::uint64_t> index_offsets;
        while (!o.done()) {
          const auto ch = o.num<std::uint16_t>();
          index_offsets[ch] = o.num<std::uint64_t>();
        }
        chunks.emplace_back(offset, length, std::move(index_offsets), r.num<std::uint64_t>());
      }
    } catch (const std::runtime_error& e) {
      if (dynamic_cast<const core::FileError*>(&e)) throw;
      fail(e.what());
    }
  }
  for (const auto& [offset, length, index_offsets, index_length] : chunks) indexChunk(offset, index_offsets, index_length);
  // Messages outside chunks are only found by a scan; a file with a summary but no chunk
  // indexes has them so.
  if (chunks.empty()) scanDataSection();
}

void Reader::indexChunk(std::uint64_t chunk_offset, const std::map<std::uint16_t, std::uint64_t>& index_offsets, std::uint64_t index_length) {
  if (index_offsets.empty() || index_length == 0) {  // no message indexes: read the chunk itself
    const Chunk chunk = chunkRecords(chunk_offset);
    const std::string_view records = chunk.records;
    In in(records.data(), records.size(), recordName(kChunk, chunk_offset));
    while (!in.done()) {
      const std::uint64_t at = static_cast<std::uint64_t>(in.here() - records.data());
      const auto op = in.num<std::uint8_t>();
      const auto len = in.num<std::uint64_t>();
      In r(in.here(), std::min<std::uint64_t>(len, in.left()), recordName(op, at) + " in the chunk at byte " + std::to_string(chunk_offset));
      in.skip(len);
      if (op == kMessage) {
        MessageEntry m = parseMessageHead(r);
        m.chunk = chunk_offset, m.offset = at;
        messages_.push_back(m);
      } else if (op == kSchema) {
        Schema s = parseSchema(r);
        schemas_.emplace(s.id, s);
      } else if (op == kChannel) {
        Channel c = parseChannel(r);
        channels_.emplace(c.id, c);
      }
    }
    return;
  }
  for (const auto& [channel, off] : index_offsets) {
    const std::string_view head = readAt(off, kRecordHeader);
    In h(head.data(), head.size(), recordName(kMessageIndex, off));
    if (h.num<std::uint8_t>() != kMessageIndex) fail(recordName(head[0], off) + " is where the chunk index says a Message Index is");
    const std::string_view body = readAt(off + kRecordHeader, h.num<std::uint64_t>());
    In r(body.data(), body.size(), recordName(kMessageIndex, off));
    if (r.num<std::uint16_t>() != channel) fail(recordName(kMessageIndex, off) + " is not of channel " + std::to_string(channel));
    const std::string list = r.str();
    In l(list.data(), list.size(), recordName(kMessageIndex, off));
    while (!l.done()) {
      MessageEntry m;
      m.channel = channel;
      m.log_time_ns = l.num<std::uint64_t>();
      m.offset = l.num<std::uint64_t>();
      m.chunk = chunk_offset;
      messages_.push_back(m);
    }
  }
}

void Reader::scanDataSection() {
  std::uint64_t at = 8;
  std::uint32_t crc = crc32Of(kMagic, 8);
  for (;;) {
    const std::string_view head = readAt(at, kRecordHeader);
    const auto op = static_cast<std::uint8_t>(head[0]);
    std::uint64_t len;
    std::memcpy(&len, head.data() + 1, 8);
    const std::string name = recordName(op, at);
    if (op == kDataEnd) {
      const std::string_view body = readAt(at + kRecordHeader, len);
      In r(body.data(), body.size(), name);
      std::uint32_t want = 0;
      try {
        want = r.num<std::uint32_t>();
      } catch (const std::runtime_error& e) {
        fail(e.what());
      }
      if (want != 0 && want != crc) fail("data section CRC mismatch (Data End says " + std::to_string(want) + ", the bytes give " + std::to_string(crc) + ")");
      return;
    }
    if (op == kFooter) return;  // no Data End: nothing to check
    if (len > size_ - at - kRecordHeader) fail(name + " runs past the end of the file");
    if (op == kChunk) {
      indexChunk(at, {}, 0);
      const std::string_view all = readAt(at, kRecordHeader + len);
      crc = crc32Of(all.data(), all.size(), crc);
    } else {
      const std::string_view body = readAt(at + kRecordHeader, len);
      crc = crc32Of(head.data(), head.size(), crc);
      crc = crc32Of(body.data(), body.size(), crc);
      try {
        In r(body.data(), body.size(), name);
        if (op == kSchema) {
          Schema s = parseSchema(r);
          schemas_[s.id] = std::move(s);
        } else if (op == kChannel) {
          Channel c = parseChannel(r);
          channels_[c.id] = std::move(c);
        } else if (op == kMessage) {
          MessageEntry m = parseMessageHead(r);
          m.chunk = 0, m.offset = at;
          messages_.push_back(m);
        }
      } catch (const std::runtime_error& e) {
        if (dynamic_cast<const core::FileError*>(&e)) throw;
        fail(e.what());
      }
    }
    at += kRecordHeader + len;
  }
}

Reader::Chunk Reader::chunkRecords(std::uint64_t chunk_offset) const {
  {
    std::lock_guard<std::mutex> lock(cache_mutex_);
    for (const auto& [off, chunk] : cache_) {
      if (off == chunk_offset) return chunk;
    }
  }
  const std::string name = recordName(kChunk, chunk_offset);
  const std::string_view head = readAt(chunk_offset, kRecordHeader);
  if (static_cast<std::uint8_t>(head[0]) != kChunk) fail(recordName(head[0], chunk_offset) + " is where a Chunk should be");
  std::uint64_t len;
  std::memcpy(&len, head.data() + 1, 8);
  const std::string_view body = readAt(chunk_offset + kRecordHeader, len);
  Chunk chunk;
  try {
    In r(body.data(), body.size(), name);
    r.num<std::uint64_t>(), r.num<std::uint64_t>();
    const auto uncompressed = r.num<std::uint64_t>();
    const auto crc = r.num<std::uint32_t>();
    const std::string compression = r.str();
    const std::string_view packed = r.view(r.num<std::uint64_t>());
    if (compression.empty()) {  // stored: the records in place
      if (packed.size() != uncompressed) throw std::runtime_error("stored records are " + std::to_string(packed.size()) + " bytes, not " + std::to_string(uncompressed));
      chunk = {mapping_, packed};
    } else {
      auto raw = std::make_shared<const std::string>(decompress(compression, packed, uncompressed));
      chunk = {raw, *raw};
    }
    // Checked on the chunk's first load; a chunk read again after leaving the cache was fine.
    bool checked;
    {
      std::lock_guard<std::mutex> lock(cache_mutex_);
      checked = crc_checked_.count(chunk_offset) > 0;
    }
    if (crc != 0 && check_crcs_ && !checked && crc32Of(chunk.records.data(), chunk.records.size()) != crc) throw std::runtime_error("CRC mismatch of its uncompressed records");
  } catch (const std::runtime_error& e) {
    if (dynamic_cast<const core::FileError*>(&e)) throw;
    fail(name + ": " + e.what());
  }
  std::lock_guard<std::mutex> lock(cache_mutex_);
  crc_checked_.insert(chunk_offset);
  cache_.emplace_back(chunk_offset, chunk);
  if (cache_.size() > 4) cache_.erase(cache_.begin());
  return chunk;
}

BagFile::Bytes Reader::view(const MessageEntry& e) const {
  if (e.chunk == 0) {  // a Message record in the data section itself
    const std::string_view head = readAt(e.offset, kRecordHeader);
    std::uint64_t len;
    std::memcpy(&len, head.data() + 1, 8);
    if (static_cast<std::uint8_t>(head[0]) != kMessage || len < 22) fail(recordName(head[0], e.offset) + " is not a Message");
    return {mapping_, readAt(e.offset + kRecordHeader + 22, len - 22)};
  }
  const Chunk chunk = chunkRecords(e.chunk);
  const std::string_view records = chunk.records;
  const std::string where = "the Message at byte " + std::to_string(e.offset) + " of " + recordName(kChunk, e.chunk);
  if (e.offset > records.size() || records.size() - e.offset < kRecordHeader + 22) fail(where + " lies beyond the chunk's records");
  const char* p = records.data() + e.offset;
  std::uint64_t len;
  std::memcpy(&len, p + 1, 8);
  if (static_cast<std::uint8_t>(p[0]) != kMessage || len < 22 || len > records.size() - e.offset - kRecordHeader) {
    fail(where + " is not a well-formed Message record");
  }
  std::uint16_t channel;
  std::memcpy(&channel, p + kRecordHeader, 2);
  if (channel != e.channel) fail(where + " is of channel " + std::to_string(channel) + ", the index says " + std::to_string(e.channel));
  return {chunk.keep, std::string_view(p + kRecordHeader + 22, len - 22)};
}

}  // namespace semfuse::io::mcap

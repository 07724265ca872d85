#include "semfuse/io/decompress.hpp"

#include <bzlib.h>
#include <lz4frame.h>
#include <zlib.h>
#include <zstd.h>

#include <algorithm>
#include <memory>
#include <stdexcept>

namespace semfuse::io {

namespace {

/// The output buffer: starts at what the input plausibly expands to and doubles up to `size`.
class Output {
 public:
  Output(std::uint64_t size, std::size_t input) : size_(size) {
    out_.resize(static_cast<std::size_t>(std::min<std::uint64_t>(size, std::max<std::uint64_t>(1u << 20, 8ull * input))));
  }
  char* free() { return out_.data() + used_; }
  std::size_t room() const { return out_.size() - used_; }
  void produced(std::size_t n) { used_ += n; }
  /// Grows when full; false when it already holds `size` bytes.
  bool grow() {
    if (room() > 0) return true;
    if (out_.size() >= size_) return false;
    out_.resize(static_cast<std::size_t>(std::min<std::uint64_t>(size_, 2ull * out_.size())));
    return true;
  }
  std::size_t used() const { return used_; }
  std::string take() {
    out_.resize(used_);
    return std::move(out_);
  }

 private:
  std::uint64_t size_;
  std::string out_;
  std::size_t used_ = 0;
};

std::string zstd(std::string_view data, std::uint64_t size) {
  const unsigned long long declared = ZSTD_getFrameContentSize(data.data(), data.size());
  if (declared == ZSTD_CONTENTSIZE_ERROR) throw std::runtime_error("zstd: not a zstd frame");
  if (declared != ZSTD_CONTENTSIZE_UNKNOWN && declared != size) {
    throw std::runtime_error("zstd frame holds " + std::to_string(declared) + " bytes, the record says " + std::to_string(size));
  }
  std::unique_ptr<ZSTD_DStream, decltype(&ZSTD_freeDStream)> s(ZSTD_createDStream(), ZSTD_freeDStream);
  Output out(size, data.size());
  ZSTD_inBuffer in{data.data(), data.size(), 0};
  for (;;) {
    if (!out.grow()) break;
    ZSTD_outBuffer o{out.free(), out.room(), 0};
    const std::size_t rc = ZSTD_decompressStream(s.get(), &o, &in);
    if (ZSTD_isError(rc)) throw std::runtime_error(std::string("zstd: ") + ZSTD_getErrorName(rc));
    out.produced(o.pos);
    if (rc == 0 || (o.pos == 0 && in.pos == in.size)) break;  // frame done, or no progress
  }
  return out.take();
}

std::string lz4(std::string_view data, std::uint64_t size) {
  LZ4F_dctx* raw = nullptr;
  if (LZ4F_isError(LZ4F_createDecompressionContext(&raw, LZ4F_VERSION))) throw std::runtime_error("lz4: no context");
  std::unique_ptr<LZ4F_dctx, decltype(&LZ4F_freeDecompressionContext)> ctx(raw, LZ4F_freeDecompressionContext);
  Output out(size, data.size());
  std::size_t in_pos = 0;
  for (;;) {
    if (!out.grow()) break;
    std::size_t in_n = data.size() - in_pos, out_n = out.room();
    const std::size_t rc = LZ4F_decompress(ctx.get(), out.free(), &out_n, data.data() + in_pos, &in_n, nullptr);
    if (LZ4F_isError(rc)) throw std::runtime_error(std::string("lz4: ") + LZ4F_getErrorName(rc));
    in_pos += in_n;
    out.produced(out_n);
    if (rc == 0 || (in_n == 0 && out_n == 0)) break;  // frame done, or no progress
  }
  return out.take();
}

std::string bzip2(std::string_view data, std::uint64_t size) {
  bz_stream s{};
  if (BZ2_bzDecompressInit(&s, 0, 0) != BZ_OK) throw std::runtime_error("bz2: no stream");
  Output out(size, data.size());
  s.next_in = const_cast<char*>(data.data());
  s.avail_in = static_cast<unsigned int>(std::min<std::size_t>(data.size(), 0xFFFFFFFFu));
  int rc = BZ_OK;
  for (;;) {
    if (!out.grow()) break;
    s.next_out = out.free();
    s.avail_out = static_cast<unsigned int>(std::min<std::size_t>(out.room(), 0xFFFFFFFFu));
    const unsigned int before = s.avail_out;
    rc = BZ2_bzDecompress(&s);
    out.produced(before - s.avail_out);
    if (rc != BZ_OK || (before == s.avail_out && s.avail_in == 0)) break;
  }
  BZ2_bzDecompressEnd(&s);
  if (rc != BZ_OK && rc != BZ_STREAM_END) throw std::runtime_error("bz2: corrupt data (code " + std::to_string(rc) + ")");
  return out.take();
}

/// Raw deflate (zip's method 8, no zlib header), as .npz entries hold it.
std::string deflateRaw(std::string_view data, std::uint64_t size) {
  z_stream zs{};
  if (inflateInit2(&zs, -15) != Z_OK) throw std::runtime_error("deflate: no stream");
  Output out(size, data.size());
  zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(data.data()));
  zs.avail_in = static_cast<uInt>(std::min<std::size_t>(data.size(), 0xFFFFFFFFu));
  int rc = Z_OK;
  for (;;) {
    if (!out.grow()) break;
    zs.next_out = reinterpret_cast<Bytef*>(out.free());
    zs.avail_out = static_cast<uInt>(std::min<std::size_t>(out.room(), 0xFFFFFFFFu));
    const uInt before = zs.avail_out;
    rc = inflate(&zs, Z_NO_FLUSH);
    out.produced(before - zs.avail_out);
    if (rc != Z_OK || (before == zs.avail_out && zs.avail_in == 0)) break;
  }
  inflateEnd(&zs);
  if (rc != Z_OK && rc != Z_STREAM_END) throw std::runtime_error("deflate: corrupt data (code " + std::to_string(rc) + ")");
  return out.take();
}

}  // namespace

std::string decompressExactly(Codec codec, std::string_view data, std::uint64_t size) {
  if (size > kMaxChunkBytes) throw std::runtime_error("a chunk of " + std::to_string(size) + " bytes is beyond the " + std::to_string(kMaxChunkBytes >> 20) + " MiB limit");
  const std::string out = codec == Codec::kZstd       ? zstd(data, size)
                          : codec == Codec::kLz4Frame ? lz4(data, size)
                          : codec == Codec::kBzip2    ? bzip2(data, size)
                                                      : deflateRaw(data, size);
  if (out.size() != size) throw std::runtime_error("the data expand to " + std::to_string(out.size()) + " bytes, the record says " + std::to_string(size));
  return out;
}

}  // namespace semfuse::io

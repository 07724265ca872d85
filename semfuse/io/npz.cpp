#include "semfuse/io/npz.hpp"

#include <zlib.h>

#include <cstring>
#include <stdexcept>

#include "semfuse/core/error.hpp"
#include "semfuse/io/decompress.hpp"
#include "semfuse/io/file_util.hpp"

namespace semfuse::io {

using core::FileError;

template <> const char* npyDescr<float>() { return "<f4"; }
template <> const char* npyDescr<double>() { return "<f8"; }
template <> const char* npyDescr<std::uint8_t>() { return "|u1"; }
template <> const char* npyDescr<std::uint16_t>() { return "<u2"; }
template <> const char* npyDescr<std::uint32_t>() { return "<u4"; }
template <> const char* npyDescr<std::int32_t>() { return "<i4"; }
template <> const char* npyDescr<std::int16_t>() { return "<i2"; }

std::size_t NpyArray::count() const {
  std::size_t n = 1;
  for (auto s : shape) n *= s;
  return n;
}

std::size_t NpyArray::itemSize() const {
  return descr.size() >= 3 ? static_cast<std::size_t>(std::stoul(descr.substr(2))) : 0;
}

template <typename T>
std::vector<T> NpyArray::as() const {
  if (descr != npyDescr<T>()) {
    throw std::invalid_argument(std::string("npy array of dtype ") + descr + " read as " +
                                npyDescr<T>());
  }
  std::vector<T> out(count());
  std::memcpy(out.data(), data.data(), out.size() * sizeof(T));
  return out;
}

template <typename T>
NpyArray makeNpyArray(const std::vector<T>& values, std::vector<std::size_t> shape) {
  NpyArray a{npyDescr<T>(), std::move(shape), {}};
  if (a.count() != values.size()) {
    throw std::invalid_argument("makeNpyArray: shape holds " + std::to_string(a.count()) +
                                " values, data has " + std::to_string(values.size()));
  }
  a.data.resize(values.size() * sizeof(T));
  std::memcpy(a.data.data(), values.data(), a.data.size());
  return a;
}

#define SEMFUSE_NPY_TYPE(T)                                                     \
  template std::vector<T> NpyArray::as<T>() const;                              \
  template NpyArray makeNpyArray<T>(const std::vector<T>&, std::vector<std::size_t>);
SEMFUSE_NPY_TYPE(float)
SEMFUSE_NPY_TYPE(double)
SEMFUSE_NPY_TYPE(std::uint8_t)
SEMFUSE_NPY_TYPE(std::uint16_t)
SEMFUSE_NPY_TYPE(std::uint32_t)
SEMFUSE_NPY_TYPE(std::int32_t)
SEMFUSE_NPY_TYPE(std::int16_t)
#undef SEMFUSE_NPY_TYPE

namespace {

std::string npyBytes(const NpyArray& a) {
  // Python tuple syntax: (3,) for one dimension, (3, 4) for more.
  std::string shape = "(";
  for (std::size_t i = 0; i < a.shape.size(); ++i) {
    shape += std::to_string(a.shape[i]) + (i + 1 < a.shape.size() ? ", " : "");
  }
  shape += a.shape.size() == 1 ? ",)" : ")";
  std::string header = "{'descr': '" + a.descr + "', 'fortran_order': False, 'shape': " + shape + ", }";
  const std::size_t total = 10 + header.size() + 1;
  header.append((64 - total % 64) % 64, ' ');
  header += '\n';
  std::string out("\x93NUMPY\x01\x00", 8);
  const auto len = static_cast<std::uint16_t>(header.size());
  out.push_back(static_cast<char>(len & 0xff));
  out.push_back(static_cast<char>(len >> 8));
  out += header;
  out.append(a.data.data(), a.data.size());
  return out;
}

void put16(std::string& s, std::uint16_t v) { s.append(reinterpret_cast<const char*>(&v), 2); }
void put32(std::string& s, std::uint32_t v) { s.append(reinterpret_cast<const char*>(&v), 4); }
std::uint16_t get16(const char* p) { std::uint16_t v; std::memcpy(&v, p, 2); return v; }
std::uint32_t get32(const char* p) { std::uint32_t v; std::memcpy(&v, p, 4); return v; }

std::string deflateRaw(const std::string& in, int level) {
  z_stream zs{};
  if (deflateInit2(&zs, level, Z_DEFLATED, -15, 8, Z_DEFAULT_STRATEGY) != Z_OK) {
    throw std::runtime_error("zlib deflateInit2 failed");
  }
  std::string out(deflateBound(&zs, in.size()), '\0');
  zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(in.data()));
  zs.avail_in = static_cast<uInt>(in.size());
  zs.next_out = reinterpret_cast<Bytef*>(out.data());
  zs.avail_out = static_cast<uInt>(out.size());
  const int rc = deflate(&zs, Z_FINISH);
  out.resize(zs.total_out);
  deflateEnd(&zs);
  if (rc != Z_STREAM_END) throw std::runtime_error("zlib deflate failed");
  return out;
}

std::string inflateRaw(const char* in, std::size_t n, std::size_t out_size,
                       const std::filesystem::path& path, const std::string& name) {
  try {
    // Grows with the data: a forged size in the zip header costs nothing (found by fuzz_clouds).
    return decompressExactly(Codec::kDeflateRaw, std::string_view(in, n), out_size);
  } catch (const std::runtime_error& e) {
    throw FileError(path, "array '" + name + "': corrupt compressed data (" + e.what() + ")");
  }
}

NpyArray parseNpy(const std::string& bytes, const std::filesystem::path& path,
                  const std::string& name) {
  auto bad = [&](const std::string& why) -> FileError {
    return FileError(path, "array '" + name + "': " + why);
  };
  if (bytes.size() < 10 || bytes.compare(0, 6, "\x93NUMPY") != 0) throw bad("not a .npy array");
  const std::size_t hlen = static_cast<unsigned char>(bytes[8]) | (static_cast<unsigned char>(bytes[9]) << 8);
  if (bytes[6] != 1 || 10 + hlen > bytes.size()) throw bad("unsupported .npy version or short header");
  const std::string header = bytes.substr(10, hlen);
  NpyArray a;
  const auto d = header.find("'descr': '");
  if (d == std::string::npos) throw bad("no descr");
  a.descr = header.substr(d + 10, header.find('\'', d + 10) - d - 10);
  if (header.find("'fortran_order': False") == std::string::npos) throw bad("fortran order not supported");
  const auto s0 = header.find("'shape': (");
  if (s0 == std::string::npos) throw bad("no shape");
  const std::string shape = header.substr(s0 + 10, header.find(')', s0) - s0 - 10);
  std::size_t pos = 0;
  while (pos < shape.size()) {
    while (pos < shape.size() && (shape[pos] == ' ' || shape[pos] == ',')) ++pos;
    if (pos >= shape.size()) break;
    std::size_t used = 0;
    a.shape.push_back(std::stoul(shape.substr(pos), &used));
    pos += used;
  }
  const std::size_t need = a.count() * a.itemSize();
  if (bytes.size() - 10 - hlen != need) {
    throw bad("holds " + std::to_string(bytes.size() - 10 - hlen) + " data bytes, shape and dtype need " +
              std::to_string(need));
  }
  a.data.assign(bytes.begin() + static_cast<std::ptrdiff_t>(10 + hlen), bytes.end());
  return a;
}

}  // namespace

void writeNpz(const std::filesystem::path& path, const std::map<std::string, NpyArray>& arrays,
              int level) {
  std::string zip, central;
  for (const auto& [name, array] : arrays) {
    const std::string file = name + ".npy";
    const std::string raw = npyBytes(array);
    const std::string packed = deflateRaw(raw, level);
    const auto crc = static_cast<std::uint32_t>(
        crc32(0L, reinterpret_cast<const Bytef*>(raw.data()), static_cast<uInt>(raw.size())));
    const auto offset = static_cast<std::uint32_t>(zip.size());
    put32(zip, 0x04034b50); put16(zip, 20); put16(zip, 0); put16(zip, 8);
    put16(zip, 0); put16(zip, 0x21);  // DOS time 00:00, date 1980-01-01: deterministic output
    put32(zip, crc); put32(zip, static_cast<std::uint32_t>(packed.size()));
    put32(zip, static_cast<std::uint32_t>(raw.size()));
    put16(zip, static_cast<std::uint16_t>(file.size())); put16(zip, 0);
    zip += file;
    zip += packed;
    put32(central, 0x02014b50); put16(central, 20); put16(central, 20); put16(central, 0);
    put16(central, 8); put16(central, 0); put16(central, 0x21); put32(central, crc);
    put32(central, static_cast<std::uint32_t>(packed.size()));
    put32(central, static_cast<std::uint32_t>(raw.size()));
    put16(central, static_cast<std::uint16_t>(file.size())); put16(central, 0); put16(central, 0);
    put16(central, 0); put16(central, 0); put32(central, 0); put32(central, offset);
    central += file;
  }
  const auto cd_offset = static_cast<std::uint32_t>(zip.size());
  zip += central;
  put32(zip, 0x06054b50); put16(zip, 0); put16(zip, 0);
  put16(zip, static_cast<std::uint16_t>(arrays.size()));
  put16(zip, static_cast<std::uint16_t>(arrays.size()));
  put32(zip, static_cast<std::uint32_t>(central.size())); put32(zip, cd_offset); put16(zip, 0);
  atomicWriteText(path, zip);
}

std::map<std::string, NpyArray> readNpz(const std::filesystem::path& path) {
  const std::vector<char> bytes = readBinaryFile(path);
  const std::size_t n = bytes.size();
  if (n < 22) throw FileError(path, "too short for a zip archive (truncated?)");
  std::size_t eocd = n - 22;
  while (eocd > 0 && get32(bytes.data() + eocd) != 0x06054b50) --eocd;
  if (get32(bytes.data() + eocd) != 0x06054b50) throw FileError(path, "no zip end record (truncated?)");
  const std::size_t entries = get16(bytes.data() + eocd + 10);
  std::size_t cd = get32(bytes.data() + eocd + 16);
  std::map<std::string, NpyArray> arrays;
  for (std::size_t e = 0; e < entries; ++e) {
    if (cd + 46 > n || get32(bytes.data() + cd) != 0x02014b50) {
      throw FileError(path, "zip central directory entry " + std::to_string(e) + " corrupt");
    }
    const char* c = bytes.data() + cd;
    const std::uint16_t method = get16(c + 10);
    const std::uint32_t crc = get32(c + 16), comp = get32(c + 20), raw_size = get32(c + 24);
    const std::size_t name_len = get16(c + 28), extra = get16(c + 30), comment = get16(c + 32);
    const std::size_t local = get32(c + 42);
    if (cd + 46 + name_len > n) throw FileError(path, "zip central directory entry " + std::to_string(e) + ": its name runs past the end");
    std::string name(c + 46, name_len);
    cd += 46 + name_len + extra + comment;
    if (local + 30 > n) throw FileError(path, "'" + name + "': local header beyond the end");
    const char* l = bytes.data() + local;
    const std::size_t data_at = local + 30 + get16(l + 26) + get16(l + 28);
    if (data_at + comp > n) throw FileError(path, "'" + name + "': data beyond the end (truncated?)");
    if (name.size() > 4 && name.compare(name.size() - 4, 4, ".npy") == 0) name.resize(name.size() - 4);
    std::string raw;
    if (method == 0) {
      raw.assign(bytes.data() + data_at, comp);
    } else if (method == 8) {
      raw = inflateRaw(bytes.data() + data_at, comp, raw_size, path, name);
    } else {
      throw FileError(path, "'" + name + "': zip method " + std::to_string(method) + " unsupported");
    }
    const auto got = static_cast<std::uint32_t>(
        crc32(0L, reinterpret_cast<const Bytef*>(raw.data()), static_cast<uInt>(raw.size())));
    if (got != crc) throw FileError(path, "array '" + name + "': CRC mismatch (corrupt file)");
    arrays.emplace(name, parseNpy(raw, path, name));
  }
  return arrays;
}

}  // namespace semfuse::io

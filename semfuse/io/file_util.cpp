#include "semfuse/io/file_util.hpp"

#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <fstream>
#include <sstream>

#include "semfuse/core/error.hpp"

namespace semfuse::io {

using core::FileError;

std::vector<char> readBinaryFile(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) throw FileError(path, "cannot open for reading");
  const std::streamsize size = in.tellg();
  if (size < 0) throw FileError(path, "cannot determine size");
  std::vector<char> bytes(static_cast<std::size_t>(size));
  in.seekg(0);
  if (size > 0 && !in.read(bytes.data(), size)) throw FileError(path, "read failed");
  return bytes;
}

std::string readTextFile(const std::filesystem::path& path) {
  const std::vector<char> bytes = readBinaryFile(path);
  return std::string(bytes.begin(), bytes.end());
}

std::string contentDigest(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw FileError(path, "cannot open for reading");
  std::uint64_t h = 14695981039346656037ull;  // FNV-1a's offset basis and prime
  std::vector<char> buf(1 << 16);
  while (in) {
    in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
    for (std::streamsize i = 0; i < in.gcount(); ++i) {
      h = (h ^ static_cast<unsigned char>(buf[static_cast<std::size_t>(i)])) * 1099511628211ull;
    }
  }
  if (in.bad()) throw FileError(path, "read failed");
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(h));
  return hex;
}

void atomicWrite(const std::filesystem::path& path,
                 const std::function<void(std::ostream&)>& write) {
  static std::atomic<unsigned> counter{0};
  std::error_code ec;
  if (path.has_parent_path()) std::filesystem::create_directories(path.parent_path(), ec);
  if (ec) throw FileError(path, "cannot create folder: " + ec.message());
  const std::filesystem::path tmp = path.string() + ".tmp-" + std::to_string(::getpid()) +
                                    "-" + std::to_string(counter++);
  try {
    {
      std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
      if (!out) throw FileError(path, "cannot open temporary " + tmp.string() + " for writing");
      write(out);
      out.flush();
      if (!out) throw FileError(path, "write failed (disk full?)");
    }
    std::filesystem::rename(tmp, path, ec);
    if (ec) throw FileError(path, "cannot rename temporary into place: " + ec.message());
  } catch (...) {
    std::filesystem::remove(tmp, ec);
    throw;
  }
}

void atomicWriteBytes(const std::filesystem::path& path, const void* data, std::size_t size) {
  atomicWrite(path, [&](std::ostream& out) {
    out.write(static_cast<const char*>(data), static_cast<std::streamsize>(size));
  });
}

void atomicWriteText(const std::filesystem::path& path, const std::string& text) {
  atomicWriteBytes(path, text.data(), text.size());
}

std::vector<std::string> splitWhitespace(const std::string& line) {
  std::istringstream ss(line);
  std::vector<std::string> out;
  for (std::string tok; ss >> tok;) out.push_back(tok);
  return out;
}

std::optional<double> parseWholeDouble(const std::string& token) {
  std::size_t used = 0;
  double value = 0.0;
  try {
    value = std::stod(token, &used);
  } catch (const std::exception&) {
    return std::nullopt;
  }
  if (used != token.size() || token.empty()) return std::nullopt;
  return value;
}

double parseDouble(const std::string& token, const std::filesystem::path& path,
                   std::size_t line_no, std::size_t column) {
  const std::optional<double> value = parseWholeDouble(token);
  if (!value) {
    throw FileError(path, "line " + std::to_string(line_no) + ", value " +
                              std::to_string(column + 1) + ": '" + token + "' is not a number");
  }
  if (!std::isfinite(*value)) {
    throw FileError(path, "line " + std::to_string(line_no) + ", value " +
                              std::to_string(column + 1) + ": '" + token + "' is not finite");
  }
  return *value;
}

float narrowToFloat(double value, const std::filesystem::path& path, const std::string& what) {
  if (std::isfinite(value) && std::fabs(value) > std::numeric_limits<float>::max()) {
    char text[32];
    std::snprintf(text, sizeof text, "%g", value);
    throw FileError(path, what + " " + text + " is beyond float's range");
  }
  return static_cast<float>(value);
}

std::size_t parseCount(const std::string& token, const std::filesystem::path& path, std::size_t line_no, std::size_t column,
                       std::size_t max) {
  const double value = parseDouble(token, path, line_no, column);
  // Compared as doubles before the cast: a count beyond size_t's range would be undefined.
  if (value < 0 || value != std::floor(value) || value > static_cast<double>(max)) {
    throw FileError(path, "line " + std::to_string(line_no) + ", value " + std::to_string(column + 1) + ": '" + token +
                              "' is not a count from 0 to " + std::to_string(max));
  }
  return static_cast<std::size_t>(value);
}

}  // namespace semfuse::io

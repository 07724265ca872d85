#pragma once
/// Reading whole files with errors that name them, and atomic writes: results appear under
/// their final name only when complete (written to a temporary beside it, then renamed), so
/// a crash or a full disk never leaves a truncated result behind.

#include <filesystem>
#include <optional>
#include <functional>
#include <ostream>
#include <string>
#include <vector>

namespace semfuse::io {

/// The bytes of a file; core::FileError when it cannot be opened or read.
std::vector<char> readBinaryFile(const std::filesystem::path& path);
/// The text of a file; core::FileError when it cannot be opened or read.
std::string readTextFile(const std::filesystem::path& path);

/// A digest of a file's bytes (64-bit FNV-1a, as 16 hex digits): whether a cached result was
/// made from this very file (a network's weights), not a cryptographic hash. core::FileError
/// when it cannot be read.
std::string contentDigest(const std::filesystem::path& path);

/// Writes via `write` into "<path>.tmp-<pid>-<n>" and renames it onto `path`. Creates the
/// parent folder. On any failure (the callback throws, the stream fails) the temporary is
/// removed, `path` is left as it was, and core::FileError names the path.
void atomicWrite(const std::filesystem::path& path,
                 const std::function<void(std::ostream&)>& write);
void atomicWriteBytes(const std::filesystem::path& path, const void* data, std::size_t size);
void atomicWriteText(const std::filesystem::path& path, const std::string& text);

/// Splits a line on white space.
std::vector<std::string> splitWhitespace(const std::string& line);
/// The whole of `token` as a double (inf and nan included); std::nullopt where it is not
/// one (empty, garbage, trailing characters, out of range).
std::optional<double> parseWholeDouble(const std::string& token);
/// Parses a whole token as a finite double; core::FileError naming path, line and column
/// for anything else (garbage, trailing characters, nan, inf).
double parseDouble(const std::string& token, const std::filesystem::path& path,
                   std::size_t line_no, std::size_t column);
/// A double as a float: NaN and infinities pass (the callers check what they allow); a finite
/// value beyond float's range is a core::FileError naming `path` and `what` (converting it
/// would be undefined behaviour).
float narrowToFloat(double value, const std::filesystem::path& path, const std::string& what);
/// A whole token as a whole number from 0 to `max` (a header's count or size); core::FileError
/// as parseDouble's, and for a fraction, a negative number or one above `max`.
std::size_t parseCount(const std::string& token, const std::filesystem::path& path, std::size_t line_no, std::size_t column,
                       std::size_t max = std::size_t{1} << 40);

}  // namespace semfuse::io

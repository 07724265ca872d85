#pragma once
/// Errors raised at API boundaries. Bad input names the file and where in it (offset,
/// line, field, index), so that a user can find the fault without a debugger.

#include <filesystem>
#include <stdexcept>
#include <string>

namespace semfuse::core {

/// A file that cannot be opened, read or parsed. what() is "<path>: <detail>".
class FileError : public std::runtime_error {
 public:
  FileError(const std::filesystem::path& path, const std::string& detail);
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

}  // namespace semfuse::core

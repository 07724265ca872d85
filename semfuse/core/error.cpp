#include "semfuse/core/error.hpp"

namespace semfuse::core {

FileError::FileError(const std::filesystem::path& path, const std::string& detail)
    : std::runtime_error(path.string() + ": " + detail), path_(path) {}

}  // namespace semfuse::core

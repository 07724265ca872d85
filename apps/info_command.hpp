#pragma once
/// `semfuse info FILE...`: a summary of any file semfuse reads.

#include <filesystem>
#include <iosfwd>
#include <optional>

#include "semfuse/core/label_space.hpp"

namespace semfuse::apps {

struct InfoOptions {
  std::optional<std::filesystem::path> ouster_metadata;  ///< for .pcap files
};

/// Prints a summary of `path` (a folder: of every file below it) to `out`. Throws
/// core::FileError for unreadable or malformed files.
void printInfo(const std::filesystem::path& path, const core::LabelSpace& space,
               const InfoOptions& options, std::ostream& out);

struct GlobalOptions;
/// The label space of --labels, or the built-in semfuse15.
core::LabelSpace loadLabelSpace(const GlobalOptions& global);

}  // namespace semfuse::apps

#pragma once
/// `semfuse info FILE...`: a summary of any file semfuse reads (clouds, labels, images,
/// calibration, Ouster metadata and pcaps, bags, sequences, configs, weights).

#include <filesystem>
#include <iosfwd>
#include <optional>

#include "semfuse/core/label_space.hpp"

namespace semfuse::workflows {

struct InfoOptions {
  std::optional<std::filesystem::path> ouster_metadata;  ///< for .pcap files (else the one beside it)
};

/// Prints a summary of `path` (a folder: of every file below it) to `out`. Throws
/// core::FileError for unreadable or malformed files.
void printInfo(const std::filesystem::path& path, const core::LabelSpace& space, const InfoOptions& options, std::ostream& out);

}  // namespace semfuse::workflows

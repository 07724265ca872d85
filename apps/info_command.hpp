#pragma once
/// The label space of the command line (--labels), and `semfuse info`.

#include <filesystem>
#include <iosfwd>
#include <optional>

#include "semfuse/core/label_space.hpp"

namespace semfuse::apps {

struct GlobalOptions;
/// The label space of --labels, or the built-in semfuse15.
core::LabelSpace loadLabelSpace(const GlobalOptions& global);

}  // namespace semfuse::apps

#pragma once
/// Number formatting for the workflows' reports.

#include <iomanip>
#include <sstream>
#include <string>

namespace semfuse::workflows {

/// `v` with `digits` decimals ("12.3").
inline std::string fixed(double v, int digits = 1) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(digits) << v;
  return s.str();
}

/// A share as a percentage with one decimal ("12.3" for 0.123).
inline std::string pct(double v) { return fixed(100 * v); }

}  // namespace semfuse::workflows

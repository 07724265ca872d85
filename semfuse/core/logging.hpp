#pragma once
/// Minimal levelled logging to stderr, with a rate limiter for per-frame warnings
/// (expected misses such as a stale image are counted, and only a few are printed).

#include <cstdint>
#include <string>

namespace semfuse::core {

enum class LogLevel { kDebug = 0, kInfo = 1, kWarn = 2, kError = 3, kOff = 4 };

/// Process-wide threshold; messages below it are dropped. Thread-safe.
void setLogLevel(LogLevel level);
LogLevel logLevel();
/// Parses "debug", "info", "warn", "error", "off"; throws std::invalid_argument otherwise.
LogLevel parseLogLevel(const std::string& name);

void log(LogLevel level, const std::string& message);
inline void logDebug(const std::string& m) { log(LogLevel::kDebug, m); }
inline void logInfo(const std::string& m) { log(LogLevel::kInfo, m); }
inline void logWarn(const std::string& m) { log(LogLevel::kWarn, m); }
inline void logError(const std::string& m) { log(LogLevel::kError, m); }

/// Counts occurrences of one kind of event and logs the 1st, 10th, 100th, ... of them,
/// so a problem in every frame is visible but cannot flood the terminal.
class RateLimitedWarning {
 public:
  explicit RateLimitedWarning(std::string what) : what_(std::move(what)) {}
  /// Counts one occurrence; logs it (with the running count) on powers of ten.
  void report(const std::string& detail);
  std::uint64_t count() const { return count_; }

 private:
  std::string what_;
  std::uint64_t count_ = 0;
  std::uint64_t next_log_ = 1;
};

}  // namespace semfuse::core

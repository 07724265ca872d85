#include "semfuse/core/logging.hpp"

#include <atomic>
#include <cstdio>
#include <mutex>
#include <stdexcept>

namespace semfuse::core {
namespace {
std::atomic<int> g_level{static_cast<int>(LogLevel::kInfo)};
std::mutex g_write_mutex;
const char* levelName(LogLevel level) {
  switch (level) {
    case LogLevel::kDebug: return "debug";
    case LogLevel::kInfo: return "info";
    case LogLevel::kWarn: return "warn";
    case LogLevel::kError: return "error";
    case LogLevel::kOff: return "off";
  }
  return "?";
}
}  // namespace

void setLogLevel(LogLevel level) { g_level = static_cast<int>(level); }
LogLevel logLevel() { return static_cast<LogLevel>(g_level.load()); }

LogLevel parseLogLevel(const std::string& name) {
  for (LogLevel l : {LogLevel::kDebug, LogLevel::kInfo, LogLevel::kWarn, LogLevel::kError,
                     LogLevel::kOff}) {
    if (name == levelName(l)) return l;
  }
  throw std::invalid_argument("log level '" + name +
                              "' is not one of debug, info, warn, error, off");
}

void log(LogLevel level, const std::string& message) {
  if (static_cast<int>(level) < g_level.load() || level == LogLevel::kOff) return;
  std::lock_guard<std::mutex> lock(g_write_mutex);
  std::fprintf(stderr, "[semfuse %s] %s\n", levelName(level), message.c_str());
}

void RateLimitedWarning::report(const std::string& detail) {
  ++count_;
  if (count_ == next_log_) {
    logWarn(what_ + " (" + std::to_string(count_) + " so far): " + detail);
    next_log_ *= 10;
  }
}

}  // namespace semfuse::core

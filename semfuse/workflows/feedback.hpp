#pragma once
/// How a workflow talks to whoever runs it (the command line, Python, a test): lines for the
/// user and progress over named phases. Either may be empty (silent).

#include <cstddef>
#include <functional>
#include <string>

namespace semfuse::workflows {

struct Feedback {
  /// A line of news ("training SalsaNext width 0.25 on 750 scans ..."), without a newline.
  std::function<void(const std::string& line)> say;
  /// `done` of `total` steps of the named phase ("simulating", "epoch 2/5", ...); a new
  /// phase name starts a new count.
  std::function<void(std::size_t done, std::size_t total, const char* phase)> progress;

  void line(const std::string& text) const {
    if (say) say(text);
  }
  void step(std::size_t done, std::size_t total, const char* phase) const {
    if (progress) progress(done, total, phase);
  }
};

}  // namespace semfuse::workflows

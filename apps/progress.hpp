#pragma once
/// A progress bar on stderr: redrawn in place on a terminal, a line every 10 % otherwise
/// (logs of CI and batch jobs stay readable).

#include <chrono>
#include <optional>
#include <string>

namespace semfuse::apps {

class ProgressBar {
 public:
  ProgressBar(std::string what, std::size_t total);
  void update(std::size_t done);
  void finish();

 private:
  std::string what_;
  std::size_t total_;
  bool tty_;
  int last_decile_ = -1;
  std::chrono::steady_clock::time_point start_;
};

/// Progress over named phases ("mapping", then "labelling"): a new bar whenever the phase
/// changes. Call as (done, total, phase); finish() ends the last bar.
class PhasedProgress {
 public:
  void operator()(std::size_t done, std::size_t total, const char* phase);
  void finish();

 private:
  std::optional<ProgressBar> bar_;
  std::string phase_;
};

}  // namespace semfuse::apps

#pragma once
/// A progress bar on stderr: redrawn in place on a terminal, a line every 10 % otherwise
/// (logs of CI and batch jobs stay readable).

#include <chrono>
#include <optional>
#include <string>

#include "semfuse/workflows/feedback.hpp"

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

/// The command line's side of a workflow's feedback: lines on stdout, a progress bar per
/// phase on stderr. Pass it where a workflows::Feedback is asked for.
class ConsoleFeedback : public workflows::Feedback {
 public:
  ConsoleFeedback();
  ConsoleFeedback(const ConsoleFeedback&) = delete;
  ConsoleFeedback& operator=(const ConsoleFeedback&) = delete;
  ~ConsoleFeedback() { bars_.finish(); }
  /// Ends the current bar (before printing a table, say).
  void finish() { bars_.finish(); }

 private:
  PhasedProgress bars_;
};

}  // namespace semfuse::apps

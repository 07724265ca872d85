#pragma once
/// A progress bar on stderr: redrawn in place on a terminal, a line every 10 % otherwise
/// (logs of CI and batch jobs stay readable).

#include <chrono>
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

}  // namespace semfuse::apps

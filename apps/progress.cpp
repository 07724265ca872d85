#include "progress.hpp"

#include <unistd.h>

#include <cstdio>
#include <iostream>

namespace semfuse::apps {

ProgressBar::ProgressBar(std::string what, std::size_t total)
    : what_(std::move(what)), total_(total == 0 ? 1 : total), tty_(::isatty(2) != 0),
      start_(std::chrono::steady_clock::now()) {}

void ProgressBar::update(std::size_t done) {
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const double frac = static_cast<double>(done) / total_;
  const double eta = done > 0 ? elapsed * (1.0 - frac) / frac : 0.0;
  if (tty_) {
    const int width = 30, filled = static_cast<int>(frac * width);
    std::fprintf(stderr, "\r%s [%.*s%*s] %zu/%zu  %.1f s, %.0f s left ", what_.c_str(), filled,
                 "##############################", width - filled, "", done, total_, elapsed, eta);
    std::fflush(stderr);
    return;
  }
  const int decile = static_cast<int>(frac * 10);
  if (decile != last_decile_) {
    last_decile_ = decile;
    std::fprintf(stderr, "%s: %zu/%zu (%d %%), %.1f s elapsed\n", what_.c_str(), done, total_, 10 * decile, elapsed);
  }
}

void ProgressBar::finish() {
  if (tty_) std::fprintf(stderr, "\n");
}

void PhasedProgress::operator()(std::size_t done, std::size_t total, const char* phase) {
  if (!bar_ || phase_ != phase) {
    if (bar_) bar_->finish();
    phase_ = phase;
    bar_.emplace(phase_, total);
  }
  bar_->update(done);
}

ConsoleFeedback::ConsoleFeedback() {
  say = [](const std::string& line) { std::cout << line << std::endl; };
  progress = [this](std::size_t done, std::size_t total, const char* phase) { bars_(done, total, phase); };
}

void PhasedProgress::finish() {
  if (bar_) bar_->finish();
  bar_.reset();
}

}  // namespace semfuse::apps

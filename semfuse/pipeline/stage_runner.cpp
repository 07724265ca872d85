#include "semfuse/pipeline/stage_runner.hpp"

#include <sys/resource.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>

#include "semfuse/core/error.hpp"

namespace semfuse::pipeline {

double threadCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

double processCpuSeconds() {
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  const auto s = [](const timeval& t) { return static_cast<double>(t.tv_sec) + 1e-6 * static_cast<double>(t.tv_usec); };
  return s(ru.ru_utime) + s(ru.ru_stime);
}

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  const std::size_t k = std::min(v.size() - 1, static_cast<std::size_t>(std::floor(q * static_cast<double>(v.size() - 1) + 0.5)));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

double outputRate(std::size_t n, const std::optional<Clock::time_point>& first, const std::optional<Clock::time_point>& last) {
  if (n < 2 || !first || !last || *last <= *first) return 0.0;
  return static_cast<double>(n - 1) / seconds(*last - *first);
}

void RunControl::fail(std::exception_ptr error) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!fatal_) fatal_ = std::move(error);
  if (aborted_.exchange(true)) return;
  for (const auto& abort : aborts_) abort();
}

void RunControl::rethrow() const {
  if (fatal_) std::rethrow_exception(fatal_);
}

void StageMetrics::done(Clock::time_point start, double cpu0) {
  const Clock::time_point now = Clock::now();
  const double cpu = threadCpuSeconds() - cpu0;
  std::lock_guard<std::mutex> lock(mutex);
  ms.push_back(1e3 * seconds(now - start));
  cpu_s += cpu;
  if (!first_done) first_done = now;
  last_done = now;
}

StageReport StageMetrics::report(double wall_s) {
  std::lock_guard<std::mutex> lock(mutex);
  StageReport r;
  r.name = name;
  if (queue) {
    const QueueCounters q = queue();
    r.received = q.pushed;
    r.dropped = q.dropped;
    r.max_queue = q.max_depth;
  }
  r.processed = ms.size();
  r.failed = failed;
  r.rate_skipped = rate_skipped;
  r.median_ms = quantile(ms, 0.5);
  r.p95_ms = quantile(ms, 0.95);
  r.max_ms = ms.empty() ? 0.0 : *std::max_element(ms.begin(), ms.end());
  r.cpu_s = cpu_s;
  r.cpu_load = cpu_s / std::max(wall_s, 1e-9);
  r.output_hz = outputRate(r.processed, first_done, last_done);
  return r;
}

StageThread::StageThread(std::string name, RunControl& control, int arena_threads, int nice)
    : control_(control), nice_(nice), arena_(arena_threads), metrics_(std::move(name)) {}

StageThread::~StageThread() { join(); }

void StageThread::join() {
  if (thread_.joinable()) thread_.join();
}

bool StageThread::enter(const std::function<void()>& init) {
  if (nice_ != 0) {  // Linux: niceness is per thread
    const int now = getpriority(PRIO_PROCESS, static_cast<id_t>(gettid()));
    if (setpriority(PRIO_PROCESS, static_cast<id_t>(gettid()), now + nice_) != 0) {
      core::logDebug("pipeline: could not renice the thread of " + metrics_.name);
    }
  }
  if (!init) return true;
  try {
    arena_.execute(init);
    return true;
  } catch (...) {
    control_.fail(std::current_exception());
    return false;
  }
}

bool StageThread::process(const std::function<void()>& work) {
  const Clock::time_point start = Clock::now();
  const double cpu0 = threadCpuSeconds();
  try {
    arena_.execute(work);
  } catch (const core::FileError& e) {
    std::lock_guard<std::mutex> lock(metrics_.mutex);
    ++metrics_.failed;
    metrics_.failures.report(e.what());
    return true;
  } catch (...) {
    control_.fail(std::current_exception());
    return false;
  }
  metrics_.done(start, cpu0);
  return true;
}

}  // namespace semfuse::pipeline

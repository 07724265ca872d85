#pragma once
/// The machinery every pipeline stage shares: its thread, its input queue, its timing and
/// CPU accounting, and the error policy. An input that fails to read (core::FileError: a
/// corrupt file, say) is skipped, counted and logged; any other exception is a failure of
/// the run itself: RunControl keeps the first and stops every stage.

#include <tbb/task_arena.h>

#include <atomic>
#include <chrono>
#include <exception>
#include <functional>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "semfuse/core/logging.hpp"
#include "semfuse/pipeline/bounded_queue.hpp"
#include "semfuse/pipeline/pipeline_report.hpp"

namespace semfuse::pipeline {

using Clock = std::chrono::steady_clock;
inline double seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }
/// CPU time of the calling thread and of the whole process, seconds.
double threadCpuSeconds();
double processCpuSeconds();
/// The q-quantile of the values (nearest rank; 0 for none).
double quantile(std::vector<double> values, double q);
/// Outputs per second from the first output to the last: the sustained rate, independent of
/// start-up and of the time the last inputs take to drain.
double outputRate(std::size_t n, const std::optional<Clock::time_point>& first, const std::optional<Clock::time_point>& last);

/// The first fatal error of a run, and the stop it causes: every registered abort (the
/// stages' queues, the frame buffers) is called once.
class RunControl {
 public:
  /// Register before any stage thread starts.
  void onAbort(std::function<void()> abort) { aborts_.push_back(std::move(abort)); }
  /// Keeps `error` if it is the first, then aborts everything.
  void fail(std::exception_ptr error);
  bool aborted() const { return aborted_; }
  /// Rethrows the first error, if any.
  void rethrow() const;

 private:
  std::mutex mutex_;
  std::exception_ptr fatal_;
  std::atomic<bool> aborted_{false};
  std::vector<std::function<void()>> aborts_;
};

/// What a stage measures while it runs (guarded by `mutex`).
struct StageMetrics {
  std::string name;
  std::mutex mutex;
  std::vector<double> ms;
  double cpu_s = 0;
  std::size_t failed = 0;
  std::size_t rate_skipped = 0;
  std::optional<Clock::time_point> first_done, last_done;
  std::function<QueueCounters()> queue;
  core::RateLimitedWarning failures;
  explicit StageMetrics(std::string n) : name(n), failures(n + ": input skipped") {}
  /// One input done: its wall time from `start` and the thread's CPU time since `cpu0`.
  void done(Clock::time_point start, double cpu0);
  /// The stage's row of the report, its CPU load over `wall_s`.
  StageReport report(double wall_s);
};

/// A stage's thread and the policy it runs its inputs under (the non-template part of
/// StageRunner).
class StageThread {
 public:
  StageThread(std::string name, RunControl& control, int arena_threads, int nice);
  ~StageThread();
  StageMetrics& metrics() { return metrics_; }
  void join();

 protected:
  /// On the stage's thread: lowers its priority by `nice` and runs `init` (may be empty)
  /// in the stage's TBB arena. False when init failed (the run is stopped).
  bool enter(const std::function<void()>& init);
  /// One input: `work` in the arena, timed. A core::FileError is counted, logged and
  /// skipped; any other exception stops the run (false: the thread ends).
  bool process(const std::function<void()>& work);
  std::thread thread_;
  RunControl& control_;

 private:
  int nice_;
  tbb::task_arena arena_;
  StageMetrics metrics_;
};

/// A stage: a thread that pops inputs of type In from its own bounded queue and runs
/// `work` on each.
template <typename In>
class StageRunner : public StageThread {
 public:
  StageRunner(std::string name, RunControl& control, std::size_t capacity, QueuePolicy policy, int arena_threads, int nice = 0)
      : StageThread(std::move(name), control, arena_threads, nice), queue_(capacity, policy) {
    metrics().queue = [this] { return queue_.counters(); };
    control.onAbort([this] { queue_.close(); });
  }
  ~StageRunner() {  // the thread uses the queue: it ends before the queue goes
    queue_.close();
    join();
  }
  BoundedQueue<In>& queue() { return queue_; }
  /// Starts the thread: `init` once, then `work(In&)` on every input until the queue is
  /// closed and drained.
  template <typename Work>
  void start(Work work, std::function<void()> init = {}) {
    thread_ = std::thread([this, work = std::move(work), init = std::move(init)]() mutable {
      if (!enter(init)) return;
      while (auto item = queue_.pop()) {
        if (!process([&] { work(*item); })) return;
      }
    });
  }
  /// No more inputs: the thread ends once the queue is drained.
  void close() { queue_.close(); }

 private:
  BoundedQueue<In> queue_;
};

}  // namespace semfuse::pipeline

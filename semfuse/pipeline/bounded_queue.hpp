#pragma once
/// The queue between two pipeline stages: bounded, so that a slow stage never makes memory
/// grow. In real-time playback a full queue drops its oldest item (the newest data is what
/// a robot needs; a stale scan is worth less than a fresh one); in as-fast-as-possible
/// playback it blocks the producer instead, so nothing is lost and results are
/// reproducible. Both are counted.

#include <condition_variable>
#include <cstddef>
#include <deque>
#include <mutex>
#include <optional>
#include <stdexcept>

namespace semfuse::pipeline {

enum class QueuePolicy {
  kDropOldest,  ///< a push into a full queue discards the oldest item
  kBlock,       ///< a push into a full queue waits for room
};

struct QueueCounters {
  std::size_t pushed = 0;     ///< items offered
  std::size_t dropped = 0;    ///< discarded by kDropOldest
  std::size_t max_depth = 0;  ///< the most items held at once
};

template <typename T>
class BoundedQueue {
 public:
  BoundedQueue(std::size_t capacity, QueuePolicy policy) : capacity_(capacity), policy_(policy) {
    if (capacity == 0) throw std::invalid_argument("BoundedQueue: capacity must be positive");
  }
  BoundedQueue(const BoundedQueue&) = delete;
  BoundedQueue& operator=(const BoundedQueue&) = delete;

  /// Adds an item; returns false when the queue is closed (the item is discarded).
  bool push(T item) {
    std::unique_lock<std::mutex> lock(mutex_);
    if (policy_ == QueuePolicy::kBlock) room_.wait(lock, [&] { return closed_ || items_.size() < capacity_; });
    if (closed_) return false;
    ++counters_.pushed;
    if (items_.size() == capacity_) {
      items_.pop_front();
      ++counters_.dropped;
    }
    items_.push_back(std::move(item));
    if (items_.size() > counters_.max_depth) counters_.max_depth = items_.size();
    lock.unlock();
    ready_.notify_one();
    return true;
  }
  /// The oldest item; waits for one. std::nullopt once the queue is closed and empty.
  std::optional<T> pop() {
    std::unique_lock<std::mutex> lock(mutex_);
    ready_.wait(lock, [&] { return closed_ || !items_.empty(); });
    if (items_.empty()) return std::nullopt;
    T item = std::move(items_.front());
    items_.pop_front();
    lock.unlock();
    room_.notify_one();
    return item;
  }
  /// No more pushes; pop() drains what is left, then returns std::nullopt.
  void close() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      closed_ = true;
    }
    ready_.notify_all();
    room_.notify_all();
  }
  QueueCounters counters() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return counters_;
  }
  std::size_t capacity() const { return capacity_; }

 private:
  const std::size_t capacity_;
  const QueuePolicy policy_;
  mutable std::mutex mutex_;
  std::condition_variable ready_, room_;
  std::deque<T> items_;
  bool closed_ = false;
  QueueCounters counters_;
};

}  // namespace semfuse::pipeline

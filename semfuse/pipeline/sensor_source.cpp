#include "semfuse/pipeline/sensor_source.hpp"

#include <algorithm>

namespace semfuse::pipeline {

SequenceSource::SequenceSource(const io::SequenceManifest& m, std::size_t lidar, double begin_s, double end_s) {
  const auto in = [&](double t) { return t >= begin_s && t < end_s; };
  const io::LidarStream& l = m.lidars.at(lidar);
  for (std::size_t k = 0; k < l.stamps_s.size(); ++k) {
    // A scan is complete one revolution after its first column.
    if (in(l.stamps_s[k])) events_.push_back({SensorEvent::Kind::kLidar, lidar, k, l.stamps_s[k] + 1.0 / l.rate_hz});
  }
  for (std::size_t c = 0; c < m.cameras.size(); ++c) {
    const auto& s = m.cameras[c].stamps_s;
    for (std::size_t k = 0; k < s.size(); ++k) {
      if (in(s[k])) events_.push_back({SensorEvent::Kind::kCamera, c, k, s[k]});
    }
  }
  // By stamp; at equal stamps cameras first, so a scan finds frames taken at its end.
  std::stable_sort(events_.begin(), events_.end(), [](const SensorEvent& a, const SensorEvent& b) {
    if (a.stamp_s != b.stamp_s) return a.stamp_s < b.stamp_s;
    return a.kind == SensorEvent::Kind::kCamera && b.kind == SensorEvent::Kind::kLidar;
  });
}

std::optional<SensorEvent> SequenceSource::next() {
  if (next_ == events_.size()) return std::nullopt;
  return events_[next_++];
}

}  // namespace semfuse::pipeline

#pragma once
/// What the online pipeline consumes: a stream of sensor events, from a live driver or a
/// recorded sequence.

#include <cstddef>
#include <optional>
#include <vector>

#include "semfuse/io/sequence.hpp"

namespace semfuse::pipeline {

/// One sensor message: a complete LiDAR scan or a camera frame, released at stamp_s.
struct SensorEvent {
  enum class Kind { kLidar, kCamera };
  Kind kind = Kind::kLidar;
  std::size_t stream = 0;  ///< index into the manifest's lidars or cameras
  std::size_t index = 0;   ///< frame index in its stream
  double stamp_s = 0.0;    ///< when the data is complete (a scan: the end of its sweep)
};

/// A stream of sensor events in non-decreasing stamp order. A live driver implements it
/// (blocking in next() until a message arrives); SequenceSource replays a recording.
class SensorSource {
 public:
  virtual ~SensorSource() = default;
  /// The next event, or std::nullopt at the end of the stream.
  virtual std::optional<SensorEvent> next() = 0;
};

/// The events of a recorded sequence: the given LiDAR's scans and every camera's frames
/// with a stamp in [begin_s, end_s), merged by stamp.
class SequenceSource : public SensorSource {
 public:
  SequenceSource(const io::SequenceManifest& manifest, std::size_t lidar, double begin_s, double end_s);
  std::optional<SensorEvent> next() override;
  std::size_t size() const { return events_.size(); }

 private:
  std::vector<SensorEvent> events_;
  std::size_t next_ = 0;
};

}  // namespace semfuse::pipeline

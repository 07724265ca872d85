#pragma once
/// The LiDAR network's range-image pipeline (paper Sec. 3.2), independent of the network:
/// a cloud in the sensor frame is projected by Eq. (18), optionally subsampled 2x in both
/// directions (1024x128 -> 512x64), stacked into normalised input channels (range, x, y, z,
/// intensity), and the network's per-pixel class scores are carried back to every point,
/// also to the points that lost the z-buffer (nearest pixel, optionally refined by the k
/// nearest neighbours in range as in RangeNet++).

#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "semfuse/core/point_cloud.hpp"
#include "semfuse/geometry/spherical_projection.hpp"

namespace semfuse::perception {

enum class LidarChannel { kRange, kX, kY, kZ, kIntensity };

/// "range", "x", "y", "z", "intensity"; parseLidarChannel throws std::invalid_argument
/// naming the unknown name.
const char* lidarChannelName(LidarChannel c);
LidarChannel parseLidarChannel(const std::string& name);
/// A comma-separated list of channel names ("z,intensity"); empty items are skipped.
std::vector<LidarChannel> parseLidarChannels(const std::string& list);

/// "ring" (true) or "elevation" (false): where a range image's rows come from
/// (RangeInputConfig::rows_from_rings); throws std::invalid_argument for another name.
bool parseRowSource(const std::string& name);
/// What the intensity channel holds (RangeInputConfig::intensity).
enum class IntensityInput {
  kRaw,      ///< "raw": the value as the sensor gives it
  kRank,     ///< "rank": its rank among the scan's intensities
  kRowRank,  ///< "row-rank": its rank among the intensities of its row of the range image
};
/// "raw", "rank" or "row-rank"; throws std::invalid_argument for another name.
IntensityInput parseIntensityMode(const std::string& name);
const char* intensityInputName(IntensityInput mode);
/// Each intensity's rank among all of them, in [0, 1] (ties at their middle), by a
/// 1024-bin histogram between the smallest and the largest; non-finite values rank 0.
std::vector<float> intensityRanks(const std::vector<float>& intensity);

/// Per-channel normalisation: (value - mean) / std.
struct ChannelNorm {
  float mean = 0.0f, std = 1.0f;
};

struct RangeInputConfig {
  geometry::SphericalProjectionConfig projection;  ///< the sensor at full resolution
  int subsample = 1;  ///< 1 or 2: columns and rows divided by it (beam tables keep every 2nd beam)
  std::vector<LidarChannel> channels = {LidarChannel::kRange, LidarChannel::kX, LidarChannel::kY, LidarChannel::kZ,
                                        LidarChannel::kIntensity};
  std::vector<ChannelNorm> norm;  ///< one per channel; empty: identity
  /// Rows from the points' beams (cloud.ring / subsample) when the cloud knows them, else
  /// (and when false) from their elevations. Spelled "ring" and "elevation".
  bool rows_from_rings = false;
  /// kRank: the intensity channel as each point's rank among the scan's intensities (0..1,
  /// ties at their middle; histogram equalisation over 1024 bins) instead of its value: a
  /// real sensor's remission calibration, gain and units (0-1 remission, 0-255
  /// reflectivity) cancel, only the order within the scan stays. kRowRank: the rank among
  /// the pixels of the same row of the network's image (one beam, or one elevation): each
  /// laser's own gain cancels too, and on flat ground a row sees every surface at about one
  /// range and incidence, so the rank compares materials rather than distances.
  IntensityInput intensity = IntensityInput::kRaw;
  /// Throws std::invalid_argument naming the field.
  void validate() const;
  /// The projection the network sees (after subsampling).
  geometry::SphericalProjectionConfig networkProjection() const;
  /// The same input on another sensor: its projection (and beam table), subsampled 2x when
  /// it has twice the rows the network was trained on (the OS0-128's 128 beams for a
  /// 64-row network), channels and normalisation kept.
  RangeInputConfig forSensor(const geometry::SphericalProjectionConfig& sensor) const;
};

/// The network input for one scan.
struct RangeInput {
  int width = 0, height = 0, channels = 0;
  std::vector<float> data;          ///< C x H x W (planar, as the network takes it); 0 where no point
  std::vector<std::uint8_t> mask;   ///< H x W: 1 where a point won the pixel
  geometry::RangeImage image;       ///< the projection, with every point's pixel
  bool rows_from_rings = false;     ///< whether the rows are the points' beams
};

struct KnnConfig {
  bool enabled = false;
  int window = 5;          ///< S x S pixels around the point's pixel (odd)
  int k = 5;               ///< neighbours that vote
  float cutoff_m = 1.0f;   ///< neighbours farther in range do not vote
};

class RangeImagePipeline {
 public:
  explicit RangeImagePipeline(RangeInputConfig config);
  const RangeInputConfig& config() const { return config_; }
  int width() const { return projection_.width(); }
  int height() const { return projection_.height(); }

  /// Projects and stacks the channels. Points with a non-finite coordinate get no pixel.
  RangeInput prepare(const core::PointCloud& cloud_L) const;
  /// Per-point log-probabilities (into `cloud`, C per point) from the network's per-pixel
  /// scores (C x H x W logits, planar): each point takes the soft-max of its pixel, or with
  /// kNN the mean distribution of the k pixels around it closest in range. Points without a
  /// pixel (outside the FoV or range limits) get the uniform distribution; returns how
  /// many. Throws std::invalid_argument when the sizes do not match.
  std::size_t backProject(const RangeInput& input, const std::vector<float>& logits_chw, std::size_t classes,
                          core::PointCloud& cloud, const KnnConfig& knn = {}) const;

 private:
  RangeInputConfig config_;
  geometry::SphericalProjection projection_;
};

/// Mean and standard deviation of each channel over the points of the clouds that get a
/// pixel: the adapted normalisation statistics of the paper (z and intensity of the
/// target sensor), written into a RangeInputConfig's `norm`.
std::vector<ChannelNorm> channelStatistics(const std::vector<core::PointCloud>& clouds, const RangeInputConfig& config);

/// Normalisation statistics as YAML (`semfuse lidar-stats` writes it):
///   channels:
///     - {name: z, mean: -10.1, std: 8.6}
/// `comment` goes into a leading '#' line.
std::string normYaml(const std::vector<LidarChannel>& channels, const std::vector<ChannelNorm>& norm, const std::string& comment);
/// The entries of such a file by channel; core::FileError naming the file and entry.
std::vector<std::pair<LidarChannel, ChannelNorm>> readNormYaml(const std::filesystem::path& path);
/// `norm` with the entries of `adapted` for the channels in `only` replaced (the paper
/// adapts z and intensity); channels of `only` missing from `adapted` throw.
std::vector<ChannelNorm> adaptNorm(const RangeInputConfig& config, const std::vector<std::pair<LidarChannel, ChannelNorm>>& adapted,
                                   const std::vector<LidarChannel>& only);

}  // namespace semfuse::perception

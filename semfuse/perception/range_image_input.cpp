#include "semfuse/perception/range_image_input.hpp"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <yaml-cpp/yaml.h>

#include "semfuse/core/error.hpp"
#include "semfuse/core/log_prob.hpp"

namespace semfuse::perception {

const char* lidarChannelName(LidarChannel c) {
  switch (c) {
    case LidarChannel::kRange: return "range";
    case LidarChannel::kX: return "x";
    case LidarChannel::kY: return "y";
    case LidarChannel::kZ: return "z";
    case LidarChannel::kIntensity: return "intensity";
  }
  return "?";
}

bool parseRowSource(const std::string& name) {
  if (name == "ring") return true;
  if (name == "elevation") return false;
  throw std::invalid_argument("rows '" + name + "': must be ring or elevation");
}

IntensityInput parseIntensityMode(const std::string& name) {
  for (IntensityInput m : {IntensityInput::kRaw, IntensityInput::kRank, IntensityInput::kRowRank}) {
    if (name == intensityInputName(m)) return m;
  }
  throw std::invalid_argument("intensity '" + name + "': must be raw, rank or row-rank");
}

const char* intensityInputName(IntensityInput mode) {
  switch (mode) {
    case IntensityInput::kRaw: return "raw";
    case IntensityInput::kRank: return "rank";
    case IntensityInput::kRowRank: return "row-rank";
  }
  return "?";
}

std::vector<float> intensityRanks(const std::vector<float>& intensity) {
  constexpr int kBins = 1024;
  std::vector<float> out(intensity.size(), 0.0f);
  float lo = std::numeric_limits<float>::infinity(), hi = -lo;
  for (const float v : intensity) {
    if (std::isfinite(v)) lo = std::min(lo, v), hi = std::max(hi, v);
  }
  if (!(hi > lo)) {  // one value (or none): every point at the middle
    for (std::size_t i = 0; i < intensity.size(); ++i) out[i] = std::isfinite(intensity[i]) ? 0.5f : 0.0f;
    return out;
  }
  const double scale = kBins / (static_cast<double>(hi) - lo);
  auto bin = [&](float v) { return static_cast<std::size_t>(std::min(kBins - 1, static_cast<int>((v - lo) * scale))); };
  std::vector<std::size_t> count(kBins, 0);
  std::size_t n = 0;
  for (const float v : intensity) {
    if (std::isfinite(v)) ++count[bin(v)], ++n;
  }
  std::vector<float> rank(kBins);
  std::size_t below = 0;
  for (std::size_t b = 0; b < kBins; ++b) {
    rank[b] = static_cast<float>((static_cast<double>(below) + 0.5 * static_cast<double>(count[b])) / static_cast<double>(n));
    below += count[b];
  }
  for (std::size_t i = 0; i < intensity.size(); ++i) {
    if (std::isfinite(intensity[i])) out[i] = rank[bin(intensity[i])];
  }
  return out;
}

LidarChannel parseLidarChannel(const std::string& name) {
  for (LidarChannel c : {LidarChannel::kRange, LidarChannel::kX, LidarChannel::kY, LidarChannel::kZ, LidarChannel::kIntensity}) {
    if (name == lidarChannelName(c)) return c;
  }
  throw std::invalid_argument("LiDAR input channel '" + name + "' is not one of range, x, y, z, intensity");
}

std::vector<LidarChannel> parseLidarChannels(const std::string& list) {
  std::vector<LidarChannel> out;
  std::stringstream s(list);
  for (std::string name; std::getline(s, name, ',');) {
    if (!name.empty()) out.push_back(parseLidarChannel(name));
  }
  return out;
}

void RangeInputConfig::validate() const {
  auto bad = [](const std::string& f, const std::string& why) { throw std::invalid_argument("RangeInputConfig." + f + ": " + why); };
  projection.validate();
  if (subsample != 1 && subsample != 2) bad("subsample", "must be 1 or 2");
  if (projection.width % subsample || projection.height % subsample) bad("subsample", "must divide the image size");
  if (channels.empty()) bad("channels", "at least one");
  if (!norm.empty() && norm.size() != channels.size()) {
    bad("norm", std::to_string(norm.size()) + " entries for " + std::to_string(channels.size()) + " channels");
  }
  for (const auto& n : norm) {
    if (!(n.std > 0) || !std::isfinite(n.mean)) bad("norm", "std must be positive and mean finite");
  }
}

geometry::SphericalProjectionConfig RangeInputConfig::networkProjection() const {
  geometry::SphericalProjectionConfig p = projection;
  p.width /= subsample;
  p.height /= subsample;
  if (!p.beam_elevations_rad.empty() && subsample > 1) {  // every second beam: the others go to their nearest kept row
    std::vector<double> kept;
    for (std::size_t b = 0; b < projection.beam_elevations_rad.size(); b += static_cast<std::size_t>(subsample)) {
      kept.push_back(projection.beam_elevations_rad[b]);
    }
    p.beam_elevations_rad = kept;
  }
  return p;
}

RangeInputConfig RangeInputConfig::forSensor(const geometry::SphericalProjectionConfig& sensor) const {
  RangeInputConfig c = *this;
  const int rows = networkProjection().height;
  c.projection = sensor;
  c.subsample = sensor.height == 2 * rows ? 2 : 1;
  return c;
}

namespace {

/// The value of one input channel for point i (`intensity`: the intensity channel's value).
float channelValue(LidarChannel c, const core::PointCloud& cloud, std::size_t i, float range, float intensity) {
  switch (c) {
    case LidarChannel::kRange: return range;
    case LidarChannel::kX: return cloud.positions[i].x();
    case LidarChannel::kY: return cloud.positions[i].y();
    case LidarChannel::kZ: return cloud.positions[i].z();
    case LidarChannel::kIntensity: return intensity;
  }
  return 0.0f;
}

/// The intensity channel per pixel of `image` (0 where no point is), as `mode` says.
std::vector<float> pixelIntensities(const core::PointCloud& cloud, const geometry::RangeImage& image, int width, IntensityInput mode) {
  std::vector<float> out(image.index.size(), 0.0f);
  if (cloud.intensity.size() != cloud.size()) return out;  // a cloud without intensity: 0
  if (mode == IntensityInput::kRowRank) {
    std::vector<float> values;
    std::vector<std::size_t> pixels;
    for (std::size_t row = 0; row * static_cast<std::size_t>(width) < out.size(); ++row) {
      values.clear();
      pixels.clear();
      for (std::size_t pix = row * width; pix < (row + 1) * width; ++pix) {
        if (image.index[pix] < 0) continue;
        values.push_back(cloud.intensity[static_cast<std::size_t>(image.index[pix])]);
        pixels.push_back(pix);
      }
      const std::vector<float> r = intensityRanks(values);
      for (std::size_t k = 0; k < pixels.size(); ++k) out[pixels[k]] = r[k];
    }
    return out;
  }
  const std::vector<float> ranks = mode == IntensityInput::kRank ? intensityRanks(cloud.intensity) : std::vector<float>{};
  for (std::size_t pix = 0; pix < out.size(); ++pix) {
    const std::int32_t i = image.index[pix];
    if (i >= 0) out[pix] = mode == IntensityInput::kRank ? ranks[static_cast<std::size_t>(i)] : cloud.intensity[static_cast<std::size_t>(i)];
  }
  return out;
}

}  // namespace

RangeImagePipeline::RangeImagePipeline(RangeInputConfig config)
    : config_((config.validate(), std::move(config))), projection_(config_.networkProjection()) {}

RangeInput RangeImagePipeline::prepare(const core::PointCloud& cloud) const {
  RangeInput in;
  in.width = projection_.width();
  in.height = projection_.height();
  in.channels = static_cast<int>(config_.channels.size());
  in.rows_from_rings = config_.rows_from_rings && cloud.ring.size() == cloud.size() && cloud.hasRings();
  in.image = in.rows_from_rings ? projection_.project(cloud.positions, &cloud.ring, config_.subsample) : projection_.project(cloud.positions);
  const std::size_t hw = static_cast<std::size_t>(in.width) * in.height;
  const bool uses_intensity =
      std::find(config_.channels.begin(), config_.channels.end(), LidarChannel::kIntensity) != config_.channels.end();
  const std::vector<float> intensity = uses_intensity ? pixelIntensities(cloud, in.image, in.width, config_.intensity) : std::vector<float>(hw, 0.0f);
  in.data.assign(hw * config_.channels.size(), 0.0f);
  in.mask.assign(hw, 0);
  for (std::size_t pix = 0; pix < hw; ++pix) {
    const std::int32_t i = in.image.index[pix];
    if (i < 0) continue;
    in.mask[pix] = 1;
    for (std::size_t c = 0; c < config_.channels.size(); ++c) {
      float v = channelValue(config_.channels[c], cloud, static_cast<std::size_t>(i), in.image.range_m[pix], intensity[pix]);
      if (!config_.norm.empty()) v = (v - config_.norm[c].mean) / config_.norm[c].std;
      in.data[c * hw + pix] = v;
    }
  }
  return in;
}

std::size_t RangeImagePipeline::backProject(const RangeInput& in, const std::vector<float>& logits, std::size_t C,
                                            core::PointCloud& cloud, const KnnConfig& knn) const {
  const std::size_t hw = static_cast<std::size_t>(in.width) * in.height;
  if (logits.size() != C * hw) {
    throw std::invalid_argument("backProject: " + std::to_string(logits.size()) + " scores for " + std::to_string(C) + " classes x " +
                                std::to_string(in.height) + " x " + std::to_string(in.width) + " pixels");
  }
  if (in.image.point_pixel.size() != cloud.size()) throw std::invalid_argument("backProject: the input was prepared from another cloud");
  if (knn.enabled && (knn.window < 1 || knn.window % 2 == 0 || knn.k < 1 || !(knn.cutoff_m > 0))) {
    throw std::invalid_argument("KnnConfig: window must be odd and positive, k positive, cutoff_m positive");
  }
  // Per pixel, the log soft-max (Eq. 2), pixel-major: a point without kNN refinement copies
  // its pixel's row; the kNN vote averages probabilities.
  std::vector<float> logp(hw * C), probs(knn.enabled ? hw * C : 0), tmp(C);
  for (std::size_t pix = 0; pix < hw; ++pix) {
    for (std::size_t c = 0; c < C; ++c) tmp[c] = logits[c * hw + pix];
    core::logSoftmax(tmp.data(), &logp[pix * C], C);
    if (knn.enabled) core::logToProb(&logp[pix * C], &probs[pix * C], C);
  }
  cloud.initLogProbs(C);
  std::size_t without = 0;
  std::vector<std::pair<float, std::size_t>> candidates;
  std::vector<float> mean(C);
  const int half = knn.window / 2;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const geometry::RangePixel px = in.image.point_pixel[i];
    if (px.u < 0) {
      ++without;  // stays uniform
      continue;
    }
    const std::size_t own = static_cast<std::size_t>(px.v) * in.width + px.u;
    if (knn.enabled) {
      // RangeNet++'s refinement: the pixels around the point closest to it in range vote,
      // so that a point hidden behind an occluder does not take the occluder's class.
      const float r = cloud.positions[i].norm();
      candidates.clear();
      for (int dv = -half; dv <= half; ++dv) {
        const int v = px.v + dv;
        if (v < 0 || v >= in.height) continue;
        for (int du = -half; du <= half; ++du) {
          const int u = (px.u + du + in.width) % in.width;  // columns wrap around 360 deg
          const std::size_t pix = static_cast<std::size_t>(v) * in.width + u;
          if (!in.mask[pix]) continue;
          const float d = std::abs(in.image.range_m[pix] - r);
          if (d <= knn.cutoff_m) candidates.emplace_back(d, pix);
        }
      }
      if (candidates.size() > 1) {
        const std::size_t k = std::min<std::size_t>(static_cast<std::size_t>(knn.k), candidates.size());
        std::partial_sort(candidates.begin(), candidates.begin() + static_cast<std::ptrdiff_t>(k), candidates.end());
        std::fill(mean.begin(), mean.end(), 0.0f);
        for (std::size_t n = 0; n < k; ++n) {
          for (std::size_t c = 0; c < C; ++c) mean[c] += probs[candidates[n].second * C + c] / static_cast<float>(k);
        }
        core::probToLog(mean.data(), cloud.logProbs(i), C);
        continue;
      }
      if (candidates.size() == 1) {
        std::copy_n(&logp[candidates.front().second * C], C, cloud.logProbs(i));
        continue;
      }
    }
    std::copy_n(&logp[own * C], C, cloud.logProbs(i));
  }
  return without;
}

std::vector<ChannelNorm> channelStatistics(const std::vector<core::PointCloud>& clouds, const RangeInputConfig& config) {
  RangeInputConfig raw = config;
  raw.norm.clear();  // statistics of the raw values
  const RangeImagePipeline pipeline(raw);
  const std::size_t C = raw.channels.size();
  std::vector<double> sum(C, 0.0), sum2(C, 0.0);
  std::size_t n = 0;
  for (const auto& cloud : clouds) {
    const RangeInput in = pipeline.prepare(cloud);
    const std::size_t hw = in.mask.size();
    for (std::size_t pix = 0; pix < hw; ++pix) {
      if (!in.mask[pix]) continue;
      ++n;
      for (std::size_t c = 0; c < C; ++c) {
        const double v = in.data[c * hw + pix];
        sum[c] += v;
        sum2[c] += v * v;
      }
    }
  }
  if (n < 2) throw std::invalid_argument("channelStatistics: fewer than two projected points");
  std::vector<ChannelNorm> out(C);
  for (std::size_t c = 0; c < C; ++c) {
    const double mean = sum[c] / n, var = std::max(0.0, sum2[c] / n - mean * mean);
    out[c] = {static_cast<float>(mean), static_cast<float>(std::max(std::sqrt(var), 1e-6))};
  }
  return out;
}

std::string normYaml(const std::vector<LidarChannel>& channels, const std::vector<ChannelNorm>& norm, const std::string& comment) {
  if (channels.size() != norm.size()) throw std::invalid_argument("normYaml: one statistic per channel");
  std::ostringstream yaml;
  yaml << "# " << comment << "\nchannels:\n" << std::setprecision(6);
  for (std::size_t c = 0; c < norm.size(); ++c) {
    yaml << "  - {name: " << lidarChannelName(channels[c]) << ", mean: " << norm[c].mean << ", std: " << norm[c].std << "}\n";
  }
  return yaml.str();
}

std::vector<std::pair<LidarChannel, ChannelNorm>> readNormYaml(const std::filesystem::path& path) {
  std::vector<std::pair<LidarChannel, ChannelNorm>> out;
  try {
    const YAML::Node root = YAML::LoadFile(path.string());
    const YAML::Node list = root["channels"];
    if (!list || !list.IsSequence()) throw core::FileError(path, "no 'channels' list");
    for (std::size_t k = 0; k < list.size(); ++k) {
      const YAML::Node e = list[k];
      try {
        ChannelNorm n{e["mean"].as<float>(), e["std"].as<float>()};
        if (!(n.std > 0) || !std::isfinite(n.mean)) throw std::invalid_argument("std must be positive and mean finite");
        out.emplace_back(parseLidarChannel(e["name"].as<std::string>()), n);
      } catch (const std::exception& ex) {
        throw core::FileError(path, "channels[" + std::to_string(k) + "]: " + ex.what());
      }
    }
  } catch (const YAML::Exception& e) {
    throw core::FileError(path, e.what());
  }
  return out;
}

std::vector<ChannelNorm> adaptNorm(const RangeInputConfig& config, const std::vector<std::pair<LidarChannel, ChannelNorm>>& adapted,
                                   const std::vector<LidarChannel>& only) {
  std::vector<ChannelNorm> norm = config.norm.empty() ? std::vector<ChannelNorm>(config.channels.size()) : config.norm;
  for (LidarChannel ch : only) {
    auto a = std::find_if(adapted.begin(), adapted.end(), [&](const auto& e) { return e.first == ch; });
    if (a == adapted.end()) throw std::invalid_argument(std::string("adaptNorm: no statistics for channel ") + lidarChannelName(ch));
    auto c = std::find(config.channels.begin(), config.channels.end(), ch);
    if (c != config.channels.end()) norm[static_cast<std::size_t>(c - config.channels.begin())] = a->second;
  }
  return norm;
}

}  // namespace semfuse::perception

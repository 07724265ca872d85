#pragma once
/// Temperature scaling of the LiDAR network (Guo, Pleiss, Sun, Weinberger, "On Calibration
/// of Modern Neural Networks", ICML 2017): one scalar T fitted on labelled scans the network
/// was not trained on, so that softmax(z / T) is as confident as the network is right. The
/// paper fuses the LiDAR network's distribution with the cameras' by Bayes' rule (Eq. 3)
/// and sums log-probabilities in the map (Eq. 14): a network that is overconfident where it
/// is wrong outvotes a right camera there. The labels may be pseudo-labels (the camera-only
/// map's, Sec. 3.5) of a flight held out of the training: no ground truth is needed. No
/// LibTorch here: the network runs through LidarSegmenter.

#include <cstddef>
#include <cstdint>
#include <functional>
#include <vector>

#include "semfuse/learning/dataset.hpp"
#include "semfuse/perception/lidar_segmenter.hpp"

namespace semfuse::learning {

/// Labelled samples of a network's output: N rows of C log-probabilities (any per-row
/// constant offset, so logits do too) and their classes.
struct CalibrationSamples {
  std::size_t classes = 0;
  std::vector<float> log_probs;      ///< N x C, row-major
  std::vector<std::int32_t> labels;  ///< N, in [0, C)
  std::size_t size() const { return labels.size(); }
};

struct CalibrationScore {
  double nll = 0.0;       ///< mean negative log-likelihood of the labels, nats
  double ece = 0.0;       ///< expected calibration error: 15 equal-width confidence bins
  double confidence = 0.0;  ///< mean top-class probability
  double accuracy = 0.0;    ///< share of samples whose top class is the label
};

/// The samples' scores at temperature T (softmax(l / T) of each row). Throws
/// std::invalid_argument for an empty set, a label out of range or a T not positive.
CalibrationScore scoreCalibration(const CalibrationSamples& samples, double temperature);

struct TemperatureFit {
  double temperature = 1.0;
  CalibrationScore before;  ///< at T = 1
  CalibrationScore after;   ///< at the fitted T
  std::size_t samples = 0;
};

/// The T in [0.05, 20] of the least negative log-likelihood. The NLL is convex in 1 / T
/// (a log-sum-exp of linear functions minus a linear one), so a golden-section search over
/// log T finds it.
TemperatureFit fitTemperature(const CalibrationSamples& samples);

/// Samples from running `network` (as it is set up: its input; at T = 1 for a fit) on the
/// scans' labelled points: at most `max_samples` in all, evenly spread over each scan's
/// labelled points with a pixel. Without the kNN vote: T scales the logits before a vote,
/// which a fit on the voted output would not match. Throws std::invalid_argument for an empty set, a set without labelled
/// points, or a label space of another size than the network's.
CalibrationSamples collectCalibrationSamples(const perception::LidarSegmenter& network, const ScanDataset& scans,
                                             std::size_t max_samples = 2'000'000,
                                             const std::function<void(std::size_t, std::size_t)>& progress = {});

}  // namespace semfuse::learning

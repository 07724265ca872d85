#include "semfuse/fusion/cloud_fusion.hpp"

#include <algorithm>
#include <cmath>
#include <optional>
#include <stdexcept>
#include <string>
#include <cstring>
#include <limits>
#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tsl/robin_map.h>

#include "semfuse/core/hash.hpp"
#include "semfuse/core/log_prob.hpp"
#include "semfuse/core/simd.hpp"
#include "semfuse/geometry/scan_pose_table.hpp"

namespace semfuse::fusion {

double clusterTolerance(const CloudFusionConfig& c, double seed_distance_m) {
  return c.tolerance_scale * seed_distance_m * c.lidar_line_spacing_rad;  // Eq. (5)
}

std::vector<std::size_t> clusterBox(const std::vector<BoxPoint>& pts, const CloudFusionConfig& cfg) {
  std::vector<std::size_t> out;
  if (pts.empty()) return out;
  if (cfg.clustering == BoxClustering::kNone) {
    for (std::size_t i = 0; i < pts.size(); ++i) out.push_back(i);
    return out;
  }
  // The seed: the point at the quantile of camera distance (foreground objects are near).
  std::vector<std::pair<double, std::size_t>> by_distance(pts.size());
  for (std::size_t i = 0; i < pts.size(); ++i) by_distance[i] = {pts[i].p_C.norm(), i};
  const std::size_t q = std::min(pts.size() - 1, static_cast<std::size_t>(cfg.seed_quantile * (pts.size() - 1) + 0.5));
  std::nth_element(by_distance.begin(), by_distance.begin() + static_cast<std::ptrdiff_t>(q), by_distance.end());
  const auto [d_seed, seed] = by_distance[q];
  if (cfg.clustering == BoxClustering::kDepthBand) {
    for (std::size_t i = 0; i < pts.size(); ++i) {
      if (std::abs(pts[i].p_C.norm() - d_seed) <= cfg.depth_band_m) out.push_back(i);
    }
    return out;
  }
  // Euclidean growth with tolerance tau (Eq. 5). Neighbours come from a grid: the points
  // sorted by cell, a hash map from a cell to its run.
  const double tau = clusterTolerance(cfg, d_seed);
  // Cells of 3 tau: neighbours within tau still lie in the 27 cells around a point, with
  // far fewer cells (27 lookups each) for the same points; larger cells cost more distance
  // checks (3 tau: a third of the time of tau on bench_fusion's boxes).
  const double cell = 3 * tau;
  auto cellOf = [cell](const Eigen::Vector3d& p) { return Eigen::Vector3i((p / cell).array().floor().cast<int>()); };
  std::vector<std::pair<std::uint64_t, std::size_t>> by_cell(pts.size());
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const Eigen::Vector3i c = cellOf(pts[i].p_C);
    if (!core::packableCell(c)) throw std::invalid_argument("clusterBox: point " + std::to_string(i) + " is too far for the cell grid");
    by_cell[i] = {core::packCell(c), i};
  }
  std::sort(by_cell.begin(), by_cell.end());
  // Runs of points sharing a cell; a run's neighbour runs (its 27 cells) are looked up once,
  // when the first of its points is expanded.
  struct Run {
    std::size_t begin, end;
    std::uint64_t cell;
    std::size_t neighbours_begin = 0, neighbours_end = 0;
    bool looked_up = false;
  };
  std::vector<Run> runs;
  std::vector<std::uint32_t> run_of(pts.size());
  tsl::robin_map<std::uint64_t, std::uint32_t, core::MixHash> run_at;
  for (std::size_t k = 0; k < by_cell.size();) {
    std::size_t e = k;
    while (e < by_cell.size() && by_cell[e].first == by_cell[k].first) run_of[by_cell[e++].second] = static_cast<std::uint32_t>(runs.size());
    run_at.emplace(by_cell[k].first, static_cast<std::uint32_t>(runs.size()));
    runs.push_back({k, e, by_cell[k].first});
    k = e;
  }
  // Each run keeps its points not yet in the cluster at its front, [begin, alive), so that
  // an expansion looks only at candidates (a point taken leaves its run's live part).
  std::vector<std::size_t> alive(runs.size()), slot(pts.size());
  for (std::size_t r = 0; r < runs.size(); ++r) alive[r] = runs[r].end;
  for (std::size_t k = 0; k < by_cell.size(); ++k) slot[by_cell[k].second] = k;
  auto take = [&](std::size_t j) {
    const std::size_t r = run_of[j], k = slot[j], e = --alive[r];
    std::swap(by_cell[k], by_cell[e]);
    slot[by_cell[k].second] = k, slot[by_cell[e].second] = e;
  };
  std::vector<std::uint32_t> neighbours;
  std::vector<std::size_t> frontier{seed};
  take(seed);
  const double tau2 = tau * tau;
  while (!frontier.empty()) {
    const std::size_t i = frontier.back();
    frontier.pop_back();
    out.push_back(i);
    Run& run = runs[run_of[i]];
    if (!run.looked_up) {
      run.looked_up = true;
      run.neighbours_begin = neighbours.size();
      const Eigen::Vector3i c = cellOf(pts[i].p_C);
      for (int dx = -1; dx <= 1; ++dx)
        for (int dy = -1; dy <= 1; ++dy)
          for (int dz = -1; dz <= 1; ++dz) {
            const Eigen::Vector3i n = c + Eigen::Vector3i(dx, dy, dz);
            if (!core::packableCell(n)) continue;
            const auto it = run_at.find(core::packCell(n));
            if (it != run_at.end()) neighbours.push_back(it->second);
          }
      run.neighbours_end = neighbours.size();
    }
    for (std::size_t r = run.neighbours_begin; r < run.neighbours_end; ++r) {
      const std::uint32_t nr = neighbours[r];
      for (std::size_t k = runs[nr].begin; k < alive[nr];) {
        const std::size_t j = by_cell[k].second;
        if ((pts[j].p_C - pts[i].p_C).squaredNorm() <= tau2) {
          take(j);  // moves another live point into slot k
          frontier.push_back(j);
        } else {
          ++k;
        }
      }
    }
  }
  std::sort(out.begin(), out.end());
  return out;
}

void interpolateScores(const core::ProbImage& img, double u, double v, float* out) {
  const int c = img.channels();
  const int u0 = std::clamp(static_cast<int>(std::floor(u)), 0, img.width() - 1);
  const int v0 = std::clamp(static_cast<int>(std::floor(v)), 0, img.height() - 1);
  const int u1 = std::min(u0 + 1, img.width() - 1), v1 = std::min(v0 + 1, img.height() - 1);
  const float a = static_cast<float>(std::clamp(u - u0, 0.0, 1.0)), b = static_cast<float>(std::clamp(v - v0, 0.0, 1.0));
  const float *p00 = img.at(u0, v0), *p10 = img.at(u1, v0), *p01 = img.at(u0, v1), *p11 = img.at(u1, v1);
  for (int k = 0; k < c; ++k) {
    out[k] = (1 - b) * ((1 - a) * p00[k] + a * p10[k]) + b * ((1 - a) * p01[k] + a * p11[k]);
  }
}

void bayesUpdateScores(core::ScoreKind kind, const float* s, float* post, std::size_t n) {
  // Eq. (2) and (3) in one step: log softmax(s)_i = s_i - logsumexp(s), and the constant
  // logsumexp(s) cancels in the normalisation of Eq. (13), so the posterior is
  // normalize(L_i + s_i): one logsumexp instead of two.
  if (kind == core::ScoreKind::kProbabilities) {
    for (std::size_t i = 0; i < n; ++i) post[i] += s[i] > 0.0f ? std::max(std::log(s[i]), core::kLogProbFloor) : core::kLogProbFloor;
  } else {
    for (std::size_t i = 0; i < n; ++i) post[i] += s[i];
  }
  core::normalizeLog(post, n);  // Eq. (13), (17)
}

void scoresToLogProbs(core::ScoreKind kind, const float* s, float* out, std::size_t n) {
  std::fill_n(out, n, 0.0f);  // a flat prior: the update leaves the scores' own distribution
  bayesUpdateScores(kind, s, out, n);
}

float detectionProbability(const core::Detection2D& d, double u, double v) {
  const double su = 0.5 * d.box.width(), sv = 0.5 * d.box.height();
  const double du = (u - d.box.centerX()) / su, dv = (v - d.box.centerY()) / sv;
  return static_cast<float>(d.score * std::exp(-0.5 * (du * du + dv * dv)));
}

namespace {

void checkCamera(const CameraObservation& cam, std::size_t c, std::size_t index) {
  const std::string where = "fuseCloud: camera " + std::to_string(index);
  if (!cam.camera) throw std::invalid_argument(where + " has no camera model");
  if (!cam.scores) return;
  if (cam.scores->width() != cam.camera->width() || cam.scores->height() != cam.camera->height()) {
    throw std::invalid_argument(where + ": score image " + std::to_string(cam.scores->width()) + "x" +
                                std::to_string(cam.scores->height()) + " does not match the intrinsics " +
                                std::to_string(cam.camera->width()) + "x" + std::to_string(cam.camera->height()));
  }
  if (static_cast<std::size_t>(cam.scores->channels()) != c) {
    throw std::invalid_argument(where + ": score image has " + std::to_string(cam.scores->channels()) +
                                " channels for " + std::to_string(c) + " classes");
  }
  if (cam.scores->data().size() > static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max())) {
    throw std::invalid_argument(where + ": a score image of more than 2^31 floats");  // the taps' offsets are int32
  }
}

}  // namespace

namespace {

/// The points one camera sees in a block, with their pixels (structure of arrays, so that
/// pass 2 loads the pixels of W hits as vectors).
struct Hits {
  std::vector<std::uint32_t> point;
  std::vector<float> u, v;
  void clear() { point.clear(), u.clear(), v.clear(); }
  void push(std::uint32_t p, float pu, float pv) { point.push_back(p), u.push_back(pu), v.push_back(pv); }
};

/// A point inside detection `det` of `camera`, with its position in that camera's frame.
struct BoxHit {
  std::uint32_t camera, det, point;
  float u, v;
  Eigen::Vector3d p_C;
};

/// What one block of points leaves for the detection fusion after it.
struct Block {
  std::vector<BoxHit> box_hits;
  std::vector<std::uint32_t> saved_points;  ///< points in a box (sorted) ...
  std::vector<float> saved_probs;           ///< ... and their LiDAR-only distributions
  CloudFusionStats stats;
};

constexpr std::size_t kBlockPoints = 4096;
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

/// The four bilinear taps of W hits in one image: the offset of each hit's pixel (u0, v0)
/// and the steps to (u1, v0) and (u0, v1), in floats, with the four weights.
template <int W>
struct Taps {
  using V = typename core::Simd<W>::F;
  using I = typename core::Simd<W>::I;
  I at, du, dv;
  V w00, w10, w01, w11;

  /// Hits [i, i + W) of u and v (n of them in all; lanes past n get pixel (0, 0)), pixel
  /// centres at integers, clamped to the image as interpolateScores() does.
  SEMFUSE_INLINE Taps(const core::ProbImage& img, const float* u, const float* v, std::size_t i, std::size_t n) {
    V U{}, Vv{};
    if (i + W <= n) {
      U = core::loadv<V>(u + i), Vv = core::loadv<V>(v + i);
    } else {
      for (std::size_t l = 0; i + l < n; ++l) U[l] = u[i + l], Vv[l] = v[i + l];
    }
    const int C = img.channels(), w = img.width(), h = img.height();
    // u, v >= -0.5 (inImage): truncation floors except on (-1, 0), where the clamp to 0
    // gives floor's result anyway.
    I u0 = __builtin_convertvector(U, I), v0 = __builtin_convertvector(Vv, I);
    u0 = u0 < 0 ? I{} : (u0 > w - 1 ? I{} + (w - 1) : u0);
    v0 = v0 < 0 ? I{} : (v0 > h - 1 ? I{} + (h - 1) : v0);
    const V a = core::minv(core::maxv(U - __builtin_convertvector(u0, V), V{}), core::splat<V>(1.0f));
    const V b = core::minv(core::maxv(Vv - __builtin_convertvector(v0, V), V{}), core::splat<V>(1.0f));
    at = (v0 * w + u0) * C;  // below 2^31: fuseCloud checks the image size
    du = (u0 < w - 1 ? I{} + C : I{});
    dv = (v0 < h - 1 ? I{} + w * C : I{});
    w00 = (1.0f - a) * (1.0f - b), w10 = a * (1.0f - b), w01 = (1.0f - a) * b, w11 = a * b;
  }
};

/// Eq. (2)-(3) for the hits of one camera: the scores at each hit's pixel by bilinear
/// interpolation, added to the point's log distribution, normalised in log space. Scores
/// are logits or log-probabilities (the soft-max normaliser cancels). Hits go in groups of
/// W: their taps and the logarithm of Eq. (17) as vectors across the group; the pixels of
/// the next group are prefetched while this one is fused, since the lookups are what the
/// pass waits for. A camera sees each point once, so a group holds distinct points.
template <int W, int K>
SEMFUSE_INLINE void updateHitsT(const core::ProbImage& img, const float* u, const float* v, const std::uint32_t* point,
                                std::size_t n, float* log_probs) {
  using Chunks = core::ClassChunks<W, K>;
  using V = typename Chunks::V;
  const Chunks ch(img.channels());
  const std::size_t C = static_cast<std::size_t>(img.channels());
  const float* base = img.data().data();
  Taps<W> next(img, u, v, 0, n);
  for (std::size_t i = 0; i < n; i += W) {
    const Taps<W> t = next;
    const std::size_t m = std::min<std::size_t>(W, n - i);
    if (i + W < n) {
      next = Taps<W>(img, u, v, i + W, n);
      for (std::size_t l = 0; l < W && i + W + l < n; ++l) {  // rows v0 and v1: 2 C floats, up to 3 lines each
        for (const float* q : {base + next.at[l], base + next.at[l] + next.dv[l]}) {
          __builtin_prefetch(q), __builtin_prefetch(q + C), __builtin_prefetch(q + 2 * C - 1);
        }
      }
    }
    V x_m{}, rest{};
    for (std::size_t l = 0; l < m; ++l) {
      V x[Chunks::kArray];
      float* post = log_probs + static_cast<std::size_t>(point[i + l]) * C;
      const float* p00 = base + t.at[l];
      ch.load(post, x);
      ch.addScaled(x, p00, t.w00[l]);
      ch.addScaled(x, p00 + t.du[l], t.w10[l]);
      ch.addScaled(x, p00 + t.dv[l], t.w01[l]);
      ch.addScaled(x, p00 + t.dv[l] + t.du[l], t.w11[l]);
      rest[l] = ch.logSumExpRest(x, x_m[l]);
      ch.store(post, x);  // unnormalised until the group's logarithms are known
    }
    const V lse = x_m + core::log1pv(rest);  // Eq. (17)
    for (std::size_t l = 0; l < m; ++l) {
      V x[Chunks::kArray];
      float* post = log_probs + static_cast<std::size_t>(point[i + l]) * C;
      ch.load(post, x);
      ch.subtractClamped(x, lse[l], core::kLogProbFloor);  // Eq. (13)
      ch.store(post, x);
    }
  }
}

using UpdateHits = void (*)(const core::ProbImage&, const float*, const float*, const std::uint32_t*, std::size_t, float*);

template <int W, int K>
void updateHitsBaseline(const core::ProbImage& img, const float* u, const float* v, const std::uint32_t* point, std::size_t n,
                        float* log_probs) {
  updateHitsT<W, K>(img, u, v, point, n, log_probs);
}
#if SEMFUSE_HAVE_AVX2_KERNELS
template <int W, int K>
SEMFUSE_TARGET_AVX2 void updateHitsAvx2(const core::ProbImage& img, const float* u, const float* v, const std::uint32_t* point,
                                        std::size_t n, float* log_probs) {
  updateHitsT<W, K>(img, u, v, point, n, log_probs);
}
#endif

struct HitKernelMaker {
  using Kernels = UpdateHits;
  template <int W, int K>
  static Kernels baseline() {
    return updateHitsBaseline<W, K>;
  }
#if SEMFUSE_HAVE_AVX2_KERNELS
  template <int W, int K>
  static Kernels avx2() {
    return updateHitsAvx2<W, K>;
  }
#endif
};

/// T_C_A per camera (double and float), std::nullopt for a frame whose stamp the trajectory
/// does not cover (skipped and counted).
struct CameraMatrices {
  std::vector<std::optional<Eigen::Matrix<double, 3, 4>>> d;
  std::vector<Eigen::Matrix<float, 3, 4>> f;
};

CameraMatrices cameraMatrices(const std::vector<CameraObservation>& cameras, const geometry::Trajectory& T_W_B, const geometry::SE3& T_W_A,
                              CloudFusionStats& st) {
  CameraMatrices m{std::vector<std::optional<Eigen::Matrix<double, 3, 4>>>(cameras.size()), std::vector<Eigen::Matrix<float, 3, 4>>(cameras.size())};
  for (std::size_t c = 0; c < cameras.size(); ++c) {
    // T_C_W(t_c) = T_C_B * T_W_B(t_c)^-1, the first half of Eq. (1).
    if (auto T = T_W_B.tryPoseAt(cameras[c].stamp_s)) {
      m.d[c] = (cameras[c].T_B_C.inverse() * T->inverse() * T_W_A).matrix3x4();
      m.f[c] = m.d[c]->cast<float>();
    } else {
      ++st.cameras_outside_trajectory;
    }
  }
  return m;
}

/// Gathers the blocks in order (deterministic) and runs detection fusion, Eq. (4), on each
/// box's cluster; box points outside the cluster that carry the box's class are reset to
/// their LiDAR-only distribution.
void fuseDetections(core::PointCloud& cloud, std::size_t C, const std::vector<CameraObservation>& cameras, const std::vector<Block>& blocks,
                    const CloudFusionConfig& config, CloudFusionStats& st) {
  std::vector<std::vector<std::vector<const BoxHit*>>> box_points(cameras.size());
  for (std::size_t c = 0; c < cameras.size(); ++c) box_points[c].resize(cameras[c].detections.size());
  for (const Block& blk : blocks) {
    st.in_any_camera += blk.stats.in_any_camera;
    st.outside_trajectory += blk.stats.outside_trajectory;
    st.non_finite += blk.stats.non_finite;
    for (const BoxHit& h : blk.box_hits) box_points[h.camera][h.det].push_back(&h);
  }
  auto savedProbs = [&](std::uint32_t point) -> const float* {
    const Block& blk = blocks[point / kBlockPoints];
    const auto it = std::lower_bound(blk.saved_points.begin(), blk.saved_points.end(), point);
    return blk.saved_probs.data() + static_cast<std::size_t>(it - blk.saved_points.begin()) * C;
  };
  for (std::size_t c = 0; c < cameras.size(); ++c) {
    for (std::size_t j = 0; j < cameras[c].detections.size(); ++j) {
      const auto& d = cameras[c].detections[j];
      const auto& seen_pts = box_points[c][j];
      std::vector<BoxPoint> pts;
      pts.reserve(seen_pts.size());
      for (const BoxHit* h : seen_pts) pts.push_back({h->point, h->p_C});
      const std::vector<std::size_t> cluster = clusterBox(pts, config);
      std::vector<bool> in_cluster(pts.size(), false);
      for (std::size_t k : cluster) in_cluster[k] = true;
      for (std::size_t k = 0; k < pts.size(); ++k) {
        float* post = cloud.logProbs(pts[k].index);
        if (in_cluster[k]) {
          // Eq. (4) with the maximum-entropy completion: its log is log((1 - p) / (C - 1))
          // for every class but the detected one, a constant that the normalisation
          // cancels, so only the detected class moves, by the log of the ratio.
          post[d.class_id] += std::log(core::maxEntropyRatio(detectionProbability(d, seen_pts[k]->u, seen_pts[k]->v), C));
          core::normalizeLog(post, C);
          ++st.detection_updates;
        } else if (core::argmax(post, C) == d.class_id) {
          std::copy_n(savedProbs(seen_pts[k]->point), C, post);
          ++st.detection_resets;
        }
      }
    }
  }
}

}  // namespace

CloudFusionStats fuseCloud(core::PointCloud& cloud, std::size_t C, const geometry::Trajectory& T_W_B,
                           const geometry::SE3& T_B_L, const std::vector<CameraObservation>& cameras,
                           const CloudFusionConfig& config, std::vector<bool>* in_camera) {
  config.validate();
  for (std::size_t i = 0; i < cameras.size(); ++i) checkCamera(cameras[i], C, i);
  if (cloud.size() >= std::numeric_limits<std::uint32_t>::max()) throw std::invalid_argument("fuseCloud: more than 2^32 points");
  CloudFusionStats st;
  st.points = cloud.size();
  for (const auto& cam : cameras) {
    for (const auto& d : cam.detections) st.unknown_class_detections += d.class_id >= C;
  }
  if (config.mode == FusionMode::kCameraOnly) {
    cloud.initLogProbs(C);
  } else if (cloud.numClasses() != C) {
    throw std::invalid_argument("fuseCloud: the mode needs the LiDAR network's " + std::to_string(C) +
                                " log-probabilities per point; the cloud has " + std::to_string(cloud.numClasses()));
  }
  if (in_camera) in_camera->assign(cloud.size(), false);
  if (config.mode == FusionMode::kLidarOnly) return st;
  // Eq. (1) in two halves. Every point goes, at its own stamp, into a frame A fixed for
  // the scan: the LiDAR at the scan's stamp (or the trajectory's nearest end), so that its
  // coordinates stay small enough for float. T_C_A = T_C_W(t_c) T_W_A is then one matrix
  // per camera for all points, and the projection runs on whole blocks of points.
  const double t_A = std::clamp(cloud.stamp_s, T_W_B.empty() ? cloud.stamp_s : T_W_B.startTime(),
                                T_W_B.empty() ? cloud.stamp_s : T_W_B.endTime());
  const geometry::SE3 T_W_A = T_W_B.empty() ? geometry::SE3() : T_W_B.poseAt(t_A) * T_B_L;
  const CameraMatrices M_C_A = cameraMatrices(cameras, T_W_B, T_W_A, st);
  const std::size_t n_blocks = (cloud.size() + kBlockPoints - 1) / kBlockPoints;
  std::vector<Block> blocks(n_blocks);
  // T_A_L(t_l) = T_A_W T_W_B(t_l) T_B_L at every point's stamp, from a table over the scan.
  const geometry::ScanPoseTable T_A_L = geometry::ScanPoseTable::forCloud(cloud, T_W_B, T_B_L, T_W_A.inverse());
  // A thread's buffers, kept over its blocks.
  struct Scratch {
    std::vector<float> x, y, z, u, v, scores;
    std::vector<std::uint32_t> index, seen_list, box_list;
    std::vector<std::uint8_t> seen, in_box;  // all 0 between blocks
    std::vector<Hits> hits;  // per camera
  };
  tbb::enumerable_thread_specific<Scratch> scratch;
  // Blocks are independent (each point's updates stay in its block), so they run in
  // parallel; the result does not depend on the number of threads.
  const UpdateHits update_hits = core::pickChunkKernels<HitKernelMaker>(static_cast<int>(C));
  const float min_depth = static_cast<float>(config.min_depth_m);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n_blocks, 1), [&](const tbb::blocked_range<std::size_t>& range) {
    Scratch& s = scratch.local();
    if (s.x.empty()) {
      for (auto* a : {&s.x, &s.y, &s.z, &s.u, &s.v}) a->resize(kBlockPoints);
      s.scores.resize(C), s.index.resize(kBlockPoints), s.seen.assign(kBlockPoints, 0), s.in_box.assign(kBlockPoints, 0);
      s.hits.resize(cameras.size());
    }
    float *x = s.x.data(), *y = s.y.data(), *z = s.z.data();
    for (std::size_t b = range.begin(); b != range.end(); ++b) {
      Block& blk = blocks[b];
      const std::size_t first = b * kBlockPoints, last = std::min(cloud.size(), first + kBlockPoints);
      // Pass 1: every point into A at its own stamp.
      const std::size_t n = last - first;
      for (std::size_t k = 0; k < n; ++k) {
        const std::size_t i = first + k;
        const Eigen::Vector3f& p = cloud.positions[i];
        const float offset = cloud.time_offset_s[i];
        const bool finite = p.allFinite(), covered = T_A_L.covers(offset);
        const core::Float4 p_A = T_A_L.apply(offset, p.x(), p.y(), p.z());
        const bool ok = finite && covered;
        x[k] = ok ? p_A[0] : kNaN, y[k] = ok ? p_A[1] : kNaN, z[k] = ok ? p_A[2] : kNaN;  // NaN projects nowhere
        blk.stats.non_finite += !finite;
        blk.stats.outside_trajectory += finite && !covered;
      }
      // Per camera: T_C_A and the vector projection, block-wise.
      for (std::size_t c = 0; c < cameras.size(); ++c) {
        Hits& hits = s.hits[c];
        hits.clear();
        if (!M_C_A.d[c]) continue;
        const auto& cam = cameras[c];
        const std::size_t n_seen =
            cam.camera->projectVisible(M_C_A.f[c], x, y, z, n, min_depth, s.index.data(), s.u.data(), s.v.data());
        for (std::size_t j = 0; j < n_seen; ++j) {
          const std::size_t k = s.index[j];
          if (!s.seen[k]) s.seen[k] = 1, s.seen_list.push_back(static_cast<std::uint32_t>(k));
          const std::uint32_t point = static_cast<std::uint32_t>(first + k);
          if (cam.scores) hits.push(point, s.u[j], s.v[j]);
          for (std::size_t d = 0; d < cam.detections.size(); ++d) {
            const auto& det = cam.detections[d];
            if (det.class_id < C && det.box.contains(s.u[j], s.v[j])) {
              const Eigen::Vector3d p_C = M_C_A.d[c]->leftCols<3>() * Eigen::Vector3d(x[k], y[k], z[k]) + M_C_A.d[c]->col(3);
              blk.box_hits.push_back({static_cast<std::uint32_t>(c), static_cast<std::uint32_t>(d), point, s.u[j], s.v[j], p_C});
              if (!s.in_box[k]) s.in_box[k] = 1, s.box_list.push_back(static_cast<std::uint32_t>(k));
            }
          }
        }
      }
      std::sort(s.box_list.begin(), s.box_list.end());  // saved_points stays sorted (savedProbs searches it)
      for (const std::uint32_t k : s.box_list) {  // the LiDAR-only distribution, for the reset after clustering
        const std::size_t i = first + k;
        blk.saved_points.push_back(static_cast<std::uint32_t>(i));
        blk.saved_probs.insert(blk.saved_probs.end(), cloud.logProbs(i), cloud.logProbs(i) + C);
        s.in_box[k] = 0;
      }
      // Pass 2, camera after camera: bilinear score lookup and the Bayes update of Eq. (2)-(3).
      for (std::size_t c = 0; c < cameras.size(); ++c) {
        const Hits& hits = s.hits[c];
        if (hits.point.empty()) continue;
        const core::ProbImage& img = *cameras[c].scores;
        if (img.kind() != core::ScoreKind::kProbabilities) {
          update_hits(img, hits.u.data(), hits.v.data(), hits.point.data(), hits.point.size(), cloud.logProbs(0));
        } else {
          for (std::size_t j = 0; j < hits.point.size(); ++j) {
            interpolateScores(img, hits.u[j], hits.v[j], s.scores.data());
            bayesUpdateScores(img.kind(), s.scores.data(), cloud.logProbs(hits.point[j]), C);
          }
        }
      }
      blk.stats.in_any_camera += s.seen_list.size();
      for (const std::uint32_t k : s.seen_list) {
        if (in_camera) (*in_camera)[first + k] = true;  // distinct blocks never share a vector<bool> word: 4096 % 64 == 0
        s.seen[k] = 0;
      }
      s.seen_list.clear(), s.box_list.clear();
    }
  });
  fuseDetections(cloud, C, cameras, blocks, config, st);
  return st;
}

void dropPointsOutsideCameras(core::PointCloud& cloud, const std::vector<bool>& in_camera) {
  if (in_camera.size() != cloud.size()) {
    throw std::invalid_argument("dropPointsOutsideCameras: " + std::to_string(in_camera.size()) + " flags for " +
                                std::to_string(cloud.size()) + " points");
  }
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (!in_camera[i]) cloud.positions[i].setConstant(std::numeric_limits<float>::quiet_NaN());
  }
}

}  // namespace semfuse::fusion

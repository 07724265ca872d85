// The online pipeline: its queues, config, event order, and short simulated
// flights end to end, with a missing camera, dropped frames, out-of-order events and a
// playback too fast for the stages.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cstring>
#include <thread>

#include "semfuse/eval/confusion_matrix.hpp"
#include "semfuse/eval/map_eval.hpp"
#include "semfuse/io/file_util.hpp"
#include "semfuse/io/kitti.hpp"
#include "semfuse/pipeline/bounded_queue.hpp"
#include "semfuse/pipeline/runtime.hpp"
#include "semfuse/sim/simulation.hpp"
#include "test_utils/simulated_flight.hpp"
#include "test_utils/test_utils.hpp"

namespace semfuse::pipeline {
namespace {

// ------------------------------------------------------------------ queues

TEST(BoundedQueue, DropOldestKeepsTheNewestAndCounts) {
  BoundedQueue<int> q(2, QueuePolicy::kDropOldest);
  for (int i = 0; i < 5; ++i) EXPECT_TRUE(q.push(i));
  const QueueCounters c = q.counters();
  EXPECT_EQ(c.pushed, 5u);
  EXPECT_EQ(c.dropped, 3u);
  EXPECT_EQ(c.max_depth, 2u);
  EXPECT_EQ(q.pop(), 3);
  EXPECT_EQ(q.pop(), 4);
  q.close();
  EXPECT_EQ(q.pop(), std::nullopt);
  EXPECT_FALSE(q.push(9));  // closed: refused
}

TEST(BoundedQueue, BlockingWaitsForRoomAndLosesNothing) {
  BoundedQueue<int> q(1, QueuePolicy::kBlock);
  std::atomic<int> pushed{0};
  std::thread producer([&] {
    for (int i = 0; i < 100; ++i) {
      q.push(i);
      ++pushed;
    }
    q.close();
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_LE(pushed.load(), 2);  // held back by the full queue
  int expected = 0;
  while (const auto v = q.pop()) EXPECT_EQ(*v, expected++);
  producer.join();
  EXPECT_EQ(expected, 100);
  EXPECT_EQ(q.counters().dropped, 0u);
}

TEST(BoundedQueue, CloseWakesAWaitingConsumerAndDrainsFirst) {
  BoundedQueue<int> q(4, QueuePolicy::kDropOldest);
  q.push(7);
  std::optional<int> first, second;
  std::thread consumer([&] {
    first = q.pop();
    second = q.pop();  // waits until close()
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(10));
  q.close();
  consumer.join();
  EXPECT_EQ(first, 7);
  EXPECT_EQ(second, std::nullopt);
}

// ------------------------------------------------------------------ config

TEST(PipelineConfig, YamlRoundTripsAndUnknownKeysNameTheField) {
  test::TempDir dir;
  PipelineConfig c;
  c.playback = Playback::kFast;
  c.camera_rates_hz["rgb_top"] = 2.5;
  c.cloud.mode = fusion::FusionMode::kCameraOnly;
  c.cloud.clustering = fusion::BoxClustering::kDepthBand;
  c.map.crop_radius_m = 33;
  io::atomicWriteText(dir.path() / "a.yaml", pipelineConfigYaml(c));
  const PipelineConfig back = loadPipelineConfig(dir.path() / "a.yaml");
  EXPECT_EQ(pipelineConfigYaml(back), pipelineConfigYaml(c));
  EXPECT_EQ(back.cameraRate("rgb_top"), 2.5);
  EXPECT_EQ(back.cameraRate("rgb_bottom"), 5.0);

  // The documented defaults file is the built-in defaults.
  EXPECT_EQ(pipelineConfigYaml(loadPipelineConfig(SEMFUSE_CONFIG_DIR "/pipeline/default.yaml")), pipelineConfigYaml(PipelineConfig()));

  io::atomicWriteText(dir.path() / "b.yaml", "sync:\n  max_frame_age: 0.1\n");
  SEMFUSE_EXPECT_THROW_WITH(loadPipelineConfig(dir.path() / "b.yaml"), "'sync.max_frame_age': not a setting here");
  io::atomicWriteText(dir.path() / "c.yaml", "cloud_fusion: {mode: early}\n");
  SEMFUSE_EXPECT_THROW_WITH(loadPipelineConfig(dir.path() / "c.yaml"), "'cloud_fusion.mode'");
  io::atomicWriteText(dir.path() / "d.yaml", "playback: {speed: -1}\n");
  SEMFUSE_EXPECT_THROW_WITH(loadPipelineConfig(dir.path() / "d.yaml"), "'playback.speed' must be positive");
  io::atomicWriteText(dir.path() / "e.yaml", "lidar: {backend: network}\n");
  SEMFUSE_EXPECT_THROW_WITH(loadPipelineConfig(dir.path() / "e.yaml"), "'lidar.model' is required");
  io::atomicWriteText(dir.path() / "f.yaml", "map: {voxel_m: fast}\n");
  SEMFUSE_EXPECT_THROW_WITH(loadPipelineConfig(dir.path() / "f.yaml"), "'map.voxel_m'");
  io::atomicWriteText(dir.path() / "g.yaml", "cameras: {backend: network, detector: d.yaml}\n");
  SEMFUSE_EXPECT_THROW_WITH(loadPipelineConfig(dir.path() / "g.yaml"), "'cameras.segmenter' is required with the network backend");
  io::atomicWriteText(dir.path() / "h.yaml", "cameras: {backend: cnn}\n");
  SEMFUSE_EXPECT_THROW_WITH(loadPipelineConfig(dir.path() / "h.yaml"), "'cameras.backend': 'cnn' is not one of sim, network");
}

// ------------------------------------------------------------------ flights

class ShortFlight : public test::SimulatedFlight<ShortFlight> {
 protected:
  static void SetUpTestSuite() {
    sim::SimulationConfig cfg = campus(1.6, false);
    cfg.rig = sim::SensorRig::uav(512);
    simulate(cfg);
  }
  static PipelineConfig fastConfig() {
    PipelineConfig c;
    c.playback = Playback::kFast;
    c.camera_rate_hz = 0;  // every frame
    return c;
  }
};

/// Collects what the sink sees.
struct Collected {
  std::vector<std::size_t> scans;
  std::vector<std::vector<core::ClassId>> labels, lidar_labels;
  std::vector<std::vector<float>> log_probs;
  std::size_t images = 0, images_with_thermal = 0;
  eval::ConfusionMatrix fused_fov{15}, lidar_all{15}, fused_all{15};
  PipelineSinks sinks() {
    return {[this](const ScanResult& r) {
              scans.push_back(r.scan);
              const auto pred = r.cloud.argmaxLabels();
              labels.push_back(pred);
              lidar_labels.push_back(r.lidar_labels);
              log_probs.push_back(r.cloud.logProbData());
              eval::addPointWise(fused_fov, r.cloud, pred, {&r.in_camera});
              eval::addPointWise(fused_all, r.cloud, pred);
              eval::addPointWise(lidar_all, r.cloud, r.lidar_labels);
            },
            [this](const ImageResult& r) {
              ++images;
              images_with_thermal += r.thermal_frame ? 1 : 0;
              EXPECT_EQ(r.labels.cols, r.frame->depth_m.cols);
              EXPECT_FALSE(r.fused);  // nobody asked for the probabilities
            },
            {}};
  }
};

const StageReport& stage(const PipelineReport& rep, const std::string& name) {
  for (const auto& s : rep.stages) {
    if (s.name == name) return s;
  }
  throw std::out_of_range("no stage " + name);
}

TEST(SequenceSourceOrder, ScansAreReleasedAtTheEndOfTheSweepAfterTheFramesBeforeIt) {
  io::SequenceManifest m;
  io::LidarStream l;
  l.rate_hz = 10;
  l.stamps_s = {0.0, 0.1, 0.2};
  m.lidars.push_back(l);
  io::CameraStream c;
  c.stamps_s = {0.0, 0.1, 0.2, 0.3};
  m.cameras.push_back(c);
  SequenceSource src(m, 0, 0.0, 0.25);  // scans 0-2, frames 0-2
  std::vector<std::pair<SensorEvent::Kind, double>> got;
  while (const auto e = src.next()) got.emplace_back(e->kind, e->stamp_s);
  using K = SensorEvent::Kind;
  const std::vector<std::pair<K, double>> want = {{K::kCamera, 0.0}, {K::kCamera, 0.1}, {K::kLidar, 0.1},
                                                   {K::kCamera, 0.2}, {K::kLidar, 0.2}, {K::kLidar, 0.30000000000000004}};
  ASSERT_EQ(got.size(), want.size());
  for (std::size_t k = 0; k < got.size(); ++k) {
    EXPECT_EQ(got[k].first, want[k].first) << k;
    EXPECT_NEAR(got[k].second, want[k].second, 1e-12) << k;
  }
}

TEST_F(ShortFlight, FastPlaybackFusesEveryScanReproduciblyAboveTheFloor) {
  const std::size_t scans = sequence_->manifest().lidars[0].stamps_s.size();
  Collected a, b;
  Runtime rt_a(*sequence_, *space_, fastConfig(), perception_);
  auto src_a = rt_a.sequenceSource();
  const PipelineReport rep = rt_a.run(src_a, a.sinks());
  EXPECT_GT(rt_a.map().size(), 1000u);
  Runtime rt_b(*sequence_, *space_, fastConfig(), perception_);
  auto src_b = rt_b.sequenceSource();
  rt_b.run(src_b, b.sinks());
  ASSERT_EQ(a.scans.size(), scans);
  EXPECT_EQ(rep.scans_out, scans);
  EXPECT_EQ(a.images, 2 * sequence_->manifest().cameras[0].stamps_s.size());  // two RGB-D cameras
  // Each RGB-D camera's first frame precedes the first thermal frame (the simulated rig's
  // stamp offsets): those two go without thermal detections.
  EXPECT_EQ(rep.image_sync.at("thermal").none_yet, 2u);
  EXPECT_EQ(a.images_with_thermal, a.images - 2);
  for (const auto& s : rep.stages) {
    EXPECT_EQ(s.dropped, 0u) << s.name;  // as fast as possible loses nothing
    EXPECT_EQ(s.failed, 0u) << s.name;
    if (s.name != "source (playback)") {
      EXPECT_EQ(s.processed, s.received) << s.name;
    }
  }
  EXPECT_EQ(stage(rep, "cloud fusion").processed, scans);
  for (const auto& [name, st] : rep.scan_sync) EXPECT_EQ(st.matched, scans) << name;
  // Reproducible bit for bit: every point's fused log-probabilities, and the map.
  ASSERT_EQ(b.labels.size(), a.labels.size());
  for (std::size_t k = 0; k < a.labels.size(); ++k) {
    EXPECT_EQ(a.labels[k], b.labels[k]) << "scan " << k;
    ASSERT_EQ(a.log_probs[k].size(), b.log_probs[k].size()) << "scan " << k;
    EXPECT_EQ(std::memcmp(a.log_probs[k].data(), b.log_probs[k].data(), a.log_probs[k].size() * sizeof(float)), 0) << "scan " << k;
  }
  EXPECT_TRUE(rt_a.map().identical(rt_b.map()));
  // The floor: fusion with the simulated cameras beats the simulated LiDAR model.
  std::printf("pipeline on a 1.6 s flight: point-wise mIoU LiDAR-only %.1f %%, fused %.1f %% (all points), fused %.1f %% (camera FoV)\n",
              100 * a.lidar_all.meanIou(), 100 * a.fused_all.meanIou(), 100 * a.fused_fov.meanIou());
  // Floors from seeds 1-5 (scripts/seed-sweep.sh; docs/testing.md: the lowest less 3 points,
  // a difference less 1): fused in the camera FoV 54.1, 62.6, 73.8, 76.4, 53.6 %; fused over
  // LiDAR-only, all points, +6.5, +3.8, +4.7, +4.3, +3.6.
  EXPECT_GT(a.fused_fov.meanIou(), 0.506);
  EXPECT_GT(a.fused_all.meanIou(), a.lidar_all.meanIou() + 0.026);
  EXPECT_GT(rep.cpu_s, 0.0);
  EXPECT_FALSE(rep.memory.empty());
  EXPECT_NE(rep.table().find("| cloud fusion | " + std::to_string(scans) + " | " + std::to_string(scans) + " | 0 |"), std::string::npos);
}

/// A source that leaves out or reorders some of a sequence's events.
class EditedSource : public SensorSource {
 public:
  EditedSource(SequenceSource inner, std::function<bool(const SensorEvent&)> keep, bool delay_first_scan = false)
      : inner_(std::move(inner)), keep_(std::move(keep)) {
    while (const auto e = inner_.next()) {
      if (keep_(*e)) events_.push_back(*e);
    }
    if (delay_first_scan) {  // the first scan arrives right after the second one
      std::vector<std::size_t> scans;
      for (std::size_t k = 0; k < events_.size(); ++k) {
        if (events_[k].kind == SensorEvent::Kind::kLidar) scans.push_back(k);
      }
      const SensorEvent first = events_[scans[0]];
      events_.erase(events_.begin() + static_cast<std::ptrdiff_t>(scans[0]));
      events_.insert(events_.begin() + static_cast<std::ptrdiff_t>(scans[1]), first);
    }
  }
  std::optional<SensorEvent> next() override {
    if (next_ == events_.size()) return std::nullopt;
    return events_[next_++];
  }

 private:
  SequenceSource inner_;
  std::function<bool(const SensorEvent&)> keep_;
  std::vector<SensorEvent> events_;
  std::size_t next_ = 0;
};

TEST_F(ShortFlight, AMissingCameraAndDroppedFramesDegradeToFewerCamerasAndAreCounted) {
  const auto& m = sequence_->manifest();
  const std::size_t scans = m.lidars[0].stamps_s.size();
  ASSERT_EQ(m.cameras[0].name, "rgb_top");
  PipelineConfig cfg = fastConfig();
  cfg.max_frame_age_s = 0.12;  // one frame period and a bit: a dropped frame makes the next scan go without
  Runtime rt(*sequence_, *space_, cfg, perception_);
  // rgb_top delivers nothing; the thermal camera loses every second frame.
  EditedSource src(rt.sequenceSource(), [&](const SensorEvent& e) {
    if (e.kind != SensorEvent::Kind::kCamera) return true;
    if (m.cameras[e.stream].name == "rgb_top") return false;
    return !(m.cameras[e.stream].kind == io::CameraKind::kThermal && e.index % 2 == 1);
  });
  Collected got;
  const PipelineReport rep = rt.run(src, got.sinks());
  EXPECT_EQ(got.scans.size(), scans);  // every scan still fused
  EXPECT_EQ(rep.scan_sync.at("rgb_top").none_yet, scans);
  EXPECT_EQ(rep.scan_sync.at("rgb_top").matched, 0u);
  EXPECT_EQ(rep.scan_sync.at("rgb_bottom").matched, scans);
  const FrameSyncStats& thermal = rep.scan_sync.at("thermal");
  EXPECT_EQ(thermal.matched + thermal.too_old + thermal.none_yet, scans);
  EXPECT_GT(thermal.too_old, 0u);
  EXPECT_GT(thermal.matched, 0u);
  EXPECT_EQ(rep.image_sync.at("thermal").matched + rep.image_sync.at("thermal").too_old + rep.image_sync.at("thermal").none_yet,
            got.images);
  EXPECT_EQ(got.images, m.cameras[1].stamps_s.size());  // only rgb_bottom's
  std::printf("pipeline without rgb_top and half the thermal frames: fused %.1f %% mIoU (camera FoV)\n", 100 * got.fused_fov.meanIou());
  // Seeds 1-5 (scripts/seed-sweep.sh): 48.6, 47.0, 62.2, 58.6, 69.8 %; the floor is the
  // lowest less 3 points.
  EXPECT_GT(got.fused_fov.meanIou(), 0.44);
}

TEST_F(ShortFlight, OutOfOrderEventsAreSkippedAndCounted) {
  Runtime rt(*sequence_, *space_, fastConfig(), perception_);
  EditedSource src(rt.sequenceSource(), [](const SensorEvent&) { return true; }, true);
  Collected got;
  const PipelineReport rep = rt.run(src, got.sinks());
  EXPECT_EQ(rep.events_out_of_order, 1u);  // the earlier scan, now after the later one
  EXPECT_EQ(got.scans.size(), sequence_->manifest().lidars[0].stamps_s.size() - 1);
}

const StageReport& stageStartingWith(const PipelineReport& rep, const std::string& prefix) {
  for (const auto& s : rep.stages)
    if (s.name.rfind(prefix, 0) == 0) return s;
  throw std::out_of_range("no stage " + prefix + "...");
}

TEST_F(ShortFlight, AnUnreadableScanAndAMissingFrameAreSkippedCountedAndTheRunGoesOn) {
  // docs/pipeline.md: an unreadable scan or frame is skipped, counted as failed, and the run
  // goes on. A copy of the flight with scan 3 truncated and rgb_top's frame 2 deleted: its
  // depth image, which the camera stage reads with either backend (the simulator's error
  // models take the label image, not the RGB; the networks take the RGB as well).
  test::TempDir dir;
  const auto copy = dir / "flight";
  std::filesystem::copy(flightDir(), copy, std::filesystem::copy_options::recursive);
  const auto& m = sequence_->manifest();
  const std::size_t scans = m.lidars[0].stamps_s.size();
  ASSERT_GT(scans, 5u);
  char scan_file[32];
  std::snprintf(scan_file, sizeof scan_file, "%06d.npz", 3);
  const auto scan3 = copy / "lidar" / m.lidars[0].name / scan_file;
  ASSERT_TRUE(std::filesystem::exists(scan3)) << scan3;
  test::truncateFile(scan3, std::filesystem::file_size(scan3) / 2);
  const io::CameraStream& top = m.camera("rgb_top");
  ASSERT_TRUE(std::filesystem::remove(copy / top.imagePath("depth", 2)));
  const io::Sequence damaged = io::Sequence::open(copy);
  Runtime rt(damaged, *space_, fastConfig(), perception_);
  Collected got;
  SequenceSource src = rt.sequenceSource();
  const PipelineReport rep = rt.run(src, got.sinks());
  EXPECT_EQ(stageStartingWith(rep, "LiDAR ").failed, 1u);
  EXPECT_EQ(stage(rep, "RGB-D perception rgb_top").failed, 1u);
  EXPECT_EQ(stage(rep, "RGB-D perception rgb_bottom").failed, 0u);
  EXPECT_EQ(rep.scans_out, scans - 1);
  EXPECT_EQ(got.scans.size(), scans - 1);
  EXPECT_EQ(std::count(got.scans.begin(), got.scans.end(), 3u), 0);
  EXPECT_EQ(got.images, m.cameras[0].stamps_s.size() + m.cameras[1].stamps_s.size() - 1);
  std::printf("pipeline with an unreadable scan and frame: fused %.1f %% mIoU (camera FoV)\n", 100 * got.fused_fov.meanIou());
  // The rest as good as ever. Seeds 1-5 (scripts/seed-sweep.sh): 53.9, 61.7, 74.0, 76.2,
  // 54.7 %; the floor is the lowest less 3 points.
  EXPECT_GT(got.fused_fov.meanIou(), 0.509);
}

TEST_F(ShortFlight, RealTimePlaybackTooFastForTheStagesDropsTheOldestInputs) {
  PipelineConfig cfg;
  cfg.playback = Playback::kRealTime;
  cfg.speed = 50;  // a scan every 2 ms: no stage keeps up
  cfg.camera_rate_hz = 0;
  cfg.queue_capacity = 1;
  Runtime rt(*sequence_, *space_, cfg, perception_);
  auto src = rt.sequenceSource();
  Collected got;
  const PipelineReport rep = rt.run(src, got.sinks());
  std::size_t dropped = 0;
  for (const auto& s : rep.stages) {
    dropped += s.dropped;
    if (s.name != "source (playback)") {
      EXPECT_EQ(s.received, s.processed + s.dropped + s.failed) << s.name;  // nothing lost uncounted
    }
  }
  EXPECT_GT(dropped, 0u);
  EXPECT_EQ(got.scans.size(), rep.scans_out);
  EXPECT_LT(rep.scans_out, sequence_->manifest().lidars[0].stamps_s.size());
  EXPECT_GE(rep.scans_out, 1u);  // the newest scan always gets through
  for (std::size_t k = 1; k < got.scans.size(); ++k) EXPECT_GT(got.scans[k], got.scans[k - 1]);  // in order
}

TEST_F(ShortFlight, AFailingSinkStopsTheRunWithItsErrorInsteadOfHanging) {
  for (const Playback mode : {Playback::kFast, Playback::kRealTime}) {
    PipelineConfig cfg = fastConfig();
    cfg.playback = mode;
    cfg.speed = 4;
    Runtime rt(*sequence_, *space_, cfg, perception_);
    auto src = rt.sequenceSource();
    PipelineSinks sinks;
    std::size_t seen = 0;
    sinks.scan = [&](const ScanResult&) {
      if (++seen == 3) throw std::runtime_error("disk full");
    };
    SEMFUSE_EXPECT_THROW_WITH(rt.run(src, sinks), "disk full");
    EXPECT_EQ(seen, 3u);
  }
}

TEST_F(ShortFlight, RealImageNetworksReplaceTheErrorModels) {
  SEMFUSE_REQUIRE_SHARED_DATA(data);
  // The committed model YAMLs, with the models' paths made absolute for the test's folder.
  const auto rebased = [&](const std::string& name) {
    std::string text = io::readTextFile(std::filesystem::path(SEMFUSE_CONFIG_DIR) / "models" / name);
    const std::string from = "../shared/", to = data.parent_path().string() + "/";
    for (std::size_t at = text.find(from); at != std::string::npos; at = text.find(from, at + to.size())) text.replace(at, from.size(), to);
    const auto path = dir_->path() / name;
    io::atomicWriteText(path, text);
    return path.string();
  };
  PipelineConfig cfg = fastConfig();
  cfg.duration_s = 0.5;
  cfg.camera_rate_hz = 2;
  cfg.camera_backend = Backend::kNetwork;
  cfg.camera_segmenter = rebased("espnetv2_s0.5.yaml");
  cfg.camera_image_scales["rgb_top"] = 0.5;  // one camera at half its size, the other at the model's
  cfg.camera_detector = rebased("fastestdet.yaml");
  cfg.thermal_detector = rebased("yolo_fastest_body.yaml");
  Runtime rt(*sequence_, *space_, cfg, perception_);
  std::size_t scans = 0, images = 0;
  PipelineSinks sinks{[&](const ScanResult&) { ++scans; },
                      [&](const ImageResult& r) {
                        ++images;
                        ASSERT_TRUE(r.frame->scores);
                        // The networks' output: probabilities at the camera's size (the error
                        // models give logits).
                        EXPECT_EQ(r.frame->scores->kind(), core::ScoreKind::kProbabilities);
                        EXPECT_EQ(r.frame->scores->width(), r.frame->depth_m.cols);
                      },
                      {}};
  SequenceSource src = rt.sequenceSource();
  const PipelineReport rep = rt.run(src, sinks);
  EXPECT_EQ(scans, 5u);
  EXPECT_GE(images, 2u);
  EXPECT_EQ(stage(rep, "RGB-D perception rgb_top").failed, 0u);
  EXPECT_EQ(stage(rep, "thermal detection thermal").failed, 0u);
  // A per-camera scale for a segmenter that stretches to a fixed input is an error up front.
  cfg.camera_segmenter = rebased("enet_cityscapes.yaml");
  SEMFUSE_EXPECT_THROW_WITH(Runtime(*sequence_, *space_, cfg, perception_), "'cameras.image_scales' needs a segmenter with 'input.resize: scale'");
}

TEST_F(ShortFlight, KnnBackProjectionRelabelsSomePointsOfTheLidarNetwork) {
  // The committed source network on the UAV's 128 beams, subsampled to its 64 rows: half of
  // the points gave no pixel and take their pixel's neighbour's scores, unless kNN votes.
  PipelineConfig cfg = fastConfig();
  cfg.lidar_backend = Backend::kNetwork;
  cfg.lidar_model = SEMFUSE_MODELS_DIR "/lidar/source_hdl64/best.pt";
  cfg.image_fusion = false;
  const auto run = [&](bool knn) {
    cfg.lidar_knn = knn;
    Collected c;
    Runtime rt(*sequence_, *space_, cfg, perception_);
    auto src = rt.sequenceSource();
    rt.run(src, c.sinks());
    return c;
  };
  const Collected plain = run(false), knn = run(true);
  ASSERT_EQ(plain.lidar_labels.size(), knn.lidar_labels.size());
  std::size_t points = 0, changed = 0;
  for (std::size_t s = 0; s < plain.lidar_labels.size(); ++s) {
    ASSERT_EQ(plain.lidar_labels[s].size(), knn.lidar_labels[s].size()) << s;
    for (std::size_t i = 0; i < plain.lidar_labels[s].size(); ++i) changed += plain.lidar_labels[s][i] != knn.lidar_labels[s][i];
    points += plain.lidar_labels[s].size();
  }
  ASSERT_GT(points, 10000u);
  // A vote among the nearest pixels in range changes few labels (the points at depth edges
  // and of small objects), but some.
  EXPECT_GT(changed, 0u);
  EXPECT_LT(static_cast<double>(changed) / static_cast<double>(points), 0.2);
}

TEST_F(ShortFlight, ConfigThatDoesNotFitTheSequenceIsAnError) {
  PipelineConfig cfg;
  cfg.lidar = "hdl-64e";
  SEMFUSE_EXPECT_THROW_WITH(Runtime(*sequence_, *space_, cfg, perception_), "hdl-64e");
  cfg = PipelineConfig();
  cfg.camera_rates_hz["fisheye"] = 1;
  SEMFUSE_EXPECT_THROW_WITH(Runtime(*sequence_, *space_, cfg, perception_), "fisheye");
  cfg = PipelineConfig();
  cfg.camera_image_scales["fisheye"] = 0.5;
  SEMFUSE_EXPECT_THROW_WITH(Runtime(*sequence_, *space_, cfg, perception_), "fisheye");
  cfg.camera_image_scales = {{"rgb_top", 0.0}};
  SEMFUSE_EXPECT_THROW_WITH(Runtime(*sequence_, *space_, cfg, perception_), "'cameras.image_scales.rgb_top' must be in (0, 8]");
  cfg = PipelineConfig();
  cfg.lidar_backend = Backend::kNetwork;
  cfg.lidar_model = (dir_->path() / "no-such-model.pt").string();  // the runtime loads the network itself
  SEMFUSE_EXPECT_THROW_WITH(Runtime(*sequence_, *space_, cfg, perception_), "no-such-model.pt");
  // The "sim" backends (the default cameras here) need the simulator's perception injected.
  SEMFUSE_EXPECT_THROW_WITH(Runtime(*sequence_, *space_, PipelineConfig(), nullptr), "no simulated perception was given");
}

}  // namespace
}  // namespace semfuse::pipeline

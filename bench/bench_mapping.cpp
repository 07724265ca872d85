// The semantic voxel map (paper Sec. 3.4): integrating a 131,072-point fused scan with 15
// classes at 0.25 m, n = 10, against OctoMap updating its nodes for the same points (no ray
// casting), and the hash-map choice behind the map. One core.
//   bench_mapping --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <cstdlib>
#include <benchmark/benchmark.h>
#include <octomap/OcTree.h>

#include <tsl/robin_map.h>

#include <unordered_map>

#include "semfuse/core/hash.hpp"
#include "semfuse/io/sequence.hpp"
#include "semfuse/mapping/semantic_map.hpp"
#include "semfuse/sim/error_models.hpp"
#include "campus_scene.hpp"

namespace {

using namespace semfuse;
constexpr std::size_t kPoints = 131072;

/// 131,072 points in the world frame with the LiDAR model's log-probabilities: simulated
/// OS0-128 scans of the campus flight (about 78k returns each) until there are enough.
struct Fixture : bench::CampusScene {
  core::PointCloud cloud;
  std::vector<std::uint64_t> keys;  ///< their voxel keys at 0.25 m

  Fixture() {
    const sim::SimulatedPerception perception({}, space);
    const io::LidarStream stream = rig.lidar.stream(rig.T_B_L);
    sim::LidarSimulator lidar(rig.lidar);
    cloud.initLogProbs(space.size());
    for (int k = 0; cloud.size() < kPoints; ++k) {
      const double t = 6.0 + 0.1 * k;
      const io::RangeScan scan = lidar.scan(caster, flight, rig.T_B_L, t, static_cast<std::uint64_t>(k));
      const core::PointCloud part = perception.lidar(scan, stream, static_cast<std::uint64_t>(k));
      const geometry::SE3 T_W_L = flight.poseAt(t) * rig.T_B_L;
      for (std::size_t i = 0; i < part.size() && cloud.size() < kPoints; ++i) {
        cloud.push_back((T_W_L * part.positions[i].cast<double>()).cast<float>(), 0, 0, 0);
        std::copy_n(part.logProbs(i), space.size(), cloud.logProbs(cloud.size() - 1));
      }
    }
    for (const auto& p : cloud.positions) keys.push_back(core::packCell((p.cast<double>() * 4.0).array().floor().cast<int>()));
  }
};

Fixture& fixture() {
  static Fixture f;
  return f;
}

void BM_SemanticMapIntegrate(benchmark::State& state) {
  Fixture& f = fixture();
  mapping::SemanticMapConfig cfg;
  cfg.horizon_scans = static_cast<std::size_t>(state.range(0));
  mapping::SemanticMap map(cfg, f.space.size());
  for (std::size_t k = 0; k < cfg.horizon_scans + 1; ++k) map.integrate(f.cloud, geometry::SE3());  // deques full
  for (auto _ : state) map.integrate(f.cloud, geometry::SE3());
  state.counters["points"] = static_cast<double>(f.cloud.size());
  state.counters["voxels"] = static_cast<double>(map.size());
  state.counters["bytes_per_voxel"] = map.bytesPerVoxel();
  state.counters["ns_per_point"] = benchmark::Counter(static_cast<double>(f.cloud.size()), benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_SemanticMapIntegrate)->ArgName("horizon")->Arg(10)->Arg(0)->Unit(benchmark::kMillisecond);

/// The map saved and loaded in both forms: the demo's map when SEMFUSE_BENCH_MAP names its
/// map.sfmap (demo-out/run/map.sfmap), else the fixture's points integrated ten times.
const mapping::SemanticMap& benchMap() {
  static const mapping::SemanticMap map = [] {
    if (const char* p = std::getenv("SEMFUSE_BENCH_MAP")) return mapping::SemanticMap::load(p);
    Fixture& f = fixture();
    mapping::SemanticMap m(mapping::SemanticMapConfig{}, f.space.size());
    for (int k = 0; k < 10; ++k) m.integrate(f.cloud, geometry::SE3());
    return m;
  }();
  return map;
}

void BM_MapSaveLoad(benchmark::State& state) {
  const bool compact = state.range(0) != 0, load = state.range(1) != 0;
  const mapping::SemanticMap& map = benchMap();
  const std::filesystem::path path = std::filesystem::temp_directory_path() / (compact ? "semfuse-bench-compact.sfmap" : "semfuse-bench-full.sfmap");
  const auto save = [&] { compact ? map.saveCompact(path) : map.save(path); };
  save();
  for (auto _ : state) {
    if (load) {
      benchmark::DoNotOptimize(mapping::SemanticMap::load(path).size());
    } else {
      save();
    }
  }
  state.counters["voxels"] = static_cast<double>(map.size());
  state.counters["MB"] = static_cast<double>(std::filesystem::file_size(path)) / 1e6;
  state.counters["B_per_voxel"] = static_cast<double>(std::filesystem::file_size(path)) / static_cast<double>(map.size());
  state.SetLabel(std::string(compact ? "compact" : "full") + (load ? " load" : " save"));
}
BENCHMARK(BM_MapSaveLoad)->ArgNames({"compact", "load"})->Args({0, 0})->Args({0, 1})->Args({1, 0})->Args({1, 1})->Unit(benchmark::kMillisecond);

// OctoMap, the reference occupancy map: updateNode per point (one log-odds float per node),
// no ray casting, the same points.
void BM_OctoMapUpdateNode(benchmark::State& state) {
  Fixture& f = fixture();
  octomap::OcTree tree(0.25);
  auto once = [&] {
    for (const auto& p : f.cloud.positions) tree.updateNode(octomap::point3d(p.x(), p.y(), p.z()), true);
  };
  once();
  for (auto _ : state) once();
  state.counters["nodes"] = static_cast<double>(tree.size());
  state.counters["bytes_per_leaf"] = static_cast<double>(tree.memoryUsage()) / static_cast<double>(tree.getNumLeafNodes());
}
BENCHMARK(BM_OctoMapUpdateNode)->Unit(benchmark::kMillisecond);

// The hash choice: find-or-insert of the scan's voxel keys, run by run as the map does, in
// a map that holds them already (steady state).
template <typename Map>
void BM_VoxelHash(benchmark::State& state) {
  Fixture& f = fixture();
  Map map;
  for (std::uint64_t k : f.keys) map.emplace(k, static_cast<std::uint32_t>(map.size()));
  std::uint64_t sum = 0;
  for (auto _ : state) {
    std::uint64_t last = ~0ull;
    std::uint32_t idx = 0;
    for (std::uint64_t k : f.keys) {
      if (k != last) idx = map.emplace(k, static_cast<std::uint32_t>(map.size())).first->second, last = k;
      sum += idx;
    }
  }
  benchmark::DoNotOptimize(sum);
  state.counters["keys"] = static_cast<double>(map.size());
}
using RobinMix = tsl::robin_map<std::uint64_t, std::uint32_t, core::MixHash>;
using RobinIdentity = tsl::robin_map<std::uint64_t, std::uint32_t>;
using StdIdentity = std::unordered_map<std::uint64_t, std::uint32_t>;
using StdMix = std::unordered_map<std::uint64_t, std::uint32_t, core::MixHash>;
BENCHMARK_TEMPLATE(BM_VoxelHash, RobinMix)->Unit(benchmark::kMillisecond);
BENCHMARK_TEMPLATE(BM_VoxelHash, RobinIdentity)->Unit(benchmark::kMillisecond);
BENCHMARK_TEMPLATE(BM_VoxelHash, StdIdentity)->Unit(benchmark::kMillisecond);
BENCHMARK_TEMPLATE(BM_VoxelHash, StdMix)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();

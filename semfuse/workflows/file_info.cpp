#include "semfuse/workflows/file_info.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cctype>
#include <fstream>
#include <iomanip>
#include <map>
#include <nlohmann/json.hpp>
#include <ostream>
#include <sstream>

#include "semfuse/core/error.hpp"
#include "semfuse/io/bag_file.hpp"
#include "semfuse/mapping/semantic_map.hpp"
#include "semfuse/io/file_util.hpp"
#include "semfuse/io/image_io.hpp"
#include "semfuse/io/kitti.hpp"
#include "semfuse/io/ouster.hpp"
#include "semfuse/io/pcd.hpp"
#include "semfuse/io/sequence.hpp"
#include "semfuse/io/ply.hpp"
#include "semfuse/io/torch_pickle.hpp"
#include "semfuse/perception/espnetv2.hpp"

namespace semfuse::workflows {
namespace {

namespace fs = std::filesystem;

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

void printCloud(const core::PointCloud& cloud, const core::LabelSpace& space, std::ostream& out) {
  out << "  points: " << cloud.size() << "\n";
  if (cloud.empty()) return;
  Eigen::Vector3f lo = cloud.positions[0], hi = lo;
  double range_sum = 0;
  for (const auto& p : cloud.positions) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
    range_sum += p.norm();
  }
  const auto [imin, imax] = std::minmax_element(cloud.intensity.begin(), cloud.intensity.end());
  out << std::fixed << std::setprecision(3) << "  bounds: x [" << lo.x() << ", " << hi.x()
      << "] y [" << lo.y() << ", " << hi.y() << "] z [" << lo.z() << ", " << hi.z() << "] m\n"
      << "  mean range: " << range_sum / cloud.size() << " m\n"
      << "  intensity: [" << *imin << ", " << *imax << "]\n";
  const auto [tmin, tmax] = std::minmax_element(cloud.time_offset_s.begin(), cloud.time_offset_s.end());
  if (*tmax > *tmin) out << "  time offsets: [" << *tmin << ", " << *tmax << "] s\n";
  if (cloud.hasRings()) {
    out << "  beams: " << *std::max_element(cloud.ring.begin(), cloud.ring.end()) + 1 << "\n";
  } else {
    out << "  beams: unknown\n";
  }
  std::vector<core::ClassId> labels = cloud.labels;
  if (labels.empty() && cloud.hasLogProbs()) labels = cloud.argmaxLabels();
  if (cloud.hasLogProbs()) out << "  class probabilities: " << cloud.numClasses() << " per point\n";
  if (!labels.empty()) {
    std::map<int, std::size_t> hist;
    for (auto l : labels) ++hist[l];
    out << "  labels (" << space.name() << "):\n";
    for (const auto& [id, count] : hist) {
      out << "    " << std::setw(3) << id << " " << std::left << std::setw(14)
          << space.nameOf(static_cast<core::ClassId>(id)) << std::right << std::setw(9) << count
          << "\n";
    }
  }
  out.unsetf(std::ios::floatfield);
}

/// True for labels written by `semfuse export-kitti`: DATASET/<space>.yaml beside
/// DATASET/sequences/NN/labels/.
bool isSemfuseExport(const fs::path& label_file, const core::LabelSpace& space) {
  const fs::path root = label_file.parent_path().parent_path().parent_path().parent_path();
  return fs::exists(root / (space.name() + ".yaml"));
}

void printLabels(const fs::path& path, const core::LabelSpace& space, std::ostream& out) {
  const auto labels = io::readKittiLabels(path);
  if (isSemfuseExport(path, space)) {
    std::map<std::uint16_t, std::size_t> hist;
    for (const auto& l : labels) ++hist[l.semantic];
    out << path.string() << ": " << space.name() << " labels in SemanticKITTI layout (id = class + 1)\n  points: "
        << labels.size() << "\n";
    for (const auto& [id, count] : hist) {
      out << "    " << std::setw(3) << id << " " << std::left << std::setw(14)
          << (id == 0 ? std::string("unlabelled") : space.nameOf(static_cast<core::ClassId>(id - 1))) << std::right
          << std::setw(9) << count << "\n";
    }
    return;
  }
  out << path.string() << ": SemanticKITTI labels\n  points: " << labels.size() << "\n";
  std::map<std::uint16_t, std::size_t> raw;
  std::map<std::pair<std::uint16_t, std::uint16_t>, bool> instances;
  for (const auto& l : labels) {
    ++raw[l.semantic];
    if (l.instance != 0) instances[{l.semantic, l.instance}] = true;
  }
  out << "  instances: " << instances.size() << "\n";
  const core::LabelMapping* map =
      space.hasMapping("semantickitti") ? &space.mapping("semantickitti") : nullptr;
  out << "  raw id  SemanticKITTI class      count  -> " << space.name() << "\n";
  std::map<std::string, std::size_t> mapped;
  for (const auto& [id, count] : raw) {
    const auto name = map ? map->externalName(id) : std::nullopt;
    const auto target = map ? map->tryMap(id) : std::nullopt;
    const std::string to = target ? space.nameOf(*target) : std::string("(not in table)");
    mapped[to] += count;
    out << "  " << std::setw(6) << id << "  " << std::left << std::setw(20)
        << name.value_or("(unknown id)") << std::right << std::setw(9) << count << "  -> " << to
        << "\n";
  }
  out << "  per " << space.name() << " class:";
  for (const auto& [name, count] : mapped) out << " " << name << " " << count << ";";
  out << "\n";
}

void printImage(const fs::path& path, std::ostream& out) {
  const cv::Mat img = io::readImage(path);
  const int depth = img.depth();
  const char* depth_name = depth == CV_8U ? "8-bit" : depth == CV_16U ? "16-bit" : depth == CV_32F ? "float" : "other";
  double lo, hi;
  cv::minMaxLoc(img.reshape(1), &lo, &hi);
  out << path.string() << ": image\n  size: " << img.cols << " x " << img.rows << " px, "
      << img.channels() << " channel(s), " << depth_name << "\n  values: [" << lo << ", " << hi
      << "]\n";
}

void printMatrix(const std::string& key, const std::vector<double>& v, std::ostream& out) {
  const std::size_t cols = v.size() == 12 ? 4 : v.size() == 9 ? 3 : v.size();
  out << "  " << key << " (" << v.size() << " values):\n";
  for (std::size_t i = 0; i < v.size(); i += cols) {
    out << "    ";
    for (std::size_t c = i; c < std::min(v.size(), i + cols); ++c) {
      out << std::setw(14) << std::setprecision(6) << v[c];
    }
    out << "\n";
  }
}

void printText(const fs::path& path, std::ostream& out) {
  std::istringstream in(io::readTextFile(path));
  std::string first;
  while (std::getline(in, first) && io::splitWhitespace(first).empty()) {
  }
  const auto tok = io::splitWhitespace(first);
  if (tok.empty()) throw core::FileError(path, "empty text file");
  if (tok[0].back() == ':') {
    const auto calib = io::KittiCalib::read(path);
    out << path.string() << ": KITTI calibration\n";
    for (const auto& key : calib.keys()) printMatrix(key, calib.values(key), out);
  } else if (std::isalpha(static_cast<unsigned char>(tok[0][0])) && tok.size() >= 15) {
    const auto objects = io::readKittiObjects(path);
    out << path.string() << ": KITTI object labels\n  objects: " << objects.size() << "\n";
    out << std::fixed << std::setprecision(1);
    for (const auto& o : objects) {
      out << "    " << std::left << std::setw(10) << o.type << std::right << " box [" << o.box.x_min
          << ", " << o.box.y_min << ", " << o.box.x_max << ", " << o.box.y_max << "] px";
      if (o.type != "DontCare") {
        out << ", " << o.dimensions_hwl.transpose() << " m (h w l) at z = " << o.location.z() << " m";
      }
      out << "\n";
    }
    out.unsetf(std::ios::floatfield);
  } else if (tok.size() == 12) {
    const auto poses = io::readKittiPoses(path);
    double length = 0;
    for (std::size_t i = 1; i < poses.size(); ++i) {
      length += (poses[i].translation() - poses[i - 1].translation()).norm();
    }
    out << path.string() << ": KITTI poses\n  poses: " << poses.size() << "\n  path length: "
        << length << " m\n";
  } else if (tok.size() == 1) {
    const auto times = io::readKittiTimes(path);
    out << path.string() << ": KITTI times\n  stamps: " << times.size() << "\n  span: ["
        << times.front() << ", " << times.back() << "] s\n";
  } else {
    throw core::FileError(path, "text file of an unknown kind (calib, label_2, poses, times)");
  }
}

fs::path findOusterMetadata(const fs::path& pcap, const InfoOptions& options) {
  if (options.ouster_metadata) return *options.ouster_metadata;
  fs::path same = pcap;
  same.replace_extension(".json");
  if (fs::exists(same)) return same;
  std::vector<fs::path> jsons;
  for (const auto& e : fs::directory_iterator(pcap.parent_path().empty() ? "." : pcap.parent_path())) {
    if (e.path().extension() == ".json") jsons.push_back(e.path());
  }
  if (jsons.size() == 1) return jsons[0];
  throw core::FileError(pcap, "needs the sensor's metadata JSON: pass --metadata FILE");
}

void printOusterMetadata(const fs::path& path, const io::OusterMetadata& m, std::ostream& out) {
  const auto [lo, hi] = std::minmax_element(m.beam_altitude_deg.begin(), m.beam_altitude_deg.end());
  out << path.string() << ": Ouster sensor metadata\n  product: " << m.prod_line
      << ", firmware " << m.firmware << "\n  mode: " << m.lidar_mode << ", profile "
      << m.udp_profile_lidar << ", " << m.columns_per_packet << " columns per packet, "
      << m.lidarPacketSize() << " bytes per packet\n  beams: " << m.pixels_per_column
      << ", elevation [" << *lo << ", " << *hi << "] deg\n  columns: " << m.columns_per_frame
      << " (window " << m.column_window_first << ".." << m.column_window_last << ")\n"
      << "  lidar origin to beam origin: " << m.lidar_origin_to_beam_origin_mm << " mm\n";
}

void printOusterPcap(const fs::path& path, const core::LabelSpace& space,
                     const InfoOptions& options, std::ostream& out) {
  const fs::path meta_path = findOusterMetadata(path, options);
  const auto meta = io::OusterMetadata::read(meta_path);
  io::OusterPcapStats stats;
  const auto scans = io::readOusterPcap(path, meta, &stats);
  out << path.string() << ": Ouster pcap (metadata " << meta_path.filename().string() << ")\n"
      << "  packets: " << stats.packets << " (" << stats.lidar_packets << " lidar, "
      << stats.other_packets << " other, " << stats.bad_size_packets << " bad size, "
      << stats.fragments << " fragments, " << stats.out_of_window << " columns outside the window)\n  frames: " << scans.size() << "\n";
  for (const auto& s : scans) {
    const std::size_t returns = s.validReturns();
    out << "  frame " << s.frame_id << ": " << s.columns_received << "/" << s.columns_expected
        << " columns, " << returns << " returns (" << std::setprecision(3)
        << 100.0 * returns / (static_cast<double>(s.width) * s.height) << " % of pixels)\n";
    printCloud(io::ousterToCloud(s, meta), space, out);
    if (meta.dualReturn()) {
      out << "  second return:\n";
      printCloud(io::ousterToCloud(s, meta, true), space, out);
    }
  }
}

void printJson(const fs::path& path, std::ostream& out) {
  const auto j = nlohmann::json::parse(io::readTextFile(path), nullptr, false);
  if (j.is_discarded()) throw core::FileError(path, "invalid JSON");
  if (j.is_object() && (j.contains("beam_altitude_angles") || j.contains("beam_intrinsics"))) {  // flat or nested (firmware 2.4+)
    printOusterMetadata(path, io::OusterMetadata::read(path), out);
    return;
  }
  out << path.string() << ": JSON with " << j.size() << " top-level entries\n";
}

void printSequence(const fs::path& dir, std::ostream& out) {
  const io::Sequence seq = io::Sequence::open(dir);
  const auto& m = seq.manifest();
  out << (dir / "sequence.yaml").string() << ": semfuse sequence '" << m.name << "' (format " << m.format_version
      << ", labels " << m.label_space << ")\n";
  for (const auto& [k, v] : m.source) out << "  source." << k << ": " << v << "\n";
  const auto& traj = seq.trajectory();
  double length = 0;
  for (std::size_t i = 1; i < traj.size(); ++i) {
    length += (traj.samples()[i].T_W_B.translation() - traj.samples()[i - 1].T_W_B.translation()).norm();
  }
  out << "  trajectory: " << traj.size() << " poses over [" << traj.startTime() << ", " << traj.endTime() << "] s, "
      << length << " m\n";
  for (const auto& l : m.lidars) {
    out << "  lidar " << l.name << ": " << l.model << ", " << l.width << "x" << l.height << ", " << l.rate_hz << " Hz, "
        << l.stamps_s.size() << " scans\n";
  }
  for (const auto& c : m.cameras) {
    out << "  camera " << c.name << ": " << io::cameraKindName(c.kind) << ", " << c.intrinsics.width << "x" << c.intrinsics.height << ", "
        << c.rate_hz << " Hz, " << c.stamps_s.size() << " frames\n";
  }
}

void printYaml(const fs::path& path, std::ostream& out) {
  const YAML::Node root = YAML::LoadFile(path.string());
  if (root["format_version"] && root["lidars"]) {
    printSequence(path.parent_path().empty() ? fs::path(".") : path.parent_path(), out);
    return;
  }
  if (root["classes"]) {
    const auto space = core::LabelSpace::fromYaml(path);
    out << path.string() << ": label space '" << space.name() << "', " << space.size()
        << " classes\n";
    for (std::size_t i = 0; i < space.size(); ++i) {
      const auto& c = space.info(static_cast<core::ClassId>(i));
      out << "  " << std::setw(2) << i << " " << std::left << std::setw(14) << c.name << std::right
          << (c.ground ? " ground" : "") << (c.dynamic ? " dynamic" : "") << "\n";
    }
    for (const auto& name : space.mappingNames()) {
      out << "  mapping " << name << ": " << space.mapping(name).entries().size() << " classes\n";
    }
    return;
  }
  out << path.string() << ": YAML with " << root.size() << " top-level entries\n";
}

/// A legacy torch.save state dict: its tensors, and the ESPNetv2 width it fits.
void printStateDict(const fs::path& path, std::ostream& out) {
  const io::StateDict sd = io::readLegacyTorchStateDict(path);
  std::size_t values = 0;
  std::map<std::string, std::size_t> dtypes;
  for (const auto& t : sd.tensors) {
    values += static_cast<std::size_t>(t.numel());
    ++dtypes[io::torchDTypeName(t.dtype)];
  }
  out << path.string() << ": legacy torch.save state dict, " << sd.tensors.size() << " tensors, " << values << " values (";
  for (auto it = dtypes.begin(); it != dtypes.end(); ++it) out << (it == dtypes.begin() ? "" : ", ") << it->second << " " << it->first;
  out << ")\n";
  if (const auto s = perception::espNetV2WidthOf(sd)) out << "  ESPNetv2 encoder of width s = " << *s << "\n";
}

/// A semantic map (either form): voxels, bounds, classes, format; load() checks the CRC.
void printMap(const fs::path& path, const core::LabelSpace& space, std::ostream& out) {
  const mapping::SemanticMap map = mapping::SemanticMap::load(path);
  const auto& cfg = map.config();
  char magic[8] = {};
  std::ifstream(path, std::ios::binary).read(magic, 8);
  const bool compact = std::string(magic, 8) == std::string("SEMFMAPc", 8);
  out << path.string() << ": semantic map, " << (compact ? "compact form (distribution only)" : "full state (resumable)") << ", "
      << map.size() << " voxels of " << cfg.voxel_size_m << " m, " << map.numClasses() << " classes, "
      << std::fixed << std::setprecision(1) << static_cast<double>(fs::file_size(path)) / std::max<std::size_t>(map.size(), 1)
      << " B a voxel, checksum ok\n";
  if (!compact) out << "  horizon " << cfg.horizon_scans << " scans (" << mapping::horizonModeName(cfg.horizon_mode) << ")\n";
  out << "  " << map.stats().scans << " scans integrated, " << map.stats().points_integrated << " points\n";
  if (map.size() == 0) return;
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  std::vector<std::size_t> hist(map.numClasses() + 1, 0);
  for (std::size_t i = 0; i < map.size(); ++i) {
    const mapping::Voxel v = map.voxel(i);
    const Eigen::Vector3d c = map.cellCenter(v.cell);
    lo = lo.cwiseMin(c), hi = hi.cwiseMax(c);
    ++hist[std::min<std::size_t>(v.label, map.numClasses())];
  }
  out << std::setprecision(2) << "  bounds [" << lo.x() << ", " << hi.x() << "] x [" << lo.y() << ", " << hi.y() << "] x [" << lo.z() << ", "
      << hi.z() << "] m\n  voxels by class:";
  for (std::size_t c = 0; c < map.numClasses(); ++c) {
    if (!hist[c]) continue;
    const std::string name = c < space.size() && map.numClasses() == space.size() ? space.info(static_cast<core::ClassId>(c)).name : std::to_string(c);
    out << " " << name << " " << hist[c];
  }
  out << "\n";
}

/// A bag's topics: message type, count, rate and time span (what a topic mapping needs).
void printBag(const fs::path& path, std::ostream& out) {
  const auto bag = io::openBagFile(path);
  const bool ros1 = !bag->channels().empty() && bag->channels().begin()->second.message_encoding == "ros1";
  const auto& msgs = bag->messages();
  out << path.string() << ": " << (ros1 ? "ROS 1 bag" : "MCAP bag") << ", " << msgs.size() << " messages on " << bag->channels().size() << " topics";
  if (!msgs.empty()) {
    const double span = 1e-9 * static_cast<double>(msgs.back().log_time_ns - msgs.front().log_time_ns);
    out << " over " << std::fixed << std::setprecision(2) << span << " s";
  }
  out << "\n";
  std::map<std::uint16_t, std::pair<std::size_t, std::pair<std::uint64_t, std::uint64_t>>> per;
  for (const auto& m : msgs) {
    auto& p = per[m.channel];
    if (p.first++ == 0) p.second.first = m.log_time_ns;
    p.second.second = m.log_time_ns;
  }
  for (const auto& [id, c] : bag->channels()) {
    const auto it = per.find(id);
    const std::size_t n = it == per.end() ? 0 : it->second.first;
    out << "  " << c.topic << ": " << bag->schemaOf(c).name << ", " << n << " messages";
    if (n > 1) {
      const double span = 1e-9 * static_cast<double>(it->second.second.second - it->second.second.first);
      out << ", " << std::fixed << std::setprecision(1) << (n - 1) / span << " Hz";
    }
    out << "\n";
  }
}

void printFile(const fs::path& path, const core::LabelSpace& space, const InfoOptions& options,
               std::ostream& out) {
  const std::string ext = lower(path.extension().string());
  if (ext == ".bin") {
    out << path.string() << ": KITTI velodyne scan\n";
    printCloud(io::readKittiBin(path), space, out);
  } else if (ext == ".label") {
    printLabels(path, space, out);
  } else if (ext == ".ply") {
    out << path.string() << ": PLY point cloud\n";
    printCloud(io::readPly(path), space, out);
  } else if (ext == ".pcd") {
    out << path.string() << ": PCD point cloud\n";
    printCloud(io::readPcd(path), space, out);
  } else if (ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".tif" || ext == ".tiff" ||
             ext == ".bmp") {
    printImage(path, out);
  } else if (ext == ".txt") {
    printText(path, out);
  } else if (ext == ".pcap") {
    printOusterPcap(path, space, options, out);
  } else if (ext == ".json") {
    printJson(path, out);
  } else if (ext == ".yaml" || ext == ".yml") {
    printYaml(path, out);
  } else if (ext == ".pth") {
    printStateDict(path, out);
  } else if (ext == ".sfmap") {
    printMap(path, space, out);
  } else if (ext == ".mcap" || ext == ".bag") {
    printBag(path, out);
  } else {
    throw core::FileError(path, "unknown file type '" + ext + "'");
  }
}

}  // namespace

void printInfo(const fs::path& path, const core::LabelSpace& space, const InfoOptions& options,
               std::ostream& out) {
  if (fs::is_directory(path) && fs::exists(path / "sequence.yaml")) {
    printSequence(path, out);
    return;
  }
  if (fs::is_directory(path)) {
    std::vector<fs::path> files;
    for (const auto& e : fs::recursive_directory_iterator(path)) {
      if (e.is_regular_file() && lower(e.path().extension().string()) != ".md") {
        files.push_back(e.path());
      }
    }
    std::sort(files.begin(), files.end());
    for (const auto& f : files) printFile(f, space, options, out);
    return;
  }
  if (!fs::exists(path)) throw core::FileError(path, "no such file or folder");
  printFile(path, space, options, out);
}

}  // namespace semfuse::workflows

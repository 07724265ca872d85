// `import semfuse`: the library from Python (pybind11). A thin layer: every function calls
// the C++ library; arrays are numpy views of the C++ data where the data outlive the call
// (a cloud's columns, a map's log-probabilities are copies only where C++ holds no such
// array). C++ errors arrive as Python exceptions with the same messages: core::FileError as
// semfuse.FileError (an OSError), std::invalid_argument as ValueError, std::out_of_range as
// IndexError, others as RuntimeError. This file: the label space, clouds, files, the map and
// evaluation; module_workflows.cpp: sequences, fusion, the pipeline and the viewer.
#include "module.hpp"

#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include "semfuse/core/error.hpp"
#include "semfuse/eval/confusion_matrix.hpp"
#include "semfuse/io/kitti.hpp"
#include "semfuse/io/ouster.hpp"
#include "semfuse/io/pcd.hpp"
#include "semfuse/io/ply.hpp"
#include "semfuse/mapping/map_export.hpp"

namespace semfuse::python {

namespace {

template <typename T>
std::vector<T> toVector(const py::array_t<T, py::array::c_style | py::array::forcecast>& a, std::size_t n, const char* what) {
  if (a.ndim() != 1 || static_cast<std::size_t>(a.shape(0)) != n)
    throw std::invalid_argument(std::string(what) + ": expected " + std::to_string(n) + " values, got shape " + shapeOf(a));
  return std::vector<T>(a.data(), a.data() + n);
}

core::PointCloud makeCloud(const py::array_t<float, py::array::c_style | py::array::forcecast>& positions, const py::object& intensity,
                           const py::object& time_offset, const py::object& ring, const py::object& labels,
                           const py::object& log_probs, double stamp) {
  if (positions.ndim() != 2 || positions.shape(1) != 3)
    throw std::invalid_argument("positions: expected an N x 3 array, got shape " + shapeOf(positions));
  const std::size_t n = static_cast<std::size_t>(positions.shape(0));
  core::PointCloud cloud;
  cloud.stamp_s = stamp;
  cloud.resize(n);
  std::memcpy(static_cast<void*>(cloud.positions.data()), positions.data(), n * 3 * sizeof(float));
  if (!intensity.is_none()) cloud.intensity = toVector<float>(intensity.cast<py::array_t<float, py::array::c_style | py::array::forcecast>>(), n, "intensity");
  if (!time_offset.is_none()) cloud.time_offset_s = toVector<float>(time_offset.cast<py::array_t<float, py::array::c_style | py::array::forcecast>>(), n, "time_offset");
  if (!ring.is_none()) cloud.ring = toVector<std::uint16_t>(ring.cast<py::array_t<std::uint16_t, py::array::c_style | py::array::forcecast>>(), n, "ring");
  if (!labels.is_none()) cloud.labels = toVector<core::ClassId>(labels.cast<py::array_t<core::ClassId, py::array::c_style | py::array::forcecast>>(), n, "labels");
  if (!log_probs.is_none()) {
    const auto lp = log_probs.cast<py::array_t<float, py::array::c_style | py::array::forcecast>>();
    if (lp.ndim() != 2 || static_cast<std::size_t>(lp.shape(0)) != n)
      throw std::invalid_argument("log_probs: expected an N x C array with N = " + std::to_string(n) + ", got shape " + shapeOf(lp));
    cloud.initLogProbs(static_cast<std::size_t>(lp.shape(1)));
    std::memcpy(cloud.logProbs(0), lp.data(), n * lp.shape(1) * sizeof(float));
  }
  cloud.validate();
  return cloud;
}

py::dict voxelDict(const mapping::SemanticMap& map, const mapping::Voxel& v) {
  py::dict d;
  d["index"] = v.index;
  d["cell"] = py::make_tuple(v.cell.x(), v.cell.y(), v.cell.z());
  d["center"] = matrixToNumpy(map.cellCenter(v.cell));
  d["mean"] = matrixToNumpy(v.mean.cast<double>().eval());
  d["count"] = v.count;
  d["label"] = v.label;
  d["confidence"] = v.confidence;
  d["entropy"] = v.entropy;
  return d;
}

/// Columns of the voxels (all of them, or the given ones).
py::dict voxelColumns(const mapping::SemanticMap& map, const std::vector<mapping::Voxel>& voxels) {
  const std::size_t n = voxels.size();
  py::array_t<double> centers({n, std::size_t{3}});
  py::array_t<float> means({n, std::size_t{3}});
  py::array_t<core::ClassId> labels(n);
  py::array_t<float> confidence(n), entropy(n);
  py::array_t<std::uint32_t> counts(n);
  py::array_t<std::uint64_t> index(n);
  auto c = centers.mutable_unchecked<2>();
  auto m = means.mutable_unchecked<2>();
  for (std::size_t i = 0; i < n; ++i) {
    const auto& v = voxels[i];
    const Eigen::Vector3d p = map.cellCenter(v.cell);
    for (int k = 0; k < 3; ++k) c(i, k) = p[k], m(i, k) = v.mean[k];
    labels.mutable_at(i) = v.label;
    confidence.mutable_at(i) = v.confidence;
    entropy.mutable_at(i) = v.entropy;
    counts.mutable_at(i) = v.count;
    index.mutable_at(i) = v.index;
  }
  py::dict d;
  d["index"] = index, d["centers"] = centers, d["means"] = means, d["labels"] = labels;
  d["confidence"] = confidence, d["entropy"] = entropy, d["counts"] = counts;
  return d;
}

std::vector<mapping::Voxel> allVoxels(const mapping::SemanticMap& map, mapping::Horizon h) {
  std::vector<mapping::Voxel> v;
  v.reserve(map.size());
  for (std::size_t i = 0; i < map.size(); ++i) v.push_back(map.voxel(i, h));
  return v;
}

mapping::Horizon horizonOf(const std::string& name) {
  if (name == "short") return mapping::Horizon::kShort;
  if (name == "infinite") return mapping::Horizon::kInfinite;
  throw std::invalid_argument("horizon '" + name + "': choose short or infinite");
}

}  // namespace

std::string shapeOf(const py::array& a) {
  std::string s = "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) s += (i ? ", " : "") + std::to_string(a.shape(i));
  return s + (a.ndim() == 1 ? ",)" : ")");
}

geometry::SE3 poseFromNumpy(const py::object& T, const char* what) {
  if (T.is_none()) return geometry::SE3();
  const auto a = T.cast<py::array_t<double, py::array::c_style | py::array::forcecast>>();
  if (a.ndim() != 2 || a.shape(0) != 4 || a.shape(1) != 4)
    throw std::invalid_argument(std::string(what) + ": expected a 4 x 4 matrix, got shape " + shapeOf(a));
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = a.at(r, c);
  return geometry::SE3::fromMatrix4(m);
}

void bindCore(py::module_& m) {
  py::register_exception<core::FileError>(m, "FileError", PyExc_OSError);
  m.attr("FileError").attr("__doc__") =
      "A file semfuse cannot read or write (missing, truncated, malformed, foreign); the message names the file and what is wrong.";

  py::class_<core::LabelSpace>(m, "LabelSpace", "Class names, colours, ground and dynamic flags, and the tables that map "
                                                "external label spaces (Cityscapes, COCO, SemanticKITTI) into it.")
      .def_static("semfuse15", &core::LabelSpace::semfuse15, "The built-in semfuse15 label space.")
      .def_static("from_yaml", [](const std::filesystem::path& p) { return core::LabelSpace::fromYaml(p); }, py::arg("path"),
                  "Loads a label space YAML (config/labels/*.yaml); errors name the file and the field.")
      .def_property_readonly("name", &core::LabelSpace::name, "The label space's name.")
      .def("__len__", &core::LabelSpace::size, "The number of classes C.")
      .def_property_readonly("names", [](const core::LabelSpace& s) {
        std::vector<std::string> names;
        for (const auto& c : s.classes()) names.push_back(c.name);
        return names;
      }, "Class names by id.")
      .def_property_readonly("colors", [](const core::LabelSpace& s) {
        py::array_t<std::uint8_t> a({s.size(), std::size_t{3}});
        for (std::size_t i = 0; i < s.size(); ++i)
          for (int k = 0; k < 3; ++k) a.mutable_at(i, k) = s.classes()[i].color[k];
        return a;
      }, "Class colours as a C x 3 uint8 array (RGB).")
      .def("id", &core::LabelSpace::id, py::arg("name"), "The id of a class name; IndexError listing the names for an unknown one.")
      .def("name_of", &core::LabelSpace::nameOf, py::arg("id"), "The name of a class id ('unknown' for 255).")
      .def("is_ground", &core::LabelSpace::isGround, py::arg("id"), "Whether the class lies on the ground plane.")
      .def("is_dynamic", &core::LabelSpace::isDynamic, py::arg("id"), "Whether the class can move.")
      .def_property_readonly("mapping_names", &core::LabelSpace::mappingNames, "The external label spaces it maps.")
      .def("map_external", [](const core::LabelSpace& s, const std::string& name, const py::array_t<std::uint32_t, py::array::c_style | py::array::forcecast>& ids) {
        const core::LabelMapping& table = s.mapping(name);
        py::array_t<core::ClassId> out(ids.size());
        for (py::ssize_t i = 0; i < ids.size(); ++i) out.mutable_at(i) = table.map(ids.data()[i]);
        return out;
      }, py::arg("table"), py::arg("ids"), "External class ids (e.g. SemanticKITTI's) mapped into this space (255: no counterpart); "
                                           "IndexError for an id the table does not have.")
      .def("__repr__", [](const core::LabelSpace& s) { return "<semfuse.LabelSpace " + s.name() + ", " + std::to_string(s.size()) + " classes>"; });

  py::class_<core::PointCloud>(m, "PointCloud",
                               "Points with per-point time offsets, intensity, ring, optional ground-truth labels and optional "
                               "C class log-probabilities. The array properties are numpy views of the cloud's own memory.")
      .def(py::init(&makeCloud), py::arg("positions"), py::arg("intensity") = py::none(), py::arg("time_offset") = py::none(),
           py::arg("ring") = py::none(), py::arg("labels") = py::none(), py::arg("log_probs") = py::none(), py::arg("stamp") = 0.0,
           "A cloud from an N x 3 float array and optional columns (copied); ValueError for wrong shapes or bad values.")
      .def_readwrite("stamp", &core::PointCloud::stamp_s, "The scan's stamp, seconds.")
      .def("__len__", &core::PointCloud::size, "The number of points.")
      .def_property_readonly("num_classes", &core::PointCloud::numClasses, "C of the log-probabilities (0: none).")
      .def_property_readonly("positions", [](py::object self) {
        auto& c = self.cast<core::PointCloud&>();
        return py::array_t<float>({c.size(), std::size_t{3}}, {sizeof(Eigen::Vector3f), sizeof(float)}, c.positions.data()->data(), self);
      }, "N x 3 float32 positions, a view (writes change the cloud).")
      .def_property_readonly("intensity", [](py::object self) { return vectorView(self.cast<core::PointCloud&>().intensity, self); },
                             "N float32 intensities (a view).")
      .def_property_readonly("time_offset", [](py::object self) { return vectorView(self.cast<core::PointCloud&>().time_offset_s, self); },
                             "N float32 time offsets from the stamp, seconds (a view).")
      .def_property_readonly("ring", [](py::object self) { return vectorView(self.cast<core::PointCloud&>().ring, self); },
                             "N uint16 rings (a view).")
      .def_property("labels", [](py::object self) { return vectorView(self.cast<core::PointCloud&>().labels, self); },
                    [](core::PointCloud& c, const py::array_t<core::ClassId, py::array::c_style | py::array::forcecast>& a) {
                      c.labels = toVector<core::ClassId>(a, c.size(), "labels");
                    }, "N uint8 ground-truth labels (a view; empty when the cloud has none; 255 = unknown). Assigning copies.")
      .def_property_readonly("log_probs", [](py::object self) {
        auto& c = self.cast<core::PointCloud&>();
        const std::size_t C = c.numClasses();
        return py::array_t<float>({c.size(), C}, {C * sizeof(float), sizeof(float)}, C ? c.logProbs(0) : nullptr, self);
      }, "N x C float32 class log-probabilities (a view; N x 0 when the cloud has none).")
      .def("argmax_labels", [](const core::PointCloud& c) { return vectorCopy(c.argmaxLabels()); }, "The argmax class of every point.")
      .def("__repr__", [](const core::PointCloud& c) {
        return "<semfuse.PointCloud " + std::to_string(c.size()) + " points, " + std::to_string(c.numClasses()) + " classes>";
      });

  m.def("read_kitti_bin", [](const std::filesystem::path& p) { return io::readKittiBin(p); }, py::arg("path"),
        "A KITTI / SemanticKITTI velodyne .bin (x, y, z, remission as float32).");
  m.def("read_kitti_labels", [](const std::filesystem::path& p, std::size_t n) {
    const auto labels = io::readKittiLabels(p, n);
    py::array_t<std::uint16_t> semantic(labels.size()), instance(labels.size());
    for (std::size_t i = 0; i < labels.size(); ++i) semantic.mutable_at(i) = labels[i].semantic, instance.mutable_at(i) = labels[i].instance;
    return py::make_tuple(semantic, instance);
  }, py::arg("path"), py::arg("points"), "A SemanticKITTI .label file of `points` points: (semantic ids, instance ids) as uint16 "
                                         "arrays; map the semantic ids with LabelSpace.map_external('semantickitti', ids).");
  m.def("read_ply", [](const std::filesystem::path& p) { return io::readPly(p); }, py::arg("path"),
        "A PLY cloud (ascii or binary little endian, from any tool); labels and prob_K columns when present.");
  m.def("write_ply", [](const std::filesystem::path& p, const core::PointCloud& c, const core::LabelSpace* space, bool probabilities) {
    io::writePly(p, c, space, {probabilities, space != nullptr});
  }, py::arg("path"), py::arg("cloud"), py::arg("space") = nullptr, py::arg("probabilities") = false,
        "Writes a binary PLY (atomically): positions, intensity, t, ring, label, class colours (with a label space), probabilities.");
  m.def("read_pcd", [](const std::filesystem::path& p) { return io::readPcd(p); }, py::arg("path"), "A PCD cloud (PCL).");
  m.def("read_ouster_pcap", [](const std::filesystem::path& pcap, const std::filesystem::path& metadata, bool complete_only) {
    const io::OusterMetadata meta = io::OusterMetadata::read(metadata);
    std::vector<core::PointCloud> clouds;
    for (const auto& scan : io::readOusterPcap(pcap, meta))
      if (scan.complete() || !complete_only) clouds.push_back(io::ousterToCloud(scan, meta));
    return clouds;
  }, py::arg("pcap"), py::arg("metadata"), py::arg("complete_only") = false, py::call_guard<py::gil_scoped_release>(),
        "The frames of an Ouster packet capture as clouds in the sensor frame (metadata: the sensor's JSON), as `semfuse "
        "info` lists them: partial frames too (a capture may start or end mid-frame), unless complete_only.");

  py::class_<mapping::SemanticMap>(m, "SemanticMap",
                                   "The allocentric semantic voxel map (paper Sec. 3.4): per voxel C class log-probabilities fused "
                                   "by the log-space Bayes rule (Eq. 8, 13-17) over a horizon of the last n scans.")
      .def(py::init([](double voxel_size, std::size_t horizon, const std::string& horizon_mode, std::size_t classes, double crop_radius) {
             mapping::SemanticMapConfig cfg;
             cfg.voxel_size_m = voxel_size;
             cfg.horizon_scans = horizon;
             cfg.horizon_mode = mapping::parseHorizonMode(horizon_mode);
             cfg.crop_radius_m = crop_radius;
             cfg.validate();
             return mapping::SemanticMap(cfg, classes);
           }),
           py::arg("voxel_size") = 0.25, py::arg("horizon") = mapping::SemanticMapConfig{}.horizon_scans, py::arg("horizon_mode") = "drop",
           py::arg("classes") = 15, py::arg("crop_radius") = mapping::SemanticMapConfig{}.crop_radius_m,
           "An empty map of `classes` classes: voxel size in metres, the horizon n in scans (0: infinite), horizon_mode "
           "'drop' or 'fold', crop_radius in metres (0: none); ValueError naming a bad setting.")
      .def_static("load", [](const std::filesystem::path& p) { return mapping::SemanticMap::load(p); }, py::arg("path"),
                  "Loads a saved map (either form); FileError for a corrupt, truncated or foreign file.")
      .def("integrate", [](mapping::SemanticMap& map, const core::PointCloud& cloud, const py::object& T_W_S) {
             const geometry::SE3 T = poseFromNumpy(T_W_S, "T_W_S");
             py::gil_scoped_release release;
             map.integrate(cloud, T);
           }, py::arg("cloud"), py::arg("T_W_S") = py::none(),
           "Integrates a cloud with log-probabilities: points in frame S with the sensor pose T_W_S (4 x 4; default the "
           "identity, for points already in W). Non-finite points are skipped and counted.")
      .def("__len__", &mapping::SemanticMap::size, "The number of voxels.")
      .def_property_readonly("num_classes", &mapping::SemanticMap::numClasses, "C.")
      .def_property_readonly("voxel_size", [](const mapping::SemanticMap& map) { return map.config().voxel_size_m; }, "Metres.")
      .def_property_readonly("stats", [](const mapping::SemanticMap& map) {
        const auto& s = map.stats();
        py::dict d;
        d["scans"] = s.scans, d["points_integrated"] = s.points_integrated, d["points_non_finite"] = s.points_non_finite;
        d["points_out_of_range"] = s.points_out_of_range, d["voxel_updates"] = s.voxel_updates;
        d["voxels_cropped"] = s.voxels_cropped, d["voxels_evicted"] = s.voxels_evicted;
        return d;
      }, "What integration did: scans, points integrated and skipped (non-finite, out of range), voxel updates, crops and evictions.")
      .def("at", [](const mapping::SemanticMap& map, const std::array<double, 3>& p, const std::string& horizon) -> py::object {
             const auto v = map.at(Eigen::Vector3d(p[0], p[1], p[2]), horizonOf(horizon));
             return v ? py::object(voxelDict(map, *v)) : py::object(py::none());
           }, py::arg("point"), py::arg("horizon") = "short",
           "The voxel containing a point in W as a dict (cell, center, mean, count, label, confidence, entropy), or None.")
      .def("voxels", [](const mapping::SemanticMap& map, const std::string& horizon) { return voxelColumns(map, allVoxels(map, horizonOf(horizon))); },
           py::arg("horizon") = "short", "Every voxel as columns: index, centers, means, labels, confidence, entropy, counts (numpy).")
      .def("in_box", [](const mapping::SemanticMap& map, const std::array<double, 3>& lo, const std::array<double, 3>& hi, const std::string& horizon) {
             return voxelColumns(map, map.inBox({lo[0], lo[1], lo[2]}, {hi[0], hi[1], hi[2]}, horizonOf(horizon)));
           }, py::arg("min"), py::arg("max"), py::arg("horizon") = "short", "The voxels whose centre lies in the box, as columns.")
      .def("along_ray", [](const mapping::SemanticMap& map, const std::array<double, 3>& a, const std::array<double, 3>& b, const std::string& horizon) {
             return voxelColumns(map, map.alongRay({a[0], a[1], a[2]}, {b[0], b[1], b[2]}, horizonOf(horizon)));
           }, py::arg("start"), py::arg("end"), py::arg("horizon") = "short", "The voxels a segment passes through, in order, as columns.")
      .def("log_probs", [](const mapping::SemanticMap& map, const std::string& horizon) {
             const std::size_t C = map.numClasses();
             py::array_t<float> out({map.size(), C});
             const mapping::Horizon h = horizonOf(horizon);
             for (std::size_t i = 0; i < map.size(); ++i) map.logProbs(i, out.mutable_data(i, 0), h);
             return out;
           }, py::arg("horizon") = "short", "The normalised class log-probabilities of every voxel, N x C (a copy).")
      .def("save", [](const mapping::SemanticMap& map, const std::filesystem::path& p) { map.save(p); }, py::arg("path"),
           "Saves the whole state (resumable), atomically, with a CRC-32.")
      .def("save_compact", [](const mapping::SemanticMap& map, const std::filesystem::path& p, const std::string& horizon) {
             map.saveCompact(p, horizonOf(horizon));
           }, py::arg("path"), py::arg("horizon") = "short", "Saves the compact form (40 B a voxel at C = 15): cells, counts, distributions.")
      .def("export_ply", [](const mapping::SemanticMap& map, const std::filesystem::path& p, const core::LabelSpace& space, bool probabilities) {
             mapping::writeMapPly(p, map, space, {mapping::Horizon::kShort, probabilities});
           }, py::arg("path"), py::arg("space"), py::arg("probabilities") = false,
           "PLY of the voxel means with label, colour, confidence, entropy, count (and probabilities).")
      .def("export_kitti", [](const mapping::SemanticMap& map, const std::filesystem::path& bin, const std::filesystem::path& label) {
             mapping::writeMapKitti(bin, label, map);
           }, py::arg("bin"), py::arg("label"), "SemanticKITTI layout: .bin of the voxel means, .label of class id + 1.")
      .def("identical", &mapping::SemanticMap::identical, py::arg("other"), "True when both maps hold bit-identical voxels.")
      .def("__repr__", [](const mapping::SemanticMap& map) {
        return "<semfuse.SemanticMap " + std::to_string(map.size()) + " voxels of " + std::to_string(map.config().voxel_size_m) + " m>";
      });

  py::class_<eval::ConfusionMatrix>(m, "ConfusionMatrix", "A C x C confusion matrix and the IoU measures of the paper (Sec. 4.2).")
      .def(py::init<std::size_t>(), py::arg("classes"))
      .def("add", [](eval::ConfusionMatrix& cm, const py::array_t<core::ClassId, py::array::c_style | py::array::forcecast>& gt,
                     const py::array_t<core::ClassId, py::array::c_style | py::array::forcecast>& pred) {
             if (gt.size() != pred.size())
               throw std::invalid_argument("add: " + std::to_string(gt.size()) + " ground-truth labels, " + std::to_string(pred.size()) + " predictions");
             for (py::ssize_t i = 0; i < gt.size(); ++i) cm.add(gt.data()[i], pred.data()[i]);
           }, py::arg("ground_truth"), py::arg("prediction"),
           "Counts pairs of labels (uint8 arrays of one length); ground truth 255 is ignored, a prediction of 255 is a miss.")
      .def("iou", [](const eval::ConfusionMatrix& cm) {
             py::array_t<double> out(cm.numClasses());
             for (std::size_t c = 0; c < cm.numClasses(); ++c) out.mutable_at(c) = cm.iou(c).value_or(std::nan(""));
             return out;
           }, "IoU of every class, NaN for a class absent from the ground truth.")
      .def("mean_iou", &eval::ConfusionMatrix::meanIou, "Mean IoU over the classes present in the ground truth.")
      .def("accuracy", &eval::ConfusionMatrix::accuracy, "Share of the counted samples predicted right.")
      .def("total", &eval::ConfusionMatrix::total, "Samples counted.")
      .def("matrix", [](const eval::ConfusionMatrix& cm) {
             const std::size_t C = cm.numClasses();
             py::array_t<std::uint64_t> out({C, C});
             for (std::size_t g = 0; g < C; ++g)
               for (std::size_t p = 0; p < C; ++p) out.mutable_at(g, p) = cm.at(g, p);
             return out;
           }, "The counts, rows ground truth, columns prediction.");
}

}  // namespace semfuse::python

PYBIND11_MODULE(semfuse, m) {
  m.doc() = "semfuse: real-time multi-modal semantic perception (LiDAR, RGB-D and thermal cameras), semantic maps and label "
            "propagation. docs/python.md";
  semfuse::python::bindCore(m);
  semfuse::python::bindWorkflows(m);
}

// `import semfuse`, the second part: sequences (folders and bags), one scan's fusion with the
// camera images, the online pipeline, the sequence evaluation and the viewer (module.cpp
// has the first).
#include <chrono>
#include <memory>

#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include "module.hpp"
#include "semfuse/geometry/pose_cache.hpp"
#include "semfuse/io/file_util.hpp"
#include "semfuse/pipeline/scan_fusion.hpp"
#include "semfuse/workflows/evaluate_sequence.hpp"
#include "semfuse/workflows/lidar_network.hpp"
#include "semfuse/workflows/run_and_evaluate.hpp"
#include "semfuse/workflows/view.hpp"

namespace semfuse::python {

namespace {

/// Python's progress(done, total, phase) and say(line) callables as a Feedback. The
/// callables are borrowed (the caller's arguments outlive the call), so that copying the
/// Feedback inside C++ never touches reference counts without the GIL; an exception in a
/// callable stops the work as a C++ error with its message.
workflows::Feedback feedbackOf(const py::object& progress, const py::object& say) {
  workflows::Feedback f;
  if (!progress.is_none()) {
    PyObject* p = progress.ptr();
    f.progress = [p](std::size_t done, std::size_t total, const char* phase) {
      py::gil_scoped_acquire gil;
      try {
        py::handle callable(p);
        callable(done, total, std::string(phase));
      } catch (py::error_already_set& e) {
        throw std::runtime_error(std::string("progress callback: ") + e.what());
      }
    };
  }
  if (!say.is_none()) {
    PyObject* s = say.ptr();
    f.say = [s](const std::string& line) {
      py::gil_scoped_acquire gil;
      try {
        py::handle callable(s);
        callable(line);
      } catch (py::error_already_set& e) {
        throw std::runtime_error(std::string("say callback: ") + e.what());
      }
    };
  }
  return f;
}

py::object jsonFile(const std::filesystem::path& path) {
  return py::module_::import("json").attr("loads")(io::readTextFile(path));
}

py::array_t<double> pose44(const geometry::SE3& T) { return matrixToNumpy(T.matrix()); }

/// An image as numpy without a copy: the array keeps the cv::Mat (and so its buffer) alive.
py::array imageToNumpy(cv::Mat image) {
  if (image.empty()) return py::array_t<std::uint8_t>(std::vector<py::ssize_t>{0, 0});
  if (!image.isContinuous()) image = image.clone();
  const int depth = image.depth();
  const py::dtype dtype = depth == CV_8U ? py::dtype::of<std::uint8_t>() : depth == CV_16U ? py::dtype::of<std::uint16_t>()
                        : depth == CV_32F ? py::dtype::of<float>() : depth == CV_64F ? py::dtype::of<double>()
                        : throw std::invalid_argument("image of OpenCV depth " + std::to_string(depth) + " has no numpy form here");
  auto* owned = new cv::Mat(image);
  py::capsule free_it(owned, [](void* m) { delete static_cast<cv::Mat*>(m); });
  std::vector<py::ssize_t> shape{owned->rows, owned->cols}, strides{static_cast<py::ssize_t>(owned->step[0]), static_cast<py::ssize_t>(owned->elemSize())};
  if (owned->channels() > 1) {
    shape.push_back(owned->channels());
    strides.push_back(static_cast<py::ssize_t>(owned->elemSize1()));
  }
  return py::array(dtype, shape, strides, owned->data, free_it);
}

const io::LidarStream& lidarOf(const io::Sequence& seq, const std::string& name) { return pipeline::ScanFusion::pickLidar(seq, name); }

/// A scan's perception and fusion: the simulator's perception models (default) or the LiDAR
/// network, and pipeline::ScanFusion over them.
class ScanFusionHandle {
 public:
  ScanFusionHandle(const io::Sequence& seq, const core::LabelSpace& space, const std::string& model, const std::string& norm,
                   const std::string& lidar)
      : seq_(seq), space_(space), perception_(seq, space_, {model, norm, "z,intensity"}, {}, lidar),
        fusion_(seq, space_, perception_.get(), lidar) {}
  const pipeline::ScanFusion& get() const { return fusion_; }
  const io::Sequence& sequence() const { return seq_; }

 private:
  const io::Sequence& seq_;
  core::LabelSpace space_;
  workflows::OfflinePerception perception_;
  pipeline::ScanFusion fusion_;
};

core::PointCloud deskewed(const ScanFusionHandle& f, const core::PointCloud& cloud) {
  core::PointCloud world = cloud;
  geometry::deskewToWorld(world, f.sequence().trajectory(), f.get().lidar().T_B_S);
  return world;
}

/// One scan loaded, fused, de-skewed into W and integrated: the work of bench_python.py's
/// Python loop, in C++, returning its seconds.
double fuseAndIntegrateSeconds(const ScanFusionHandle& f, mapping::SemanticMap& map, std::size_t scan) {
  const auto start = std::chrono::steady_clock::now();
  const pipeline::ScanInputs in = f.get().load(scan);
  const pipeline::FusedScan fused = f.get().fuse(in, fusion::CloudFusionConfig{});
  map.integrate(deskewed(f, fused.cloud), geometry::SE3());
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace

void bindWorkflows(py::module_& m) {
  py::class_<io::Sequence, std::shared_ptr<io::Sequence>>(
      m, "Sequence", "A recorded sequence: a semfuse sequence folder (semfuse simulate, export) or a ROS bag through its topic mapping.")
      .def_static("open", [](const std::filesystem::path& dir) { return std::make_shared<io::Sequence>(io::Sequence::open(dir)); },
                  py::arg("path"), "Opens a sequence folder; FileError naming the file and the field at fault.")
      .def_static("open_bag", [](const std::string& bag, const std::string& topics) {
             workflows::RunOptions o;
             o.bag = bag, o.topics = topics;
             return std::make_shared<io::Sequence>(workflows::openRunInput(o));
           }, py::arg("bag"), py::arg("topics") = "",
           "Opens a ROS 2 bag (MCAP) or a ROS 1 bag with its topic mapping YAML (default: <bag stem>.topics.yaml beside it).")
      .def_property_readonly("name", [](const io::Sequence& s) { return s.manifest().name; }, "The sequence's name.")
      .def_property_readonly("path", &io::Sequence::dir, "Where it was read from.")
      .def_property_readonly("label_space", [](const io::Sequence& s) { return s.manifest().label_space; }, "The name of its label space.")
      .def_property_readonly("lidars", [](const io::Sequence& s) {
        py::list out;
        for (const auto& l : s.manifest().lidars) {
          py::dict d;
          d["name"] = l.name, d["model"] = l.model, d["width"] = l.width, d["height"] = l.height, d["rate_hz"] = l.rate_hz;
          d["scans"] = l.stamps_s.size(), d["T_B_S"] = pose44(l.T_B_S);
          out.append(d);
        }
        return out;
      }, "Its LiDARs: name, model, width, height, rate_hz, scans, T_B_S (4 x 4).")
      .def_property_readonly("cameras", [](const io::Sequence& s) {
        py::list out;
        for (const auto& c : s.manifest().cameras) {
          py::dict d;
          d["name"] = c.name, d["kind"] = io::cameraKindName(c.kind), d["width"] = c.intrinsics.width, d["height"] = c.intrinsics.height;
          d["fx"] = c.intrinsics.fx, d["fy"] = c.intrinsics.fy, d["cx"] = c.intrinsics.cx, d["cy"] = c.intrinsics.cy;
          d["rate_hz"] = c.rate_hz, d["frames"] = c.stamps_s.size(), d["T_B_C"] = pose44(c.T_B_S);
          d["has_ground_truth"] = c.has_ground_truth;
          out.append(d);
        }
        return out;
      }, "Its cameras: name, kind (rgbd, thermal), image size, intrinsics, rate_hz, frames, T_B_C (4 x 4), has_ground_truth.")
      .def("scan_stamps", [](const io::Sequence& s, const std::string& lidar) { return lidarOf(s, lidar).stamps_s; },
           py::arg("lidar") = "", "The scans' stamps of a LiDAR (default: the first).")
      .def("scan", [](const io::Sequence& s, std::size_t index, const std::string& lidar) {
             const io::LidarStream& l = lidarOf(s, lidar);
             if (index >= l.stamps_s.size())
               throw std::out_of_range("scan " + std::to_string(index) + ": " + l.name + " has " + std::to_string(l.stamps_s.size()) + " scans");
             return io::rangeScanToCloud(s.readScan(l, index), l);
           }, py::arg("index"), py::arg("lidar") = "", py::call_guard<py::gil_scoped_release>(),
           "Scan `index` as a cloud in the sensor frame, with per-point times and the ground-truth labels where it has them.")
      .def("image", [](const io::Sequence& s, const std::string& camera, const std::string& what, std::size_t index) {
             const io::CameraStream& c = s.manifest().camera(camera);
             if (index >= c.stamps_s.size())
               throw std::out_of_range("frame " + std::to_string(index) + ": camera " + camera + " has " + std::to_string(c.stamps_s.size()) + " frames");
             return imageToNumpy(s.readCameraImage(c, what, index));
           }, py::arg("camera"), py::arg("what"), py::arg("index"),
           "An image of a camera frame ('rgb' as BGR, 'depth', 'thermal', 'label', 'instance') as a numpy array, without a copy.")
      .def("pose_at", [](const io::Sequence& s, double t) { return pose44(s.trajectory().poseAt(t)); }, py::arg("t"),
           "The body's pose T_W_B at time t (4 x 4), interpolated; ValueError outside the trajectory.")
      .def("trajectory", [](const io::Sequence& s) {
             const auto& samples = s.trajectory().samples();
             py::array_t<double> stamps(samples.size()), poses({samples.size(), std::size_t{4}, std::size_t{4}});
             for (std::size_t i = 0; i < samples.size(); ++i) {
               stamps.mutable_at(i) = samples[i].stamp_s;
               const Eigen::Matrix4d T = samples[i].T_W_B.matrix();
               for (int r = 0; r < 4; ++r)
                 for (int c = 0; c < 4; ++c) poses.mutable_at(i, r, c) = T(r, c);
             }
             return py::make_tuple(stamps, poses);
           }, "(stamps, poses): the trajectory's samples, poses N x 4 x 4 (T_W_B).")
      .def_property_readonly("has_ground_truth_voxels", &io::Sequence::hasGroundTruthVoxels, "Whether it has a ground-truth voxel map.")
      .def("__repr__", [](const io::Sequence& s) { return "<semfuse.Sequence " + s.manifest().name + ">"; });

  py::class_<pipeline::ScanInputs>(m, "ScanInputs", "One scan's inputs to fusion: its cloud (sensor frame, LiDAR log-probabilities) and camera frames.")
      .def_readonly("scan", &pipeline::ScanInputs::scan, "The scan's index.")
      .def_readonly("cloud", &pipeline::ScanInputs::cloud, "The cloud in the sensor frame with the LiDAR distribution.")
      .def_property_readonly("cameras", [](const pipeline::ScanInputs& in) {
        std::vector<std::pair<std::size_t, std::size_t>> frames;
        for (const auto& f : in.frames) frames.emplace_back(f.camera, f.index);
        return frames;
      }, "The camera frames it fuses, as (camera index, frame index).");

  py::class_<pipeline::FusedScan>(m, "FusedScan", "A scan after point-cloud fusion (Eq. 1-5).")
      .def_readonly("cloud", &pipeline::FusedScan::cloud, "The cloud (sensor frame) with the fused log-probabilities.")
      .def_property_readonly("in_camera", [](const pipeline::FusedScan& f) {
        py::array_t<bool> a(f.in_camera.size());
        for (std::size_t i = 0; i < f.in_camera.size(); ++i) a.mutable_at(i) = f.in_camera[i];
        return a;
      }, "Per point: seen by at least one camera.")
      .def_property_readonly("stats", [](const pipeline::FusedScan& f) {
        py::dict d;
        d["points"] = f.stats.points, d["in_any_camera"] = f.stats.in_any_camera, d["detection_updates"] = f.stats.detection_updates;
        d["detection_resets"] = f.stats.detection_resets, d["outside_trajectory"] = f.stats.outside_trajectory;
        d["non_finite"] = f.stats.non_finite, d["unknown_class_detections"] = f.stats.unknown_class_detections;
        return d;
      }, "Counts of what fusion did and skipped.");

  py::class_<ScanFusionHandle>(m, "ScanFusion",
                               "The perception and fusion of a sequence's scans: the simulator's perception models or the "
                               "LiDAR network (lidar_model), and the camera frames nearest each scan.")
      .def(py::init<const io::Sequence&, const core::LabelSpace&, const std::string&, const std::string&, const std::string&>(),
           py::arg("sequence"), py::arg("space"), py::arg("lidar_model") = "", py::arg("lidar_norm") = "", py::arg("lidar") = "",
           py::keep_alive<1, 2>(), "lidar_model: a SalsaNext checkpoint or TorchScript file (empty: the simulator's LiDAR model).")
      .def_property_readonly("num_scans", [](const ScanFusionHandle& f) { return f.get().numScans(); }, "Scans of its LiDAR.")
      .def("load", [](const ScanFusionHandle& f, std::size_t scan) {
             if (scan >= f.get().numScans())
               throw std::out_of_range("scan " + std::to_string(scan) + ": the sequence has " + std::to_string(f.get().numScans()) + " scans");
             return f.get().load(scan);
           }, py::arg("scan"), py::call_guard<py::gil_scoped_release>(),
           "Loads scan `scan` with its LiDAR perception and, for every camera, the frame nearest the sweep's middle with its perception.")
      .def("fuse", [](const ScanFusionHandle& f, const pipeline::ScanInputs& in, const std::string& mode) {
             fusion::CloudFusionConfig cfg;
             cfg.mode = fusion::parseFusionMode(mode);
             py::gil_scoped_release release;
             return f.get().fuse(in, cfg);
           }, py::arg("inputs"), py::arg("mode") = "fused", "Fuses a copy of the inputs' cloud: mode 'fused', 'camera-only' or 'lidar-only'.")
      .def("deskew", &deskewed, py::arg("cloud"), py::call_guard<py::gil_scoped_release>(),
           "A copy of a scan's cloud with every point moved into W at its own stamp (NaN where the trajectory does not cover it).");

  m.def("run", [](const std::string& sequence, const std::string& out, const std::string& bag, const std::string& topics,
                  const std::string& config, const std::string& playback, double duration, const std::string& lidar_model,
                  std::size_t clouds_every, std::size_t images_every, const std::string& labels, const py::object& progress,
                  const py::object& say) {
    workflows::RunOptions o;
    o.sequence = sequence, o.out = out, o.bag = bag, o.topics = topics, o.config = config;
    if (!playback.empty()) o.playback = pipeline::parsePlayback(playback);
    o.duration_s = duration, o.clouds_every = clouds_every, o.images_every = images_every;
    o.lidar.model = lidar_model;
    if (sequence.empty() == bag.empty()) throw std::invalid_argument("run: give either sequence or bag");
    const core::LabelSpace space = labels.empty() ? core::LabelSpace::semfuse15() : core::LabelSpace::fromYaml(labels);
    const workflows::Feedback feedback = feedbackOf(progress, say);
    {
      py::gil_scoped_release release;
      workflows::runAndEvaluate(o, space, feedback);
    }
    return jsonFile(std::filesystem::path(out) / "metrics.json");
  }, py::arg("sequence") = "", py::arg("out") = "", py::arg("bag") = "", py::arg("topics") = "", py::arg("config") = "",
        py::arg("playback") = "fast", py::arg("duration") = -1.0, py::arg("lidar_model") = "", py::arg("clouds_every") = 10,
        py::arg("images_every") = 10, py::arg("labels") = "", py::arg("progress") = py::none(), py::arg("say") = py::none(),
        "Runs the online pipeline over a sequence folder (or a bag with its topic mapping) as `semfuse run` does and "
        "writes OUT (report, map, clouds, metrics.json); returns metrics.json as a dict. playback: 'fast' or 'realtime'; "
        "progress(done, total, phase) and say(line) are called as it goes.");

  m.def("evaluate_sequence", [](const std::string& sequence, const std::string& out, std::size_t first, std::size_t last, std::size_t step,
                                double voxel, std::size_t horizon, const std::string& lidar_model, const py::object& progress) {
    workflows::SequenceEvalOptions o;
    o.sequence = sequence, o.out = out, o.first = first, o.last = last, o.step = step, o.voxel_m = voxel, o.horizon = horizon;
    o.lidar.model = lidar_model;
    const workflows::Feedback feedback = feedbackOf(progress, py::none());
    {
      py::gil_scoped_release release;
      workflows::evaluateSequence(o, core::LabelSpace::semfuse15(), feedback);
    }
    return jsonFile(std::filesystem::path(out) / "metrics.json");
  }, py::arg("sequence"), py::arg("out"), py::arg("first") = 0, py::arg("last") = 0, py::arg("step") = 1, py::arg("voxel") = 0.25,
        py::arg("horizon") = 0, py::arg("lidar_model") = "", py::arg("progress") = py::none(),
        "LiDAR-only, camera-only and fused segmentation and the maps of scans [first, last) against the ground truth "
        "(`semfuse eval`): point-wise, point-vs-map and voxel-wise IoU; returns metrics.json as a dict.");

  m.def("write_view", [](const std::filesystem::path& path, const std::filesystem::path& out, const std::string& title) {
    workflows::ViewOptions o;
    o.title = title;
    return workflows::writeView(path, out, core::LabelSpace::semfuse15(), o);
  }, py::arg("path"), py::arg("out"), py::arg("title") = "", py::call_guard<py::gil_scoped_release>(),
        "Writes the 3D viewer (OUT/index.html) of a map (.sfmap), a PLY cloud, a run folder or a KITTI frame's output; "
        "returns the files written.");

  auto bench = m.def_submodule("_bench", "Helpers of bench/bench_python.py.");
  bench.def("fuse_and_integrate_seconds", &fuseAndIntegrateSeconds, py::arg("fusion"), py::arg("map"), py::arg("scan"),
            py::call_guard<py::gil_scoped_release>(),
            "Loads, fuses, de-skews and integrates one scan in C++ (the calls a Python loop makes); returns the seconds.");
}

}  // namespace semfuse::python

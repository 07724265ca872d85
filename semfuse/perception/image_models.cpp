// Image networks through OpenCV DNN; the TorchScript backend is in lidar_segmenter.cpp, the
// one translation unit of perception that compiles LibTorch.
#include "semfuse/perception/image_models.hpp"

#include <algorithm>
#include <chrono>
#include <mutex>
#include <cmath>
#include <opencv2/dnn.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "semfuse/core/error.hpp"
#include "semfuse/io/yaml_reader.hpp"
#include "semfuse/perception/espnetv2.hpp"
#include "semfuse/perception/nhwc_kernels.hpp"

namespace semfuse::perception {
namespace {

namespace fs = std::filesystem;

double msSince(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t).count();
}

class OpenCvBackend : public InferenceBackend {
 public:
  explicit OpenCvBackend(const ImageModelConfig& c) : format_(c.format), file_(c.model) {
    if (!fs::is_regular_file(c.model)) throw core::FileError(c.model, "no such model file");
    if (c.format == ModelFormat::kDarknet && !fs::is_regular_file(c.weights)) {
      throw core::FileError(c.weights, "no such Darknet weights file");
    }
    try {
      switch (c.format) {
        case ModelFormat::kTorch7: net_ = cv::dnn::readNetFromTorch(c.model.string(), true, true); break;
        case ModelFormat::kOnnx: net_ = cv::dnn::readNetFromONNX(c.model.string()); break;
        case ModelFormat::kDarknet: net_ = cv::dnn::readNetFromDarknet(c.model.string(), c.weights.string()); break;
        case ModelFormat::kTorchScript:
        case ModelFormat::kEspNetV2: throw std::logic_error("OpenCvBackend: TorchScript and ESPNetv2 run on LibTorch");
      }
    } catch (const cv::Exception& e) {
      throw core::FileError(c.model, std::string("not a readable ") + modelFormatName(c.format) + " model: " + e.msg);
    }
    if (net_.empty()) throw core::FileError(c.model, std::string("OpenCV DNN read no layers from this ") + modelFormatName(c.format) + " model");
    net_.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
    net_.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
    outputs_ = net_.getUnconnectedOutLayersNames();
  }

  std::vector<cv::Mat> forward(const cv::Mat& blob) override {
    // One inference at a time: a cv::dnn::Net keeps its blobs between calls, and the
    // pipeline's camera threads share one network.
    std::lock_guard<std::mutex> lock(mutex_);
    net_.setInput(blob);
    std::vector<cv::Mat> outs;
    try {
      net_.forward(outs, outputs_);
    } catch (const cv::Exception& e) {
      throw std::invalid_argument(file_.string() + ": inference failed (an input size the model does not take?): " + e.msg);
    }
    for (auto& m : outs) m = m.clone();  // the Net reuses its output buffers on the next call
    return outs;
  }

  std::string describe() const override { return std::string("OpenCV DNN (") + modelFormatName(format_) + ") " + file_.string(); }

 private:
  ModelFormat format_;
  fs::path file_;
  cv::dnn::Net net_;
  std::vector<std::string> outputs_;
  std::mutex mutex_;
};

core::LabelMapping checkedMapping(const ImageModelConfig& c, const core::LabelSpace& space) {
  if (!space.hasMapping(c.labels)) {
    std::string known;
    for (const auto& n : space.mappingNames()) known += (known.empty() ? "" : ", ") + n;
    throw std::invalid_argument(c.model.string() + ": label space '" + space.name() + "' has no mapping table '" + c.labels +
                                "' (it has " + known + ")");
  }
  const core::LabelMapping& m = space.mapping(c.labels);
  for (int k = 0; k < c.classes; ++k) {
    if (!m.contains(static_cast<std::uint32_t>(k))) {
      throw std::invalid_argument(c.model.string() + ": mapping table '" + c.labels + "' lacks the network's class " + std::to_string(k));
    }
  }
  return m;
}

float sigmoid(float x) { return 1.0f / (1.0f + std::exp(-x)); }

/// Pre-processing and the network, each timed into `timing` when given.
std::vector<cv::Mat> runNetwork(InferenceBackend& backend, const cv::Mat& image, const ImageInputConfig& input, ImageTiming* timing) {
  auto t0 = std::chrono::steady_clock::now();
  const cv::Mat blob = makeInputBlob(image, input);
  if (timing) timing->preprocess_ms = msSince(t0);
  t0 = std::chrono::steady_clock::now();
  std::vector<cv::Mat> outs = backend.forward(blob);
  if (timing) timing->network_ms = msSince(t0);
  return outs;
}

}  // namespace

const char* modelFormatName(ModelFormat f) {
  switch (f) {
    case ModelFormat::kTorch7: return "torch7";
    case ModelFormat::kOnnx: return "onnx";
    case ModelFormat::kDarknet: return "darknet";
    case ModelFormat::kTorchScript: return "torchscript";
    case ModelFormat::kEspNetV2: return "espnetv2";
  }
  return "?";
}

ModelFormat parseModelFormat(const std::string& name) {
  for (const ModelFormat f : {ModelFormat::kTorch7, ModelFormat::kOnnx, ModelFormat::kDarknet, ModelFormat::kTorchScript, ModelFormat::kEspNetV2}) {
    if (name == modelFormatName(f)) return f;
  }
  throw std::invalid_argument("model format '" + name + "' is not one of torch7, onnx, darknet, torchscript, espnetv2");
}

ModelFormat modelFormatFromPath(const fs::path& path) {
  const std::string ext = path.extension().string();
  if (ext == ".net" || ext == ".t7") return ModelFormat::kTorch7;
  if (ext == ".onnx") return ModelFormat::kOnnx;
  if (ext == ".cfg") return ModelFormat::kDarknet;
  if (ext == ".pt" || ext == ".ts") return ModelFormat::kTorchScript;
  if (ext == ".pth") return ModelFormat::kEspNetV2;
  throw core::FileError(path, "cannot tell the model format from the extension (.net/.t7, .onnx, .cfg, .pt/.ts, .pth; or set 'format')");
}

void ImageModelConfig::validate() const {
  if (model.empty()) throw std::invalid_argument("ImageModelConfig.model: required");
  if (format == ModelFormat::kDarknet && weights.empty()) throw std::invalid_argument("ImageModelConfig.weights: required for Darknet");
  if (input.resize == ResizeMode::kScale) {
    if (!(input.image_scale > 0 && input.image_scale <= 8)) throw std::invalid_argument("ImageModelConfig.input.image_scale: must be in (0, 8]");
    if (input.stride < 1) throw std::invalid_argument("ImageModelConfig.input.stride: must be >= 1");
  } else if (input.width <= 0 || input.height <= 0) {
    throw std::invalid_argument("ImageModelConfig.input: width and height must be > 0");
  }
  if (format == ModelFormat::kEspNetV2) {
    espNetV2Channels(width);  // throws for an unknown width
    if (input.resize == ResizeMode::kScale ? input.stride % kEspNetV2Stride != 0
                                           : input.width % kEspNetV2Stride != 0 || input.height % kEspNetV2Stride != 0) {
      throw std::invalid_argument("ImageModelConfig.input: ESPNetv2 needs input sides (or the stride) in multiples of " +
                                  std::to_string(kEspNetV2Stride));
    }
  }
  if (!(input.scale > 0)) throw std::invalid_argument("ImageModelConfig.input.scale: must be > 0");
  for (double s : input.std) {
    if (!(s > 0)) throw std::invalid_argument("ImageModelConfig.input.std: must be > 0");
  }
  if (labels.empty()) throw std::invalid_argument("ImageModelConfig.labels: the mapping table is required");
  if (classes <= 0) throw std::invalid_argument("ImageModelConfig.classes: must be > 0");
  if (!(score_threshold > 0 && score_threshold < 1)) throw std::invalid_argument("ImageModelConfig.score_threshold: must be in (0, 1)");
  if (!(nms_threshold > 0 && nms_threshold <= 1)) throw std::invalid_argument("ImageModelConfig.nms_threshold: must be in (0, 1]");
  tiling.validate();
}

ImageModelConfig loadImageModelConfig(const fs::path& path) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(path.string());
  } catch (const YAML::Exception& e) {
    throw core::FileError(path, std::string("not readable YAML: ") + e.what());
  }
  ImageModelConfig c;
  io::YamlMapReader top(root, "", path);
  std::string task = "segmentation", model, weights, format, decoder = "fastestdet";
  top.read("task", task);
  top.read("model", model);
  top.read("weights", weights);
  top.read("format", format);
  top.read("labels", c.labels);
  top.read("width", c.width);
  top.read("classes", c.classes);
  top.read("decoder", decoder);
  top.read("score_threshold", c.score_threshold);
  top.read("nms_threshold", c.nms_threshold);
  {
    io::YamlMapReader tr(top.child("tiling"), "tiling", path);
    tr.read("enabled", c.tiling.enabled);
    tr.read("overlap", c.tiling.overlap);
    tr.read("full_image", c.tiling.full_image);
    tr.finish();
  }
  io::YamlMapReader in(top.child("input"), "input", path);
  std::string resize = "stretch";
  std::vector<double> mean(c.input.mean.begin(), c.input.mean.end()), std(c.input.std.begin(), c.input.std.end());
  in.read("width", c.input.width);
  in.read("height", c.input.height);
  in.read("resize", resize);
  in.read("image_scale", c.input.image_scale);
  in.read("stride", c.input.stride);
  in.read("scale", c.input.scale);
  in.read("mean", mean);
  in.read("std", std);
  in.read("rgb", c.input.rgb);
  in.finish();
  top.finish();
  if (task == "segmentation") {
    c.task = ImageModelConfig::Task::kSegmentation;
  } else if (task == "detection") {
    c.task = ImageModelConfig::Task::kDetection;
  } else {
    top.fail("task", "'" + task + "' is not segmentation or detection");
  }
  if (resize == "stretch") {
    c.input.resize = ResizeMode::kStretch;
  } else if (resize == "letterbox") {
    c.input.resize = ResizeMode::kLetterbox;
  } else if (resize == "scale") {
    c.input.resize = ResizeMode::kScale;
  } else {
    in.fail("resize", "'" + resize + "' is not stretch, letterbox or scale");
  }
  if (decoder == "fastestdet") {
    c.decoder = DetectionDecoder::kFastestDet;
  } else if (decoder == "yolo") {
    c.decoder = DetectionDecoder::kYolo;
  } else {
    top.fail("decoder", "'" + decoder + "' is not fastestdet or yolo");
  }
  if (mean.size() != 3) in.fail("mean", "needs 3 values");
  if (std.size() != 3) in.fail("std", "needs 3 values");
  std::copy(mean.begin(), mean.end(), c.input.mean.begin());
  std::copy(std.begin(), std.end(), c.input.std.begin());
  c.model = model;
  c.weights = weights;
  try {
    c.format = format.empty() ? modelFormatFromPath(c.model) : parseModelFormat(format);
    c.validate();
  } catch (const std::invalid_argument& e) {
    throw core::FileError(path, e.what());
  }
  return c;
}

cv::Size networkInputSize(int image_width, int image_height, const ImageInputConfig& in) {
  if (in.resize != ResizeMode::kScale) return {in.width, in.height};
  const auto side = [&](int n) {
    const int scaled = std::max(1, static_cast<int>(std::lround(n * in.image_scale)));
    return (scaled + in.stride - 1) / in.stride * in.stride;
  };
  return {side(image_width), side(image_height)};
}

InputTransform inputTransform(int image_width, int image_height, const ImageInputConfig& in) {
  InputTransform t;
  if (in.resize == ResizeMode::kScale) {
    // The scaled image's own rounding: the pixel grid of the resized image, not image_scale.
    t.scale_x = std::max(1l, std::lround(image_width * in.image_scale)) / static_cast<double>(image_width);
    t.scale_y = std::max(1l, std::lround(image_height * in.image_scale)) / static_cast<double>(image_height);
    return t;
  }
  t.scale_x = static_cast<double>(in.width) / image_width;
  t.scale_y = static_cast<double>(in.height) / image_height;
  if (in.resize == ResizeMode::kLetterbox) {
    const double s = std::min(t.scale_x, t.scale_y);
    t.scale_x = t.scale_y = s;
    t.offset_x = 0.5 * (in.width - s * image_width);
    t.offset_y = 0.5 * (in.height - s * image_height);
  }
  return t;
}

cv::Mat makeInputBlob(const cv::Mat& image, const ImageInputConfig& in) {
  cv::Mat bgr;
  if (image.type() == CV_8UC1) {
    cv::cvtColor(image, bgr, cv::COLOR_GRAY2BGR);
  } else if (image.type() == CV_8UC3) {
    bgr = image;
  } else {
    throw std::invalid_argument("makeInputBlob: the image must be 8-bit BGR or grey");
  }
  if (bgr.empty()) throw std::invalid_argument("makeInputBlob: empty image");
  cv::Mat sized;
  const InputTransform t = inputTransform(bgr.cols, bgr.rows, in);
  const cv::Size net = networkInputSize(bgr.cols, bgr.rows, in);
  if (in.resize == ResizeMode::kStretch) {
    cv::resize(bgr, sized, net, 0, 0, cv::INTER_LINEAR);
  } else if (in.resize == ResizeMode::kScale) {
    // Aspect kept; the border repeated out to the stride (a neutral fill would be an edge the
    // network has never seen), cropped off the outputs again.
    const cv::Size scaled(static_cast<int>(std::lround(t.scale_x * bgr.cols)), static_cast<int>(std::lround(t.scale_y * bgr.rows)));
    if (scaled == bgr.size()) {
      sized = bgr;
    } else {
      cv::resize(bgr, sized, scaled, 0, 0, cv::INTER_LINEAR);
    }
    if (scaled != net) cv::copyMakeBorder(sized, sized, 0, net.height - scaled.height, 0, net.width - scaled.width, cv::BORDER_REPLICATE);
  } else {
    sized = cv::Mat(in.height, in.width, CV_8UC3, cv::Scalar(127, 127, 127));
    const int w = std::max(1, static_cast<int>(std::lround(t.scale_x * bgr.cols)));
    const int h = std::max(1, static_cast<int>(std::lround(t.scale_y * bgr.rows)));
    const cv::Rect roi(static_cast<int>(std::floor(t.offset_x)), static_cast<int>(std::floor(t.offset_y)), std::min(w, in.width),
                       std::min(h, in.height));
    cv::resize(bgr, sized(roi), roi.size(), 0, 0, cv::INTER_LINEAR);
  }
  // x = (pixel * scale - mean) / std, written plane by plane into the 1 x 3 x H x W blob: one
  // vectorised convertTo per channel instead of three whole-image passes and a transpose.
  const int sizes[4] = {1, 3, sized.rows, sized.cols};
  cv::Mat blob(4, sizes, CV_32F);
  cv::Mat bgr_planes[3];
  cv::split(sized, bgr_planes);
  for (int c = 0; c < 3; ++c) {
    const cv::Mat& src = bgr_planes[in.rgb ? 2 - c : c];
    cv::Mat dst(sized.rows, sized.cols, CV_32F, blob.ptr<float>() + static_cast<std::size_t>(c) * sized.rows * sized.cols);
    src.convertTo(dst, CV_32F, in.scale / in.std[c], -in.mean[c] / in.std[c]);
  }
  return blob;
}

std::unique_ptr<InferenceBackend> InferenceBackend::open(const ImageModelConfig& config) {
  config.validate();
  if (config.format == ModelFormat::kTorchScript) return openTorchScriptBackend(config.model);
  if (config.format == ModelFormat::kEspNetV2) {
    EspNetV2Options options;
    options.threads = 1;
    return openEspNetV2Backend(config.model, config.width, config.classes, options);
  }
  return std::make_unique<OpenCvBackend>(config);
}

core::ProbImage scoresToLabelSpace(const cv::Mat& scores, const core::LabelMapping& mapping, std::size_t classes, int image_width,
                                   int image_height, const ImageInputConfig& input) {
  if (scores.dims != 4 || scores.size[0] != 1 || scores.type() != CV_32F) {
    throw std::invalid_argument("scoresToLabelSpace: scores must be a 1 x K x h x w float tensor");
  }
  const int K = scores.size[1], h = scores.size[2], w = scores.size[3];
  const std::size_t plane = static_cast<std::size_t>(h) * w;
  std::vector<int> target(K);
  for (int k = 0; k < K; ++k) {
    const auto t = mapping.tryMap(static_cast<std::uint32_t>(k));
    if (!t) throw std::invalid_argument("scoresToLabelSpace: mapping '" + mapping.name() + "' lacks class " + std::to_string(k));
    target[k] = *t == core::kUnknownClass || *t >= classes ? -1 : static_cast<int>(*t);
  }
  // The letterbox or padding undone: the image's part of the scores (their roi) resized to
  // the image, bilinearly with pixel centres at half-pixel offsets (as cv::resize), the taps
  // clamped to the roi.
  const InputTransform t = inputTransform(image_width, image_height, input);
  const cv::Size net = networkInputSize(image_width, image_height, input);
  const double fx = static_cast<double>(w) / net.width, fy = static_cast<double>(h) / net.height;
  cv::Rect roi(static_cast<int>(std::floor(t.offset_x * fx)), static_cast<int>(std::floor(t.offset_y * fy)),
               static_cast<int>(std::lround(t.scale_x * image_width * fx)), static_cast<int>(std::lround(t.scale_y * image_height * fy)));
  roi &= cv::Rect(0, 0, w, h);
  if (roi.area() == 0) throw std::invalid_argument("scoresToLabelSpace: the image covers no score pixel");
  const auto tap = [](int out, int n_out, int start, int n, std::int64_t& i0, std::int64_t& i1, float& f) {
    const double src = std::clamp(start + (out + 0.5) * n / n_out - 0.5, static_cast<double>(start), static_cast<double>(start + n - 1));
    i0 = static_cast<std::int64_t>(src);
    i1 = std::min<std::int64_t>(i0 + 1, start + n - 1);
    f = static_cast<float>(src - static_cast<double>(i0));
  };
  std::vector<std::int64_t> x0(image_width), x1(image_width);
  std::vector<float> xf(image_width);
  for (int x = 0; x < image_width; ++x) tap(x, image_width, roi.x, roi.width, x0[x], x1[x], xf[x]);
  // Soft-max over the network's classes (the CNN output of Eq. 2), each class's mass to its
  // label-space class (what has no counterpart drops out), one score row at a time at the
  // scores' resolution, pixel-major, each row computed once as the image rows need it; only
  // the label space's classes are resized, never the network's.
  const std::size_t C = classes;
  const float* s = scores.ptr<float>();
  std::vector<const float*> planes(K);
  const std::size_t slot = C * w + 16;  // 16: softmaxRow's room after a row
  std::vector<float> scratch((C + 2) * w), soft(2 * slot), tmp(C * w);
  int held[2] = {-1, -1};
  const auto softRow = [&](std::int64_t y) -> const float* {
    float* row = soft.data() + (y % 2) * slot;
    if (held[y % 2] != y) {
      for (int k = 0; k < K; ++k) planes[k] = s + static_cast<std::size_t>(k) * plane + static_cast<std::size_t>(y) * w;
      nhwc::softmaxRow(planes.data(), target.data(), K, static_cast<int>(C), w, scratch.data(), row);
      held[y % 2] = static_cast<int>(y);
    }
    return row;
  };
  // Every score is written below: no fill first.
  core::ProbImage out = core::ProbImage::unset(image_width, image_height, static_cast<int>(classes), core::ScoreKind::kProbabilities);
  for (int y = 0; y < image_height; ++y) {
    std::int64_t y0, y1;
    float f;
    tap(y, image_height, roi.y, roi.height, y0, y1, f);
    const float* r0 = softRow(y0);
    const float* r1 = softRow(y1);  // y1 is y0 or y0 + 1: the other slot
    nhwc::blendResample(r0, r1, f, static_cast<std::int64_t>(C), x0.data(), x1.data(), xf.data(), image_width, tmp.data(),
                        out.data().data() + static_cast<std::size_t>(y) * image_width * C);
  }
  return out;
}

ImageSegmenter::ImageSegmenter(ImageModelConfig config, const core::LabelSpace& space)
    : config_(std::move(config)), mapping_(checkedMapping(config_, space)), classes_(space.size()),
      backend_(InferenceBackend::open(config_)) {
  if (config_.task != ImageModelConfig::Task::kSegmentation) throw std::invalid_argument(config_.model.string() + ": not a segmentation model");
}

double trainingMatchedImageScale(double focal_px) {
  if (!(focal_px > 0) || !std::isfinite(focal_px)) throw std::invalid_argument("trainingMatchedImageScale: focal length " + std::to_string(focal_px) + " px");
  return std::min(8.0, kCityscapesTrainingFocalPx / focal_px);
}

core::ProbImage ImageSegmenter::segment(const cv::Mat& image, ImageTiming* timing, std::optional<double> image_scale) const {
  ImageInputConfig input = config_.input;
  if (image_scale) {
    if (input.resize != ResizeMode::kScale || !(*image_scale > 0 && *image_scale <= 8)) {
      throw std::invalid_argument(config_.model.string() + ": an image scale needs resize: scale and a value in (0, 8]");
    }
    input.image_scale = *image_scale;
  }
  const std::vector<cv::Mat> outs = runNetwork(*backend_, image, input, timing);
  const auto t0 = std::chrono::steady_clock::now();
  if (outs.empty() || outs[0].dims != 4 || outs[0].size[1] != config_.classes) {
    std::string shape;
    if (!outs.empty()) {
      for (int d = 0; d < outs[0].dims; ++d) shape += (d ? "x" : "") + std::to_string(outs[0].size[d]);
    }
    throw std::invalid_argument(config_.model.string() + ": the output is " + (shape.empty() ? "missing" : shape) + ", not 1 x " +
                                std::to_string(config_.classes) + " x h x w class scores (the config's 'classes')");
  }
  core::ProbImage p = scoresToLabelSpace(outs[0], mapping_, classes_, image.cols, image.rows, input);
  if (timing) timing->postprocess_ms = msSince(t0);
  return p;
}

std::vector<RawDetection> decodeFastestDet(const cv::Mat& out, int input_width, int input_height, float threshold) {
  if (out.dims != 4 || out.size[0] != 1 || out.size[1] <= 5 || out.type() != CV_32F) {
    throw std::invalid_argument("decodeFastestDet: the output must be 1 x (5 + classes) x h x w floats");
  }
  const int channels = out.size[1], h = out.size[2], w = out.size[3];
  const std::size_t plane = static_cast<std::size_t>(h) * w;
  const float* p = out.ptr<float>();
  std::vector<RawDetection> dets;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * w + x;
      const float obj = p[i];
      int best = 5;
      for (int c = 6; c < channels; ++c) {
        if (p[c * plane + i] > p[best * plane + i]) best = c;
      }
      const float cls = p[best * plane + i];
      const float score = std::pow(std::max(obj, 0.0f), 0.6f) * std::pow(std::max(cls, 0.0f), 0.4f);
      if (score < threshold) continue;
      const float cx = (x + std::tanh(p[plane + i])) / w * input_width;
      const float cy = (y + std::tanh(p[2 * plane + i])) / h * input_height;
      const float bw = sigmoid(p[3 * plane + i]) * input_width, bh = sigmoid(p[4 * plane + i]) * input_height;
      dets.push_back({{cx - 0.5f * bw, cy - 0.5f * bh, cx + 0.5f * bw, cy + 0.5f * bh}, best - 5, score});
    }
  }
  return dets;
}

std::vector<RawDetection> decodeYolo(const std::vector<cv::Mat>& outs, int input_width, int input_height, float threshold) {
  std::vector<RawDetection> dets;
  for (const cv::Mat& m : outs) {
    if (m.dims != 2 || m.cols <= 5 || m.type() != CV_32F) throw std::invalid_argument("decodeYolo: each output must be rows of 5 + classes floats");
    for (int r = 0; r < m.rows; ++r) {
      const float* row = m.ptr<float>(r);
      const float* best = std::max_element(row + 5, row + m.cols);
      if (*best < threshold) continue;
      const float cx = row[0] * input_width, cy = row[1] * input_height, bw = row[2] * input_width, bh = row[3] * input_height;
      dets.push_back({{cx - 0.5f * bw, cy - 0.5f * bh, cx + 0.5f * bw, cy + 0.5f * bh}, static_cast<int>(best - (row + 5)), *best});
    }
  }
  return dets;
}

std::vector<RawDetection> nonMaximumSuppression(std::vector<RawDetection> dets, float iou_threshold, float max_contained) {
  std::stable_sort(dets.begin(), dets.end(), [](const RawDetection& a, const RawDetection& b) { return a.score > b.score; });
  std::vector<RawDetection> kept;
  const auto contained = [](const core::Box2D& in, const core::Box2D& by) {
    const float iw = std::min(in.x_max, by.x_max) - std::max(in.x_min, by.x_min);
    const float ih = std::min(in.y_max, by.y_max) - std::max(in.y_min, by.y_min);
    return iw > 0 && ih > 0 && in.area() > 0 ? iw * ih / in.area() : 0.0f;
  };
  for (const auto& d : dets) {
    const bool suppressed = std::any_of(kept.begin(), kept.end(), [&](const RawDetection& k) {
      return k.class_id == d.class_id && (k.box.iou(d.box) > iou_threshold || (max_contained < 1 && contained(d.box, k.box) > max_contained));
    });
    if (!suppressed) kept.push_back(d);
  }
  return kept;
}

ObjectDetector::ObjectDetector(ImageModelConfig config, const core::LabelSpace& space)
    : config_(std::move(config)), mapping_(checkedMapping(config_, space)), backend_(InferenceBackend::open(config_)) {
  if (config_.task != ImageModelConfig::Task::kDetection) throw std::invalid_argument(config_.model.string() + ": not a detection model");
}

void DetectionTiling::validate() const {
  if (!(overlap >= 0 && overlap < 0.9)) throw std::invalid_argument("ImageModelConfig.tiling.overlap: must be in [0, 0.9)");
}

std::vector<cv::Rect> detectionTiles(int w, int h, const DetectionTiling& t) {
  std::vector<cv::Rect> tiles;
  if (!t.enabled || t.full_image) tiles.emplace_back(0, 0, w, h);
  if (!t.enabled) return tiles;
  const int side = std::min(w, h), length = std::max(w, h);
  const double step = side * (1.0 - t.overlap);
  const int n = length <= side ? 1 : 1 + static_cast<int>(std::ceil((length - side) / step - 1e-9));
  for (int i = 0; i < n; ++i) {
    const int at = n == 1 ? 0 : static_cast<int>(std::lround(static_cast<double>(length - side) * i / (n - 1)));
    tiles.push_back(w >= h ? cv::Rect(at, 0, side, h) : cv::Rect(0, at, w, side));
  }
  return tiles;
}

std::vector<core::Detection2D> ObjectDetector::detect(const cv::Mat& image, ImageTiming* timing) const {
  std::vector<RawDetection> all;
  ImageTiming total;
  for (const cv::Rect& tile : detectionTiles(image.cols, image.rows, config_.tiling)) {
    ImageTiming t;
    std::vector<RawDetection> raw = detectRaw(image(tile), &t);
    for (auto& r : raw) {
      r.box = {r.box.x_min + tile.x, r.box.y_min + tile.y, r.box.x_max + tile.x, r.box.y_max + tile.y};
      all.push_back(r);
    }
    total.preprocess_ms += t.preprocess_ms;
    total.network_ms += t.network_ms;
    total.postprocess_ms += t.postprocess_ms;
  }
  const auto t0 = std::chrono::steady_clock::now();
  // Across tiles: the same object seen twice, or cut at a tile's edge inside the other view.
  if (config_.tiling.enabled) all = nonMaximumSuppression(std::move(all), config_.nms_threshold, 0.7f);
  std::vector<core::Detection2D> dets;
  for (const auto& r : all) {
    const core::ClassId cls = mapping_.map(static_cast<std::uint32_t>(r.class_id));
    if (cls == core::kUnknownClass) continue;
    core::Detection2D d;
    d.box = {std::clamp(r.box.x_min, 0.0f, static_cast<float>(image.cols)), std::clamp(r.box.y_min, 0.0f, static_cast<float>(image.rows)),
             std::clamp(r.box.x_max, 0.0f, static_cast<float>(image.cols)), std::clamp(r.box.y_max, 0.0f, static_cast<float>(image.rows))};
    if (d.box.area() <= 0) continue;
    d.class_id = cls;
    d.score = r.score;
    dets.push_back(d);
  }
  total.postprocess_ms += msSince(t0);
  if (timing) *timing = total;
  return dets;
}

std::vector<RawDetection> ObjectDetector::detectRaw(const cv::Mat& image, ImageTiming* timing) const {
  const std::vector<cv::Mat> outs = runNetwork(*backend_, image, config_.input, timing);
  const auto t0 = std::chrono::steady_clock::now();
  const int W = config_.input.width, H = config_.input.height;
  std::vector<RawDetection> raw;
  if (config_.decoder == DetectionDecoder::kFastestDet) {
    if (outs.size() != 1 || outs[0].dims != 4 || outs[0].size[1] != 5 + config_.classes) {
      throw std::invalid_argument(config_.model.string() + ": FastestDet output is not 1 x " + std::to_string(5 + config_.classes) +
                                  " x h x w (5 + the config's 'classes')");
    }
    raw = decodeFastestDet(outs[0], W, H, config_.score_threshold);
  } else {
    for (const auto& m : outs) {
      if (m.dims != 2 || m.cols != 5 + config_.classes) {
        throw std::invalid_argument(config_.model.string() + ": YOLO output rows are not of " + std::to_string(5 + config_.classes) +
                                    " values (5 + the config's 'classes')");
      }
    }
    raw = decodeYolo(outs, W, H, config_.score_threshold);
  }
  raw = nonMaximumSuppression(std::move(raw), config_.nms_threshold);
  const InputTransform t = inputTransform(image.cols, image.rows, config_.input);
  for (auto& r : raw) {
    r.box = {static_cast<float>(t.toImageX(r.box.x_min)), static_cast<float>(t.toImageY(r.box.y_min)),
             static_cast<float>(t.toImageX(r.box.x_max)), static_cast<float>(t.toImageY(r.box.y_max))};
  }
  if (timing) timing->postprocess_ms = msSince(t0);
  return raw;
}

}  // namespace semfuse::perception

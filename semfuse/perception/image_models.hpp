#pragma once
/// Real image networks (paper Sec. 3.2: semantic segmentation of the RGB images, object
/// detection in RGB and thermal images) behind one inference interface: OpenCV DNN (Torch7,
/// ONNX and Darknet models) or LibTorch (TorchScript). A model is described by a YAML file
/// (config/models/*.yaml, docs/perception.md): the file, its input (size, resize or
/// letterbox, scale, mean/std, channel order), the label space's mapping table of its
/// classes and, for detectors, the output decoder. The outputs are in the label space:
/// ImageSegmenter gives class probabilities at the image's size, ObjectDetector boxes in
/// image pixels; both plug into fusion where the simulator's error models did.

#include <array>
#include <filesystem>
#include <memory>
#include <optional>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "semfuse/core/label_space.hpp"
#include "semfuse/core/prob_image.hpp"

namespace semfuse::perception {

enum class ModelFormat { kTorch7, kOnnx, kDarknet, kTorchScript, kEspNetV2 };
/// "torch7", "onnx", "darknet", "torchscript", "espnetv2" (an ESPNetv2 state dict, legacy
/// torch.save, built by perception/espnetv2.hpp); the parser throws std::invalid_argument
/// listing them.
const char* modelFormatName(ModelFormat format);
ModelFormat parseModelFormat(const std::string& name);
/// From the file name: .net/.t7 Torch7, .onnx ONNX, .cfg Darknet, .pt/.ts TorchScript, .pth ESPNetv2;
/// core::FileError naming the file otherwise.
ModelFormat modelFormatFromPath(const std::filesystem::path& path);

enum class ResizeMode {
  kStretch,    ///< the image scaled to the input size (aspect ratio lost)
  kLetterbox,  ///< scaled to fit, centred, the rest padded grey (aspect ratio kept)
  kScale,      ///< scaled by image_scale (aspect ratio kept), its border repeated to a multiple of
               ///< `stride` on the right and bottom; the padding is cropped off the outputs
};

/// The focal length of the images the Cityscapes networks were trained on: Cityscapes'
/// camera (2262.5 px at 2048 x 1024) with the frames halved to 1024 x 512.
constexpr double kCityscapesTrainingFocalPx = 1131.0;

/// The image scale (ImageInputConfig::image_scale) at which a camera of focal length
/// `focal_px` shows an object as large as the training images showed it at the same
/// distance: kCityscapesTrainingFocalPx / focal_px, clamped to (0, 8]. Throws
/// std::invalid_argument for a focal length that is not positive.
double trainingMatchedImageScale(double focal_px);

struct ImageInputConfig {
  int width = 0, height = 0;  ///< the network's input size (kStretch, kLetterbox; kScale: unused)
  ResizeMode resize = ResizeMode::kStretch;
  /// kScale: network pixels per image pixel. Objects should appear near the size the network
  /// was trained at: for Cityscapes networks trained at 1024x512 (the 2048x1024 frames halved,
  /// focal length ~1130 px) that is about 1130 / f of a camera of focal length f px, lowered
  /// where the frame rate needs it (docs/perception.md: how to choose).
  double image_scale = 1.0;
  int stride = 1;  ///< kScale: the network's input sides must be multiples of this
  double scale = 1.0 / 255.0;               ///< x = (pixel * scale - mean) / std
  std::array<double, 3> mean{0, 0, 0};      ///< per channel, in the network's channel order
  std::array<double, 3> std{1, 1, 1};
  bool rgb = true;                          ///< the network takes RGB (images are read as BGR)
};

enum class DetectionDecoder {
  kFastestDet,  ///< FastestDet's single-scale anchor-free head
  kYolo,        ///< YOLO rows as OpenCV's Darknet region layer gives them
};

/// Detection on overlapping square tiles of the image (plus the whole image), so that a
/// distant object is not shrunk to a few pixels by the detector's small square input: a car
/// 50 m away on a 1242 x 375 KITTI frame is ~30 px wide, 8 px after fitting the frame into
/// 352 x 352, but 28 px in a 375 x 375 tile.
struct DetectionTiling {
  bool enabled = false;
  double overlap = 0.25;   ///< share of a tile's side shared with its neighbour
  bool full_image = true;  ///< also the whole image, for objects larger than a tile
  /// Throws std::invalid_argument naming the field.
  void validate() const;
};

/// The image rectangles detection runs on: the whole image alone, or (tiling) the whole image
/// and squares of the image's short side spread evenly along its long side.
std::vector<cv::Rect> detectionTiles(int image_width, int image_height, const DetectionTiling& tiling);

struct ImageModelConfig {
  enum class Task { kSegmentation, kDetection };
  Task task = Task::kSegmentation;
  std::filesystem::path model;    ///< the network file (Darknet: the .cfg)
  std::filesystem::path weights;  ///< Darknet only: the .weights
  ModelFormat format = ModelFormat::kOnnx;
  ImageInputConfig input;
  std::string labels;             ///< the label space's mapping table of the network's classes
  double width = 1.0;             ///< ESPNetv2 only: the width multiplier s the weights were trained at
  int classes = 0;                ///< the network's output classes (checked against its output)
  DetectionDecoder decoder = DetectionDecoder::kFastestDet;
  float score_threshold = 0.5f;   ///< detections below are dropped
  float nms_threshold = 0.45f;    ///< box IoU above which the weaker detection of a class is suppressed
  DetectionTiling tiling;         ///< detection only
  /// Throws std::invalid_argument naming the field.
  void validate() const;
};

/// A model YAML (config/models/*.yaml). Paths inside are relative to the current folder, as
/// in the other configs. Unknown keys and bad values are core::FileError naming the key.
ImageModelConfig loadImageModelConfig(const std::filesystem::path& path);

/// Image pixels to network input pixels: input = image * scale + offset (per axis).
struct InputTransform {
  double scale_x = 1, scale_y = 1, offset_x = 0, offset_y = 0;
  double toImageX(double x) const { return (x - offset_x) / scale_x; }
  double toImageY(double y) const { return (y - offset_y) / scale_y; }
};
InputTransform inputTransform(int image_width, int image_height, const ImageInputConfig& input);
/// The network input's size for an image: (width, height) of the config, or for kScale the
/// scaled image rounded up to the stride.
cv::Size networkInputSize(int image_width, int image_height, const ImageInputConfig& input);

/// The network input of a BGR (8UC3) or grey (8UC1) image: a 1 x 3 x H x W CV_32F blob.
cv::Mat makeInputBlob(const cv::Mat& image, const ImageInputConfig& input);

/// One inference interface over OpenCV DNN and LibTorch.
class InferenceBackend {
 public:
  virtual ~InferenceBackend() = default;
  /// The network's outputs for a 1 x 3 x H x W CV_32F blob, one N-dimensional Mat each.
  virtual std::vector<cv::Mat> forward(const cv::Mat& blob) = 0;
  virtual std::string describe() const = 0;
  /// Opens config.model in config.format. A missing or unreadable file is a core::FileError
  /// naming it.
  static std::unique_ptr<InferenceBackend> open(const ImageModelConfig& config);
};
/// The LibTorch backend: a TorchScript module taking one N x 3 x H x W tensor and returning
/// a tensor or a tuple of tensors (in perception's LibTorch translation unit).
std::unique_ptr<InferenceBackend> openTorchScriptBackend(const std::filesystem::path& path);

/// Where the time of one image goes (milliseconds).
struct ImageTiming {
  double preprocess_ms = 0, network_ms = 0, postprocess_ms = 0;
};

/// Network scores (1 x K x h x w, K the network's classes, any range: a soft-max is applied;
/// h x w the network input's size or a fraction of it) to class probabilities in the label
/// space at the image's size: soft-max per pixel at the scores' resolution, the
/// mass of each network class added to its label-space class by `mapping` (a class without
/// counterpart drops out and the rest is renormalised; a pixel whose mass all drops out is
/// uniform), the letterbox or padding undone and the result resized bilinearly to the image.
core::ProbImage scoresToLabelSpace(const cv::Mat& scores, const core::LabelMapping& mapping, std::size_t classes,
                                   int image_width, int image_height, const ImageInputConfig& input);

class ImageSegmenter {
 public:
  /// Opens the model; throws for a config whose mapping table is not in `space`.
  ImageSegmenter(ImageModelConfig config, const core::LabelSpace& space);
  /// Class probabilities (ScoreKind::kProbabilities) of `space` for every pixel of a BGR or
  /// grey image. `image_scale` replaces the config's input.image_scale (ResizeMode::kScale
  /// only: a camera's own choice, see ImageInputConfig). Throws std::invalid_argument naming
  /// the model when its output does not have the configured classes.
  core::ProbImage segment(const cv::Mat& image, ImageTiming* timing = nullptr, std::optional<double> image_scale = std::nullopt) const;
  const ImageModelConfig& config() const { return config_; }
  const InferenceBackend& backend() const { return *backend_; }

 private:
  ImageModelConfig config_;
  core::LabelMapping mapping_;
  std::size_t classes_;
  std::unique_ptr<InferenceBackend> backend_;
};

/// A detection in network input pixels with the network's class.
struct RawDetection {
  core::Box2D box;
  int class_id = 0;
  float score = 0;
};

/// FastestDet's head, 1 x (5 + K) x h x w: per cell objectness, x and y offsets (tanh, in
/// cells), width and height (sigmoid, relative to the input), K class probabilities; the
/// exported model applies the sigmoid to objectness and the soft-max to the classes. The
/// score is obj^0.6 * cls^0.4, as in the authors' code.
std::vector<RawDetection> decodeFastestDet(const cv::Mat& out, int input_width, int input_height, float threshold);
/// YOLO rows (OpenCV's region layer): cx, cy, w, h relative to the input, objectness, K
/// class scores (objectness already multiplied in).
std::vector<RawDetection> decodeYolo(const std::vector<cv::Mat>& outs, int input_width, int input_height, float threshold);
/// Greedy non-maximum suppression per class: by falling score, a box whose IoU with a kept
/// box of its class exceeds the threshold is dropped; with `max_contained` < 1 also a box
/// lying by more than that share of its area inside a kept box of its class (the cut-off
/// part of an object at a tile's edge).
std::vector<RawDetection> nonMaximumSuppression(std::vector<RawDetection> detections, float iou_threshold, float max_contained = 1.0f);

class ObjectDetector {
 public:
  ObjectDetector(ImageModelConfig config, const core::LabelSpace& space);
  /// Detections in image pixels (clipped to the image), classes in the label space; classes
  /// without counterpart are dropped.
  std::vector<core::Detection2D> detect(const cv::Mat& image, ImageTiming* timing = nullptr) const;
  const ImageModelConfig& config() const { return config_; }

 private:
  /// One network pass on `image` (the whole image or a tile): decoded, suppressed, in the
  /// image's pixels, the network's classes.
  std::vector<RawDetection> detectRaw(const cv::Mat& image, ImageTiming* timing) const;
  ImageModelConfig config_;
  core::LabelMapping mapping_;
  std::unique_ptr<InferenceBackend> backend_;
};

}  // namespace semfuse::perception

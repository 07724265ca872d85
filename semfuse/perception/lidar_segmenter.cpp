// SalsaNext, its checkpoints and TorchScript export, fine-tuning's start, the LiDAR
// segmenter, and the LibTorch backend of the image networks: the one translation unit of
// perception that compiles LibTorch (its headers take minutes on two cores).
#include "semfuse/perception/salsanext.hpp"
#include "semfuse/perception/image_models.hpp"

#include "semfuse/core/allocation.hpp"

#include <dlfcn.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <cmath>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "semfuse/core/error.hpp"
#include "semfuse/core/logging.hpp"
#include "semfuse/io/file_util.hpp"

namespace semfuse::perception {

// ---------------------------------------------------------------- configuration

int SalsaNextConfig::baseChannels() const {
  // Even, so that PixelShuffle(2) of every decoder input (2b, 4b, 8b channels) divides by 4.
  return std::max(4, 2 * static_cast<int>(std::lround(16.0 * width)));
}

void SalsaNextConfig::validate() const {
  auto bad = [](const std::string& f, const std::string& why) { throw std::invalid_argument("SalsaNextConfig." + f + ": " + why); };
  if (in_channels < 1) bad("in_channels", "must be positive");
  if (classes < 2) bad("classes", "at least 2");
  if (!(width > 0.0) || width > 4.0) bad("width", "must be in (0, 4]");
  if (!(dropout >= 0.0 && dropout < 1.0)) bad("dropout", "must be in [0, 1)");
}

void LidarModelConfig::validate() const {
  net.validate();
  input.validate();
  if (static_cast<int>(input.channels.size()) != net.in_channels) {
    throw std::invalid_argument("LidarModelConfig: the input has " + std::to_string(input.channels.size()) +
                                " channels, the network takes " + std::to_string(net.in_channels));
  }
  if (!class_names.empty() && static_cast<int>(class_names.size()) != net.classes) {
    throw std::invalid_argument("LidarModelConfig: " + std::to_string(class_names.size()) + " class names for " +
                                std::to_string(net.classes) + " network classes");
  }
  if (!(std::isfinite(temperature) && temperature > 0.0)) {
    throw std::invalid_argument("LidarModelConfig.temperature: must be finite and positive, not " + std::to_string(temperature));
  }
  const auto p = input.networkProjection();
  if (p.width % 16 || p.height % 16) {
    throw std::invalid_argument("LidarModelConfig: the network's range image " + std::to_string(p.width) + "x" +
                                std::to_string(p.height) + " must be a multiple of 16 in both directions (4 poolings)");
  }
}

std::string toJson(const LidarModelConfig& c) {
  nlohmann::json j;
  j["net"] = {{"in_channels", c.net.in_channels}, {"classes", c.net.classes}, {"width", c.net.width}, {"dropout", c.net.dropout}};
  const auto& p = c.input.projection;
  nlohmann::json proj = {{"width", p.width},         {"height", p.height},           {"fov_up_rad", p.fov_up_rad},
                         {"fov_down_rad", p.fov_down_rad}, {"min_range_m", p.min_range_m}, {"max_range_m", p.max_range_m},
                         {"beam_elevations_rad", p.beam_elevations_rad}};
  nlohmann::json channels = nlohmann::json::array(), norm = nlohmann::json::array();
  for (LidarChannel ch : c.input.channels) channels.push_back(lidarChannelName(ch));
  for (const ChannelNorm& n : c.input.norm) norm.push_back({n.mean, n.std});
  j["input"] = {{"projection", proj}, {"subsample", c.input.subsample}, {"channels", channels}, {"norm", norm}};
  if (c.input.rows_from_rings) j["input"]["rows"] = "ring";  // absent: by elevation (the checkpoints before it)
  if (c.input.intensity != IntensityInput::kRaw) j["input"]["intensity"] = intensityInputName(c.input.intensity);  // absent: raw
  j["class_names"] = c.class_names;
  if (c.temperature != 1.0) j["temperature"] = c.temperature;  // absent: 1 (the checkpoints before it)
  return j.dump();
}

LidarModelConfig lidarModelConfigFromJson(const std::string& text) {
  LidarModelConfig c;
  try {
    const nlohmann::json j = nlohmann::json::parse(text);
    const auto& n = j.at("net");
    c.net.in_channels = n.at("in_channels").get<int>();
    c.net.classes = n.at("classes").get<int>();
    c.net.width = n.at("width").get<double>();
    c.net.dropout = n.at("dropout").get<double>();
    const auto& in = j.at("input");
    const auto& p = in.at("projection");
    auto& q = c.input.projection;
    q.width = p.at("width").get<int>();
    q.height = p.at("height").get<int>();
    q.fov_up_rad = p.at("fov_up_rad").get<double>();
    q.fov_down_rad = p.at("fov_down_rad").get<double>();
    q.min_range_m = p.at("min_range_m").get<double>();
    q.max_range_m = p.at("max_range_m").get<double>();
    q.beam_elevations_rad = p.at("beam_elevations_rad").get<std::vector<double>>();
    c.input.subsample = in.at("subsample").get<int>();
    if (in.contains("rows")) c.input.rows_from_rings = parseRowSource(in.at("rows").get<std::string>());
    if (in.contains("intensity")) c.input.intensity = parseIntensityMode(in.at("intensity").get<std::string>());
    c.input.channels.clear();
    for (const auto& name : in.at("channels")) c.input.channels.push_back(parseLidarChannel(name.get<std::string>()));
    for (const auto& mn : in.at("norm")) c.input.norm.push_back({mn.at(0).get<float>(), mn.at(1).get<float>()});
    c.class_names = j.at("class_names").get<std::vector<std::string>>();
    if (j.contains("temperature")) c.temperature = j.at("temperature").get<double>();
  } catch (const nlohmann::json::exception& e) {
    throw std::invalid_argument(std::string("LiDAR model configuration: ") + e.what());
  }
  c.validate();
  return c;
}

void configureTorchRuntime(int threads) {
  // Keep freed activation buffers in the heap instead of unmapping them (and faulting them
  // in again on the next forward pass).
  core::keepLargeAllocationsInHeap();
  static std::once_flag blas_once;
  std::call_once(blas_once, [] {
    // LibTorch calls BLAS from inside its own parallel regions: OpenBLAS's threads on top
    // oversubscribe the cores (the 0.25-width network took 43 ms on 2 threads instead of 23).
    using SetThreads = void (*)(int);
    if (auto* f = reinterpret_cast<SetThreads>(dlsym(RTLD_DEFAULT, "openblas_set_num_threads"))) f(1);
  });
  int n = threads;
  if (n <= 0) {
    // SEMFUSE_TORCH_THREADS pins "all cores" when several processes share the machine: LibTorch's
    // threads synchronise after every operator, and oversubscribed cores stall them (a tiny
    // training epoch took 233 s instead of 5 s beside another 2-thread training).
    const char* env = std::getenv("SEMFUSE_TORCH_THREADS");
    n = env ? std::atoi(env) : 0;
    if (n <= 0) n = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  }
  // Always set: with OpenMP the thread count is per calling thread, so a worker thread that
  // runs the network must set it itself even when another thread already did.
  at::set_num_threads(n);
}

// ---------------------------------------------------------------- the network

namespace {

torch::nn::Conv2d conv(int in, int out, ConvSpec s) {
  return torch::nn::Conv2d(torch::nn::Conv2dOptions(in, out, s.kernel).padding(s.padding).dilation(s.dilation));
}

torch::Tensor act(const torch::Tensor& x) { return torch::leaky_relu(x, 0.01); }

}  // namespace

ResContextBlockImpl::ResContextBlockImpl(int in, int out) {
  conv1_ = register_module("conv1", conv(in, out, kConv1));
  conv2_ = register_module("conv2", conv(out, out, kConv2));
  bn1_ = register_module("bn1", torch::nn::BatchNorm2d(out));
  conv3_ = register_module("conv3", conv(out, out, kConv3));
  bn2_ = register_module("bn2", torch::nn::BatchNorm2d(out));
}

torch::Tensor ResContextBlockImpl::forward(const torch::Tensor& x) {
  const torch::Tensor shortcut = act(conv1_(x));
  const torch::Tensor a = bn1_(act(conv2_(shortcut)));
  const torch::Tensor b = bn2_(act(conv3_(a)));
  return shortcut + b;
}

ResBlockImpl::ResBlockImpl(int in, int out, double dropout, bool pooling, bool use_dropout)
    : pooling_(pooling), use_dropout_(use_dropout) {
  conv1_ = register_module("conv1", conv(in, out, kConv1));
  conv2_ = register_module("conv2", conv(in, out, kConv2));
  bn1_ = register_module("bn1", torch::nn::BatchNorm2d(out));
  conv3_ = register_module("conv3", conv(out, out, kConv3));
  bn2_ = register_module("bn2", torch::nn::BatchNorm2d(out));
  conv4_ = register_module("conv4", conv(out, out, kConv4));
  bn3_ = register_module("bn3", torch::nn::BatchNorm2d(out));
  conv5_ = register_module("conv5", conv(3 * out, out, kConv5));
  bn4_ = register_module("bn4", torch::nn::BatchNorm2d(out));
  dropout_ = register_module("dropout", torch::nn::Dropout2d(dropout));
}

std::pair<torch::Tensor, torch::Tensor> ResBlockImpl::forward(const torch::Tensor& x) {
  const torch::Tensor shortcut = act(conv1_(x));
  const torch::Tensor a1 = bn1_(act(conv2_(x)));
  const torch::Tensor a2 = bn2_(act(conv3_(a1)));
  const torch::Tensor a3 = bn3_(act(conv4_(a2)));
  const torch::Tensor skip = shortcut + bn4_(act(conv5_(torch::cat({a1, a2, a3}, 1))));
  torch::Tensor out = use_dropout_ ? dropout_(skip) : skip;
  if (pooling_) out = torch::avg_pool2d(out, 3, 2, 1);
  return {out, skip};
}

UpBlockImpl::UpBlockImpl(int in, int out, double dropout, bool use_dropout) : use_dropout_(use_dropout) {
  conv1_ = register_module("conv1", conv(in / 4 + 2 * out, out, kConv1));
  bn1_ = register_module("bn1", torch::nn::BatchNorm2d(out));
  conv2_ = register_module("conv2", conv(out, out, kConv2));
  bn2_ = register_module("bn2", torch::nn::BatchNorm2d(out));
  conv3_ = register_module("conv3", conv(out, out, kConv3));
  bn3_ = register_module("bn3", torch::nn::BatchNorm2d(out));
  conv4_ = register_module("conv4", conv(3 * out, out, kConv4));
  bn4_ = register_module("bn4", torch::nn::BatchNorm2d(out));
  dropout_ = register_module("dropout", torch::nn::Dropout2d(dropout));
}

torch::Tensor UpBlockImpl::forward(const torch::Tensor& x, const torch::Tensor& skip) {
  torch::Tensor up = torch::pixel_shuffle(x, 2);
  if (use_dropout_) up = dropout_(up);
  torch::Tensor cat = torch::cat({up, skip}, 1);
  if (use_dropout_) cat = dropout_(cat);
  const torch::Tensor e1 = bn1_(act(conv1_(cat)));
  const torch::Tensor e2 = bn2_(act(conv2_(e1)));
  const torch::Tensor e3 = bn3_(act(conv3_(e2)));
  torch::Tensor out = bn4_(act(conv4_(torch::cat({e1, e2, e3}, 1))));
  if (use_dropout_) out = dropout_(out);
  return out;
}

SalsaNextImpl::SalsaNextImpl(const SalsaNextConfig& config) : config_((config.validate(), config)) {
  const int b = config.baseChannels();
  const double d = config.dropout;
  cntx1_ = register_module("downCntx", ResContextBlock(config.in_channels, b));
  cntx2_ = register_module("downCntx2", ResContextBlock(b, b));
  cntx3_ = register_module("downCntx3", ResContextBlock(b, b));
  res1_ = register_module("resBlock1", ResBlock(b, 2 * b, d, true, false));
  res2_ = register_module("resBlock2", ResBlock(2 * b, 4 * b, d, true, true));
  res3_ = register_module("resBlock3", ResBlock(4 * b, 8 * b, d, true, true));
  res4_ = register_module("resBlock4", ResBlock(8 * b, 8 * b, d, true, true));
  res5_ = register_module("resBlock5", ResBlock(8 * b, 8 * b, d, false, true));
  up1_ = register_module("upBlock1", UpBlock(8 * b, 4 * b, d, true));
  up2_ = register_module("upBlock2", UpBlock(4 * b, 4 * b, d, true));
  up3_ = register_module("upBlock3", UpBlock(4 * b, 2 * b, d, true));
  up4_ = register_module("upBlock4", UpBlock(2 * b, b, d, false));
  logits_ = register_module("logits", torch::nn::Conv2d(torch::nn::Conv2dOptions(b, config.classes, 1)));
}

torch::Tensor SalsaNextImpl::forward(const torch::Tensor& x) {
  if (x.dim() != 4 || x.size(1) != config_.in_channels) {
    std::ostringstream s;
    s << "SalsaNext: input of shape " << x.sizes() << ", expected N x " << config_.in_channels << " x H x W";
    throw std::invalid_argument(s.str());
  }
  if (x.size(2) % 16 || x.size(3) % 16) {
    throw std::invalid_argument("SalsaNext: input " + std::to_string(x.size(3)) + "x" + std::to_string(x.size(2)) +
                                " is not a multiple of 16 in both directions");
  }
  torch::Tensor c = cntx3_(cntx2_(cntx1_(x)));
  auto [d0, s0] = res1_(c);
  auto [d1, s1] = res2_(d0);
  auto [d2, s2] = res3_(d1);
  auto [d3, s3] = res4_(d2);
  const torch::Tensor d5 = res5_(d3).first;
  torch::Tensor u = up1_(d5, s3);
  u = up2_(u, s2);
  u = up3_(u, s1);
  u = up4_(u, s0);
  return logits_(u);
}

// ---------------------------------------------------------------- TorchScript export

namespace {

/// Writes TorchScript statements that mirror the modules' forward passes in eval mode.
class ScriptWriter {
 public:
  std::string src = "def forward(self, x):\n";

  std::string fresh() { return "t" + std::to_string(n_++); }
  std::string conv(const std::string& m, const std::string& x, ConvSpec s) {
    const std::string y = fresh(), p = std::to_string(s.padding), d = std::to_string(s.dilation);
    line(y + " = torch.leaky_relu(torch.conv2d(" + x + ", self." + m + "_weight, self." + m + "_bias, [1, 1], [" + p +
         ", " + p + "], [" + d + ", " + d + "], 1), 0.01)");
    return y;
  }
  std::string bn(const std::string& m, const std::string& x) {
    const std::string y = fresh();
    line(y + " = torch.batch_norm(" + x + ", self." + m + "_weight, self." + m + "_bias, self." + m +
         "_running_mean, self." + m + "_running_var, False, 0.0, 1e-05, False)");
    return y;
  }
  std::string expr(const std::string& e) {
    const std::string y = fresh();
    line(y + " = " + e);
    return y;
  }
  void line(const std::string& s) { src += "    " + s + "\n"; }

  std::string context(const std::string& m, const std::string& x) {
    using B = ResContextBlockImpl;
    const std::string sc = conv(m + "_conv1", x, B::kConv1);
    const std::string a = bn(m + "_bn1", conv(m + "_conv2", sc, B::kConv2));
    const std::string b = bn(m + "_bn2", conv(m + "_conv3", a, B::kConv3));
    return expr(sc + " + " + b);
  }
  std::pair<std::string, std::string> res(const std::string& m, const std::string& x, bool pooling) {
    using B = ResBlockImpl;
    const std::string sc = conv(m + "_conv1", x, B::kConv1);
    const std::string a1 = bn(m + "_bn1", conv(m + "_conv2", x, B::kConv2));
    const std::string a2 = bn(m + "_bn2", conv(m + "_conv3", a1, B::kConv3));
    const std::string a3 = bn(m + "_bn3", conv(m + "_conv4", a2, B::kConv4));
    const std::string cat = expr("torch.cat([" + a1 + ", " + a2 + ", " + a3 + "], 1)");
    const std::string skip = expr(sc + " + " + bn(m + "_bn4", conv(m + "_conv5", cat, B::kConv5)));
    return {pooling ? expr("torch.avg_pool2d(" + skip + ", [3, 3], [2, 2], [1, 1])") : skip, skip};
  }
  std::string up(const std::string& m, const std::string& x, const std::string& skip) {
    using B = UpBlockImpl;
    const std::string cat = expr("torch.cat([torch.pixel_shuffle(" + x + ", 2), " + skip + "], 1)");
    const std::string e1 = bn(m + "_bn1", conv(m + "_conv1", cat, B::kConv1));
    const std::string e2 = bn(m + "_bn2", conv(m + "_conv2", e1, B::kConv2));
    const std::string e3 = bn(m + "_bn3", conv(m + "_conv3", e2, B::kConv3));
    const std::string c2 = expr("torch.cat([" + e1 + ", " + e2 + ", " + e3 + "], 1)");
    return bn(m + "_bn4", conv(m + "_conv4", c2, B::kConv4));
  }

 private:
  int n_ = 0;
};

}  // namespace

std::string salsaNextTorchScriptSource(const SalsaNextConfig&) {
  ScriptWriter w;
  std::string c = w.context("downCntx3", w.context("downCntx2", w.context("downCntx", "x")));
  auto [d0, s0] = w.res("resBlock1", c, true);
  auto [d1, s1] = w.res("resBlock2", d0, true);
  auto [d2, s2] = w.res("resBlock3", d1, true);
  auto [d3, s3] = w.res("resBlock4", d2, true);
  const std::string d5 = w.res("resBlock5", d3, false).first;
  std::string u = w.up("upBlock4", w.up("upBlock3", w.up("upBlock2", w.up("upBlock1", d5, s3), s2), s1), s0);
  w.line("return torch.conv2d(" + u + ", self.logits_weight, self.logits_bias, [1, 1], [0, 0], [1, 1], 1)");
  return w.src;
}

// ---------------------------------------------------------------- checkpoints

void writeCheckpoint(const std::filesystem::path& path, SalsaNext& net, const LidarModelConfig& config,
                     torch::optim::Optimizer* optimizer, const std::string& train_state_json) {
  torch::serialize::OutputArchive archive;
  archive.write("semfuse_checkpoint", c10::IValue(static_cast<int64_t>(1)));
  archive.write("config", c10::IValue(toJson(config)));
  torch::serialize::OutputArchive model;
  net->save(model);
  archive.write("model", model);
  if (optimizer) {
    torch::serialize::OutputArchive opt;
    optimizer->save(opt);
    archive.write("optimizer", opt);
  }
  if (!train_state_json.empty()) archive.write("train_state", c10::IValue(train_state_json));
  io::atomicWrite(path, [&](std::ostream& out) { archive.save_to(out); });
}

namespace {

torch::serialize::InputArchive openCheckpoint(const std::filesystem::path& path) {
  if (!std::filesystem::is_regular_file(path)) throw core::FileError(path, "no such file");
  torch::serialize::InputArchive archive;
  try {
    archive.load_from(path.string());
  } catch (const c10::Error& e) {
    throw core::FileError(path, std::string("not a readable LibTorch archive (truncated or another format): ") +
                                    e.what_without_backtrace());
  }
  c10::IValue tag;
  if (!archive.try_read("semfuse_checkpoint", tag) || !tag.isInt() || tag.toInt() != 1) {
    throw core::FileError(path, "a LibTorch archive but not a semfuse checkpoint (key 'semfuse_checkpoint' = 1 missing)");
  }
  return archive;
}

std::string readString(torch::serialize::InputArchive& archive, const std::string& key, const std::filesystem::path& path) {
  c10::IValue v;
  if (!archive.try_read(key, v) || !v.isString()) throw core::FileError(path, "checkpoint entry '" + key + "' missing");
  return v.toStringRef();
}

LidarModelConfig parseConfig(const std::string& json, const std::filesystem::path& path) {
  try {
    return lidarModelConfigFromJson(json);
  } catch (const std::invalid_argument& e) {
    throw core::FileError(path, e.what());
  }
}

}  // namespace

LidarModelConfig readCheckpointConfig(const std::filesystem::path& path) {
  auto archive = openCheckpoint(path);
  return parseConfig(readString(archive, "config", path), path);
}

void readCheckpoint(const std::filesystem::path& path, SalsaNext& net, torch::optim::Optimizer* optimizer,
                    std::string* train_state_json) {
  auto archive = openCheckpoint(path);
  try {
    torch::serialize::InputArchive model;
    if (!archive.try_read("model", model)) throw core::FileError(path, "checkpoint entry 'model' missing");
    net->load(model);
    if (optimizer) {
      torch::serialize::InputArchive opt;
      if (!archive.try_read("optimizer", opt)) throw core::FileError(path, "checkpoint has no optimiser state to resume from");
      optimizer->load(opt);
    }
  } catch (const c10::Error& e) {
    throw core::FileError(path, std::string("weights do not fit the network: ") + e.what_without_backtrace());
  }
  if (train_state_json) {
    c10::IValue v;
    *train_state_json = archive.try_read("train_state", v) && v.isString() ? v.toStringRef() : std::string();
  }
}

void initFromCheckpoint(const std::filesystem::path& init, const LidarModelConfig& config, SalsaNext& net) {
  const LidarModelConfig from = readCheckpointConfig(init);
  if (from.net.classes != config.net.classes || from.net.width != config.net.width) {
    throw core::FileError(init, "initial weights are of another network (classes " + std::to_string(from.net.classes) + ", width " +
                                    std::to_string(from.net.width) + " against " + std::to_string(config.net.classes) + ", " +
                                    std::to_string(config.net.width) + ")");
  }
  if (from.input.channels == config.input.channels) {
    readCheckpoint(init, net);
    return;
  }
  SalsaNext source(from.net);
  readCheckpoint(init, source);
  // Input channel k of the new network <- channel source_of[k] of the checkpoint (-1: none).
  std::vector<std::int64_t> source_of;
  for (const LidarChannel c : config.input.channels) {
    const auto it = std::find(from.input.channels.begin(), from.input.channels.end(), c);
    source_of.push_back(it == from.input.channels.end() ? -1 : it - from.input.channels.begin());
  }
  torch::NoGradGuard no_grad;
  const auto src_params = source->named_parameters(), src_buffers = source->named_buffers();
  const auto copyAll = [&](const torch::OrderedDict<std::string, torch::Tensor>& src, torch::OrderedDict<std::string, torch::Tensor> dst) {
    for (auto& item : dst) {
      const torch::Tensor* s = src.find(item.key());
      if (!s) throw core::FileError(init, "checkpoint lacks tensor '" + item.key() + "'");
      torch::Tensor& d = item.value();
      if (s->sizes() == d.sizes()) {
        d.copy_(*s);
        continue;
      }
      // Only the layers that read the input image differ: out x C_in x kh x kw.
      const bool input_layer = d.dim() == 4 && s->dim() == 4 && d.size(1) == config.net.in_channels &&
                               s->size(1) == from.net.in_channels && d.size(0) == s->size(0) && d.size(2) == s->size(2) &&
                               d.size(3) == s->size(3);
      if (!input_layer) throw core::FileError(init, "tensor '" + item.key() + "' has another shape than the network's");
      for (std::size_t k = 0; k < source_of.size(); ++k) {
        if (source_of[k] >= 0) d.select(1, static_cast<std::int64_t>(k)).copy_(s->select(1, source_of[k]));
      }
    }
  };
  copyAll(src_params, net->named_parameters());
  copyAll(src_buffers, net->named_buffers());
}

// ---------------------------------------------------------------- the segmenter

torch::Tensor inputTensor(const RangeInput& input) {
  return torch::from_blob(const_cast<float*>(input.data.data()), {1, input.channels, input.height, input.width},
                          torch::kFloat32);
}

torch::Tensor LidarSegmenter::Impl::run(const torch::Tensor& batch) const {
  c10::InferenceMode guard;
  // Channels-last: LibTorch 1.13 convolves a batch of one in NHWC memory far faster than in
  // NCHW (bench_lidar's BM_ForwardLayout at 512x64, 2 threads: width 0.25 14 ms instead of
  // 23, width 0.5 32 instead of 43; docs/lidar.md, "Speed"); every later layer keeps the
  // layout. Only the input is converted: the weights stay NCHW, as training shares them.
  const torch::Tensor x = batch.contiguous(at::MemoryFormat::ChannelsLast);
  if (script) return script->forward({x}).toTensor();
  return net->forward(x);
}

LidarSegmenter::LidarSegmenter(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
LidarSegmenter::LidarSegmenter(LidarSegmenter&&) noexcept = default;
LidarSegmenter& LidarSegmenter::operator=(LidarSegmenter&&) noexcept = default;
LidarSegmenter::~LidarSegmenter() = default;

LidarSegmenter LidarSegmenter::create(const LidarModelConfig& config, std::uint64_t seed) {
  config.validate();
  torch::manual_seed(seed);
  auto impl = std::make_unique<Impl>(config);
  impl->net = SalsaNext(config.net);
  impl->net->eval();
  return LidarSegmenter(std::move(impl));
}

LidarSegmenter LidarSegmenter::createFrom(const LidarModelConfig& config, const std::filesystem::path& init, std::uint64_t seed) {
  LidarSegmenter s = create(config, seed);
  initFromCheckpoint(init, config, s.impl_->net);
  s.impl_->net->eval();
  return s;
}

LidarSegmenter loadLidarNetwork(const std::filesystem::path& path, const geometry::SphericalProjectionConfig* sensor,
                                const std::filesystem::path& norm_file, const std::string& adapt) {
  configureTorchRuntime(0);
  LidarSegmenter seg = LidarSegmenter::load(path);
  RangeInputConfig in = seg.config().input;
  if (sensor) in = in.forSensor(*sensor);
  if (!norm_file.empty()) in.norm = adaptNorm(in, readNormYaml(norm_file), parseLidarChannels(adapt));
  seg.setInput(in);
  return seg;
}

LidarSegmenter LidarSegmenter::load(const std::filesystem::path& path) {
  if (!std::filesystem::is_regular_file(path)) throw core::FileError(path, "no such file");
  // A TorchScript file is a zip archive with a code/ folder; a checkpoint is a zip archive
  // with the keys above. torch::jit::load tells them apart.
  torch::jit::Module script;
  bool is_script = false;
  try {
    script = torch::jit::load(path.string());
    is_script = script.hasattr("semfuse_config") || script.find_method("forward").has_value();
  } catch (const c10::Error&) {
    is_script = false;
  }
  if (!is_script) {
    auto impl = std::make_unique<Impl>(readCheckpointConfig(path));
    impl->net = SalsaNext(impl->config.net);
    readCheckpoint(path, impl->net);
    impl->net->eval();
    return LidarSegmenter(std::move(impl));
  }
  if (!script.hasattr("semfuse_config")) {
    throw core::FileError(path, "TorchScript module without the string attribute 'semfuse_config' (the network and "
                                "input configuration as JSON; see docs/lidar.md)");
  }
  auto impl = std::make_unique<Impl>(parseConfig(script.attr("semfuse_config").toStringRef(), path));
  script.eval();
  impl->script = std::move(script);
  return LidarSegmenter(std::move(impl));
}

const LidarModelConfig& LidarSegmenter::config() const { return impl_->config; }
const RangeImagePipeline& LidarSegmenter::pipeline() const { return impl_->pipeline; }
void LidarSegmenter::setInput(const RangeInputConfig& input) {
  LidarModelConfig c = impl_->config;
  if (input.channels != c.input.channels) {
    throw std::invalid_argument("LidarSegmenter::setInput: the network was trained on other input channels");
  }
  c.input = input;
  c.validate();
  impl_->pipeline = RangeImagePipeline(c.input);
  impl_->config = std::move(c);
}

void LidarSegmenter::setTemperature(double temperature) {
  LidarModelConfig c = impl_->config;
  c.temperature = temperature;
  c.validate();
  impl_->config = std::move(c);
}

bool LidarSegmenter::isTorchScript() const { return impl_->script.has_value(); }

std::size_t LidarSegmenter::numParameters() const {
  std::size_t n = 0;
  if (impl_->script) {
    for (const auto& p : impl_->script->parameters()) n += static_cast<std::size_t>(p.numel());
  } else {
    for (const auto& p : impl_->net->parameters()) n += static_cast<std::size_t>(p.numel());
  }
  return n;
}

std::vector<float> LidarSegmenter::forward(const RangeInput& input) const {
  const auto& cfg = impl_->config;
  const int w = impl_->pipeline.width(), h = impl_->pipeline.height();
  if (input.channels != cfg.net.in_channels || input.width != w || input.height != h ||
      input.data.size() != static_cast<std::size_t>(input.channels) * w * h) {
    throw std::invalid_argument("LidarSegmenter: input " + std::to_string(input.channels) + " x " +
                                std::to_string(input.height) + " x " + std::to_string(input.width) + ", the model takes " +
                                std::to_string(cfg.net.in_channels) + " x " + std::to_string(h) + " x " + std::to_string(w));
  }
  const torch::Tensor out = impl_->run(inputTensor(input)).contiguous();
  if (out.dim() != 4 || out.size(1) != cfg.net.classes || out.size(2) != h || out.size(3) != w) {
    std::ostringstream s;
    s << "LidarSegmenter: the network returned shape " << out.sizes() << ", expected 1 x " << cfg.net.classes << " x "
      << h << " x " << w;
    throw std::runtime_error(s.str());
  }
  return std::vector<float>(out.data_ptr<float>(), out.data_ptr<float>() + out.numel());
}

LidarSegmentStats LidarSegmenter::segment(core::PointCloud& cloud, const KnnConfig& knn, int views,
                                          std::vector<bool>* with_pixel) const {
  if (views != 1 && views != 2 && views != 4) {
    throw std::invalid_argument("LidarSegmenter::segment: views must be 1, 2 or 4, not " + std::to_string(views));
  }
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  const std::size_t C = static_cast<std::size_t>(impl_->config.net.classes);
  LidarSegmentStats st;
  st.points = cloud.size();
  std::vector<float> sum;  // the views' summed probabilities, per point and class
  for (int v = 0; v < views; ++v) {
    // View v mirrors y for bit 0 and x for bit 1: the flips of the training's augmentation
    // (learning::augment), so each view is a scan the network has learnt to read.
    const float sy = (v & 1) ? -1.0f : 1.0f, sx = (v & 2) ? -1.0f : 1.0f;
    core::PointCloud mirrored;
    if (v > 0) {
      mirrored = cloud;
      for (auto& p : mirrored.positions) p.x() *= sx, p.y() *= sy;
    }
    core::PointCloud& view = v > 0 ? mirrored : cloud;
    const RangeInput input = impl_->pipeline.prepare(view);
    const auto p1 = Clock::now();
    std::vector<float> logits = forward(input);
    if (impl_->config.temperature != 1.0) {
      // softmax(z / T): the calibrated distribution (LidarModelConfig::temperature).
      const float inv = static_cast<float>(1.0 / impl_->config.temperature);
      for (float& z : logits) z *= inv;
    }
    st.forward_ms += std::chrono::duration<double, std::milli>(Clock::now() - p1).count();
    const std::size_t without = impl_->pipeline.backProject(input, logits, C, view, knn);
    if (v == 0) {
      st.without_pixel = without;
      if (with_pixel) {
        with_pixel->resize(cloud.size());
        for (std::size_t i = 0; i < cloud.size(); ++i) (*with_pixel)[i] = input.image.point_pixel[i].u >= 0;
      }
    }
    if (views == 1) break;
    if (sum.empty()) sum.assign(cloud.size() * C, 0.0f);
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      const float* lp = view.logProbs(i);
      for (std::size_t c = 0; c < C; ++c) sum[i * C + c] += std::exp(lp[c]);
    }
  }
  if (views > 1) {
    const float inv = 1.0f / static_cast<float>(views);
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      float* lp = cloud.logProbs(i);
      for (std::size_t c = 0; c < C; ++c) lp[c] = std::log(sum[i * C + c] * inv);
    }
  }
  st.total_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  return st;
}

void LidarSegmenter::save(const std::filesystem::path& path) const {
  if (impl_->script) throw std::logic_error("LidarSegmenter::save: a TorchScript model has no semfuse checkpoint form");
  writeCheckpoint(path, impl_->net, impl_->config);
}

void LidarSegmenter::exportTorchScript(const std::filesystem::path& path) const {
  if (impl_->script) throw std::logic_error("LidarSegmenter::exportTorchScript: the model is TorchScript already");
  torch::jit::Module m("SalsaNext");
  for (const auto& p : impl_->net->named_parameters()) {
    std::string name = p.key();
    std::replace(name.begin(), name.end(), '.', '_');
    m.register_parameter(name, p.value().detach().clone(), false);
  }
  for (const auto& b : impl_->net->named_buffers()) {
    if (b.key().find("num_batches_tracked") != std::string::npos) continue;
    std::string name = b.key();
    std::replace(name.begin(), name.end(), '.', '_');
    m.register_buffer(name, b.value().detach().clone());
  }
  m.register_attribute("semfuse_config", c10::StringType::get(), c10::IValue(toJson(impl_->config)));
  m.define(salsaNextTorchScriptSource(impl_->config.net));
  m.eval();
  io::atomicWrite(path, [&](std::ostream& out) { m.save(out); });
}

// ---------------------------------------------------------------- image networks on LibTorch

namespace {

cv::Mat toMat(const torch::Tensor& t) {
  const torch::Tensor c = t.to(torch::kFloat32).contiguous();
  std::vector<int> sizes(c.sizes().begin(), c.sizes().end());
  cv::Mat m(static_cast<int>(sizes.size()), sizes.data(), CV_32F);
  std::memcpy(m.ptr<float>(), c.data_ptr<float>(), static_cast<std::size_t>(c.numel()) * sizeof(float));
  return m;
}

class TorchScriptBackend : public InferenceBackend {
 public:
  explicit TorchScriptBackend(const std::filesystem::path& path) : path_(path) {
    if (!std::filesystem::is_regular_file(path)) throw core::FileError(path, "no such model file");
    try {
      module_ = torch::jit::load(path.string());
    } catch (const c10::Error& e) {
      throw core::FileError(path, std::string("not a readable TorchScript module: ") + e.what_without_backtrace());
    }
    module_.eval();
  }

  std::vector<cv::Mat> forward(const cv::Mat& blob) override {
    if (blob.dims != 4 || blob.type() != CV_32F) throw std::invalid_argument(path_.string() + ": the input must be a 4-D float blob");
    const torch::Tensor x = torch::from_blob(const_cast<float*>(blob.ptr<float>()), {blob.size[0], blob.size[1], blob.size[2], blob.size[3]},
                                             torch::kFloat32);
    c10::InferenceMode guard;
    c10::IValue out;
    try {
      out = module_.forward({x});
    } catch (const c10::Error& e) {
      throw std::invalid_argument(path_.string() + ": inference failed: " + e.what_without_backtrace());
    }
    std::vector<cv::Mat> outs;
    if (out.isTensor()) {
      outs.push_back(toMat(out.toTensor()));
    } else if (out.isTuple()) {
      for (const auto& v : out.toTuple()->elements()) outs.push_back(toMat(v.toTensor()));
    } else {
      throw std::invalid_argument(path_.string() + ": the module returns neither a tensor nor a tuple of tensors");
    }
    return outs;
  }

  std::string describe() const override { return "LibTorch (TorchScript) " + path_.string(); }

 private:
  std::filesystem::path path_;
  torch::jit::Module module_;
};

}  // namespace

std::unique_ptr<InferenceBackend> openTorchScriptBackend(const std::filesystem::path& path) {
  return std::make_unique<TorchScriptBackend>(path);
}

}  // namespace semfuse::perception

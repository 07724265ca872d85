// Training of the LiDAR network: the one translation unit of learning that compiles LibTorch.
#include "semfuse/learning/trainer.hpp"

#include <chrono>
#include <cmath>
#include <nlohmann/json.hpp>
#include <numeric>
#include <sstream>
#include <stdexcept>

#include "semfuse/core/error.hpp"
#include "semfuse/core/logging.hpp"
#include "semfuse/io/file_util.hpp"
#include "semfuse/perception/salsanext.hpp"

namespace semfuse::learning {

using perception::SalsaNext;

void TrainConfig::validate() const {
  auto bad = [](const std::string& f, const std::string& why) { throw std::invalid_argument("TrainConfig." + f + ": " + why); };
  model.validate();
  augment.validate();
  if (epochs < 1) bad("epochs", "at least 1");
  if (batch_size < 1) bad("batch_size", "at least 1");
  if (accumulate < 1) bad("accumulate", "at least 1");
  if (batch_size * accumulate > 64) bad("accumulate", "batch_size x accumulate must be at most 64");
  if (optimizer != "adam" && optimizer != "sgd") bad("optimizer", "'" + optimizer + "' is not adam or sgd");
  if (!(learning_rate > 0)) bad("learning_rate", "must be positive");
  if (!(momentum >= 0 && momentum < 1)) bad("momentum", "must be in [0, 1)");
  if (!(weight_decay >= 0)) bad("weight_decay", "must be non-negative");
  if (!(warmup_epochs >= 0)) bad("warmup_epochs", "must be non-negative");
  if (!(min_lr_ratio >= 0 && min_lr_ratio <= 1)) bad("min_lr_ratio", "must be in [0, 1]");
  if (!(class_weight_epsilon > 0)) bad("class_weight_epsilon", "must be positive");
  if (!(lovasz_weight >= 0)) bad("lovasz_weight", "must be non-negative");
  if (stop_after_epoch < 0) bad("stop_after_epoch", "must be non-negative");
}

namespace {

// ---------------------------------------------------------------- losses

/// Gradient of the Lovász extension of the Jaccard loss w.r.t. sorted errors (Berman et al.
/// 2018, Alg. 1): J(i) = 1 - (G - cumsum(gt)_i) / (G + cumsum(1 - gt)_i), differenced.
torch::Tensor lovaszGrad(const torch::Tensor& gt_sorted) {
  const torch::Tensor gts = gt_sorted.sum();
  const torch::Tensor inter = gts - gt_sorted.cumsum(0);
  const torch::Tensor uni = gts + (1.0 - gt_sorted).cumsum(0);
  torch::Tensor jac = 1.0 - inter / uni;
  if (jac.size(0) > 1) jac = torch::cat({jac.slice(0, 0, 1), jac.slice(0, 1) - jac.slice(0, 0, -1)});
  return jac;
}

/// Lovász-softmax over the classes present in `labels`: probabilities P x C, labels P
/// (every label valid).
torch::Tensor lovaszLoss(const torch::Tensor& probs, const torch::Tensor& labels) {
  const int64_t classes = probs.size(1);
  const torch::Tensor counts = torch::bincount(labels, {}, classes);
  std::vector<torch::Tensor> losses;
  for (int64_t c = 0; c < classes; ++c) {
    if (counts[c].item<int64_t>() == 0) continue;
    const torch::Tensor fg = (labels == c).to(torch::kFloat32);
    const torch::Tensor errors = (fg - probs.select(1, c)).abs();
    const auto sorted = torch::sort(errors, 0, /*descending=*/true);
    losses.push_back(torch::dot(std::get<0>(sorted), lovaszGrad(fg.index_select(0, std::get<1>(sorted)))));
  }
  if (losses.empty()) return probs.sum() * 0.0;
  return torch::stack(losses).mean();
}

struct Losses {
  torch::Tensor total, wce, lovasz;
  bool valid = false;  ///< the batch has labelled pixels
};

/// loss = weighted NLL of the log-soft-max (SalsaNext's wCE) + w_L * Lovász-softmax.
Losses computeLosses(const torch::Tensor& logits, const torch::Tensor& labels, const torch::Tensor& class_weights,
                     double lovasz_weight) {
  Losses l;
  const torch::Tensor valid = labels >= 0;
  if (valid.sum().item<int64_t>() == 0) return l;
  const torch::Tensor logp = torch::log_softmax(logits, 1);
  l.wce = torch::nll_loss2d(logp, labels, class_weights, at::Reduction::Mean, -1);
  const int64_t c = logits.size(1);
  const torch::Tensor flat_probs = logp.exp().permute({0, 2, 3, 1}).reshape({-1, c});
  const torch::Tensor flat_labels = labels.reshape({-1});
  const torch::Tensor idx = valid.reshape({-1}).nonzero().squeeze(1);
  l.lovasz = lovasz_weight > 0 ? lovaszLoss(flat_probs.index_select(0, idx), flat_labels.index_select(0, idx))
                               : torch::zeros({}, logits.options());
  l.total = l.wce + lovasz_weight * l.lovasz;
  l.valid = true;
  return l;
}

// ---------------------------------------------------------------- batches

struct Batch {
  torch::Tensor x, y;
};

Batch makeBatch(const ScanDataset& set, const std::vector<std::size_t>& order, std::size_t begin, std::size_t end,
                const perception::RangeImagePipeline& pipeline, const AugmentConfig& aug, bool augmenting,
                std::mt19937_64& rng) {
  const int C = static_cast<int>(pipeline.config().channels.size()), H = pipeline.height(), W = pipeline.width();
  const auto n = static_cast<int64_t>(end - begin);
  Batch b{torch::empty({n, C, H, W}, torch::kFloat32), torch::empty({n, H, W}, torch::kInt64)};
  for (std::size_t k = begin; k < end; ++k) {
    const core::PointCloud& scan = set[order[k]].cloud;
    const TrainingSample s = augmenting ? makeSample(augment(scan, aug, rng), pipeline) : makeSample(scan, pipeline);
    const auto j = static_cast<int64_t>(k - begin);
    std::copy(s.input.data.begin(), s.input.data.end(), b.x[j].data_ptr<float>());
    std::copy(s.labels.begin(), s.labels.end(), b.y[j].data_ptr<int64_t>());
  }
  return b;
}

torch::Tensor classWeights(const ScanDataset& set, std::size_t classes, double eps) {
  const auto f = set.classFrequencies();
  torch::Tensor w = torch::empty({static_cast<int64_t>(classes)}, torch::kFloat32);
  for (std::size_t c = 0; c < classes; ++c) w[static_cast<int64_t>(c)] = static_cast<float>(1.0 / ((c < f.size() ? f[c] : 0.0) + eps));
  return w;
}

std::unique_ptr<torch::optim::Optimizer> makeOptimizer(const TrainConfig& cfg, SalsaNext& net) {
  if (cfg.optimizer == "sgd") {
    return std::make_unique<torch::optim::SGD>(
        net->parameters(), torch::optim::SGDOptions(cfg.learning_rate).momentum(cfg.momentum).weight_decay(cfg.weight_decay));
  }
  return std::make_unique<torch::optim::Adam>(
      net->parameters(),
      torch::optim::AdamOptions(cfg.learning_rate).betas({cfg.momentum, 0.999}).weight_decay(cfg.weight_decay));
}

/// Linear warm-up, then cosine decay to min_lr_ratio * peak.
double scheduledRate(const TrainConfig& cfg, std::int64_t step, std::int64_t steps_per_epoch) {
  const double warm = cfg.warmup_epochs * static_cast<double>(steps_per_epoch);
  const double total = static_cast<double>(cfg.epochs) * static_cast<double>(steps_per_epoch);
  const double s = static_cast<double>(step);
  if (s < warm) return cfg.learning_rate * (s + 1.0) / warm;
  const double t = total > warm ? std::min(1.0, (s - warm) / (total - warm)) : 1.0;
  const double lo = cfg.min_lr_ratio * cfg.learning_rate;
  return lo + (cfg.learning_rate - lo) * 0.5 * (1.0 + std::cos(M_PI * t));
}

void setRate(torch::optim::Optimizer& opt, double lr) {
  for (auto& g : opt.param_groups()) g.options().set_lr(lr);
}

// ---------------------------------------------------------------- log and state

nlohmann::json recordJson(const EpochRecord& r) {
  nlohmann::json j = {{"epoch", r.epoch}, {"steps", r.steps}, {"lr", r.learning_rate}, {"loss", r.loss},
                      {"wce", r.wce},     {"lovasz", r.lovasz}, {"seconds", r.seconds}};
  if (r.val_miou) j["val_miou"] = *r.val_miou;
  if (r.val_accuracy) j["val_accuracy"] = *r.val_accuracy;
  return j;
}

EpochRecord recordFromJson(const nlohmann::json& j) {
  EpochRecord r;
  r.epoch = j.at("epoch").get<int>();
  r.steps = j.at("steps").get<std::int64_t>();
  r.learning_rate = j.at("lr").get<double>();
  r.loss = j.at("loss").get<double>();
  r.wce = j.at("wce").get<double>();
  r.lovasz = j.at("lovasz").get<double>();
  r.seconds = j.at("seconds").get<double>();
  if (j.contains("val_miou")) r.val_miou = j.at("val_miou").get<double>();
  if (j.contains("val_accuracy")) r.val_accuracy = j.at("val_accuracy").get<double>();
  return r;
}

void writeLog(const std::filesystem::path& path, const std::vector<EpochRecord>& records) {
  std::ostringstream s;
  s << "epoch,steps,lr,loss,wce,lovasz,val_miou,val_accuracy,seconds\n";
  for (const auto& r : records) {
    s << r.epoch << ',' << r.steps << ',' << r.learning_rate << ',' << r.loss << ',' << r.wce << ',' << r.lovasz << ','
      << (r.val_miou ? std::to_string(*r.val_miou) : "") << ',' << (r.val_accuracy ? std::to_string(*r.val_accuracy) : "")
      << ',' << r.seconds << '\n';
  }
  io::atomicWriteText(path, s.str());
}

perception::LidarSegmenter sharedSegmenter(const perception::LidarModelConfig& cfg, SalsaNext& net) {
  auto impl = std::make_unique<perception::LidarSegmenter::Impl>(cfg);
  impl->net = net;  // a module holder: shares the weights being trained
  return perception::LidarSegmenter(std::move(impl));
}

}  // namespace

// ---------------------------------------------------------------- public

double lovaszSoftmax(const std::vector<float>& probs, const std::vector<std::int64_t>& labels, std::size_t classes) {
  if (probs.size() != labels.size() * classes) throw std::invalid_argument("lovaszSoftmax: sizes do not match");
  torch::Tensor p = torch::from_blob(const_cast<float*>(probs.data()),
                                     {static_cast<int64_t>(labels.size()), static_cast<int64_t>(classes)}, torch::kFloat32);
  torch::Tensor l = torch::from_blob(const_cast<std::int64_t*>(labels.data()), {static_cast<int64_t>(labels.size())}, torch::kInt64);
  const torch::Tensor idx = (l >= 0).nonzero().squeeze(1);
  return lovaszLoss(p.index_select(0, idx), l.index_select(0, idx)).item<double>();
}

eval::ConfusionMatrix evaluateSegmenter(const perception::LidarSegmenter& seg, const ScanDataset& set,
                                        const perception::KnnConfig& knn,
                                        const std::function<void(std::size_t, std::size_t)>& progress, int views) {
  const std::size_t classes = static_cast<std::size_t>(seg.config().net.classes);
  if (set.numClasses() != classes) {
    throw std::invalid_argument("evaluateSegmenter: the model has " + std::to_string(classes) + " classes, the set " +
                                std::to_string(set.numClasses()));
  }
  eval::ConfusionMatrix cm(classes);
  for (std::size_t s = 0; s < set.size(); ++s) {
    core::PointCloud cloud = set[s].cloud;
    std::vector<bool> with_pixel;
    seg.segment(cloud, knn, views, &with_pixel);
    const auto pred = cloud.argmaxLabels();
    for (std::size_t i = 0; i < cloud.size(); ++i) cm.add(cloud.labels[i], with_pixel[i] ? pred[i] : core::kUnknownClass);
    if (progress) progress(s + 1, set.size());
  }
  return cm;
}

StepLosses trainStepProbe(const TrainConfig& cfg, const ScanDataset& set, int steps) {
  cfg.validate();
  perception::configureTorchRuntime(cfg.threads);
  torch::manual_seed(cfg.seed);
  SalsaNext net(cfg.model.net);
  net->train();
  const perception::RangeImagePipeline pipeline(cfg.model.input);
  std::vector<std::size_t> order(set.size());
  std::iota(order.begin(), order.end(), 0);
  std::mt19937_64 rng(cfg.seed);
  const Batch b = makeBatch(set, order, 0, std::min<std::size_t>(set.size(), static_cast<std::size_t>(cfg.batch_size)),
                            pipeline, cfg.augment, false, rng);
  const torch::Tensor w = classWeights(set, static_cast<std::size_t>(cfg.model.net.classes), cfg.class_weight_epsilon);
  auto opt = makeOptimizer(cfg, net);
  StepLosses out;
  for (int i = 0; i <= steps; ++i) {
    opt->zero_grad();
    const Losses l = computeLosses(net->forward(b.x), b.y, w, cfg.lovasz_weight);
    if (!l.valid) throw std::invalid_argument("trainStepProbe: the batch has no labelled pixel");
    if (i == 0) out.before = l.total.item<double>();
    if (i == steps) {
      out.after = l.total.item<double>();
      break;
    }
    l.total.backward();
    opt->step();
  }
  return out;
}

BatchNormAdaptation adaptBatchNorm(const std::filesystem::path& model, const ScanDataset& scans, const std::filesystem::path& out,
                                   const perception::RangeInputConfig* input, int threads,
                                   const std::function<void(std::size_t, std::size_t)>& progress) {
  if (scans.empty()) throw std::invalid_argument("adaptBatchNorm: no scans to adapt on");
  perception::LidarModelConfig cfg = perception::readCheckpointConfig(model);
  if (input) cfg.input = *input;
  if (scans.numClasses() != static_cast<std::size_t>(cfg.net.classes)) {
    throw std::invalid_argument("adaptBatchNorm: " + model.string() + " has " + std::to_string(cfg.net.classes) +
                                " classes, the scans' label space " + std::to_string(scans.numClasses()));
  }
  perception::configureTorchRuntime(threads);
  SalsaNext net(cfg.net);
  perception::readCheckpoint(model, net);
  // Training mode makes BatchNorm normalise by each batch's statistics and fold them into
  // its running ones; without a momentum it keeps their cumulative mean. Dropout stays off.
  net->train();
  struct Layer {
    torch::nn::BatchNorm2dImpl* bn;
    torch::Tensor mean, var;
    c10::optional<double> momentum;
  };
  std::vector<Layer> layers;
  for (const auto& m : net->modules(/*include_self=*/false)) {
    if (auto* bn = m->as<torch::nn::BatchNorm2d>()) {
      layers.push_back({bn, bn->running_mean.clone(), bn->running_var.clone(), bn->options.momentum()});
      bn->reset_running_stats();
      bn->options.momentum(c10::nullopt);
    } else if (auto* d = m->as<torch::nn::Dropout2d>()) {
      d->eval();
    }
  }
  if (layers.empty()) throw core::FileError(model, "the network has no BatchNorm layer to adapt");
  // The input the network gets at inference on these scans (loadLidarNetwork): its rows and
  // columns set to their sensor's when the set names one.
  const perception::RangeImagePipeline pipeline(scans.sensorProjection() ? cfg.input.forSensor(*scans.sensorProjection()) : cfg.input);
  {
    torch::NoGradGuard no_grad;
    for (std::size_t s = 0; s < scans.size(); ++s) {
      TrainingSample sample = makeSample(scans[s].cloud, pipeline);
      net->forward(perception::inputTensor(sample.input));
      if (progress) progress(s + 1, scans.size());
    }
  }
  BatchNormAdaptation r;
  r.scans = scans.size();
  r.layers = layers.size();
  for (Layer& l : layers) {
    const torch::Tensor sd = (l.var + l.bn->options.eps()).sqrt();
    r.mean_shift += ((l.bn->running_mean - l.mean).abs() / sd).mean().item<double>() / static_cast<double>(layers.size());
    r.std_ratio += ((l.bn->running_var + l.bn->options.eps()).sqrt() / sd).mean().item<double>() / static_cast<double>(layers.size());
    l.bn->options.momentum(l.momentum);
  }
  net->eval();
  perception::writeCheckpoint(out, net, cfg);
  return r;
}

namespace {

/// Where a run starts: a resumed run's weights, optimizer state, epochs so far and step
/// (returns the first epoch to train), or the fine-tuning start's weights (epoch 1).
int startTraining(const TrainConfig& cfg, SalsaNext& net, torch::optim::Optimizer& opt, TrainResult& result, std::int64_t& step) {
  if (cfg.resume.empty()) {
    if (!cfg.init_weights.empty()) perception::initFromCheckpoint(cfg.init_weights, cfg.model, net);
    return 1;
  }
  const perception::LidarModelConfig saved = perception::readCheckpointConfig(cfg.resume);
  if (toJson(saved) != toJson(cfg.model)) {
    throw core::FileError(cfg.resume, "checkpoint was trained with another network or input configuration");
  }
  std::string state;
  perception::readCheckpoint(cfg.resume, net, &opt, &state);
  try {
    const auto j = nlohmann::json::parse(state);
    for (const auto& r : j.at("records")) result.epochs.push_back(recordFromJson(r));
    step = j.at("steps").get<std::int64_t>();
    result.best_epoch = j.at("best_epoch").get<int>();
    result.best_val_miou = j.at("best_val_miou").get<double>();
  } catch (const nlohmann::json::exception& e) {
    throw core::FileError(cfg.resume, std::string("training state unreadable (not a last.pt?): ") + e.what());
  }
  const int first_epoch = static_cast<int>(result.epochs.size()) + 1;
  core::logInfo("resuming " + cfg.resume.string() + " after epoch " + std::to_string(first_epoch - 1));
  return first_epoch;
}

}  // namespace

TrainResult train(const TrainConfig& cfg, const ScanDataset& train_set, const ScanDataset* val_set,
                  const std::function<void(const TrainProgress&)>& progress) {
  cfg.validate();
  if (train_set.empty()) throw std::invalid_argument("train: the training set is empty");
  const auto classes = static_cast<std::size_t>(cfg.model.net.classes);
  if (train_set.numClasses() != classes) {
    throw std::invalid_argument("train: the network has " + std::to_string(classes) + " classes, the training set's label space " +
                                std::to_string(train_set.numClasses()));
  }
  if (cfg.out_dir.empty()) throw std::invalid_argument("TrainConfig.out_dir: required");
  std::filesystem::create_directories(cfg.out_dir);
  perception::configureTorchRuntime(cfg.threads);

  torch::manual_seed(cfg.seed);
  SalsaNext net(cfg.model.net);
  auto opt = makeOptimizer(cfg, net);
  const perception::RangeImagePipeline pipeline(cfg.model.input);
  const torch::Tensor weights = classWeights(train_set, classes, cfg.class_weight_epsilon);

  TrainResult result;
  std::int64_t step = 0;
  const int first_epoch = startTraining(cfg, net, *opt, result, step);

  const std::size_t n = train_set.draws().size();
  const std::size_t per_pass = static_cast<std::size_t>(cfg.batch_size);
  const std::size_t passes = (n + per_pass - 1) / per_pass;
  const auto steps_per_epoch = static_cast<std::int64_t>((passes + cfg.accumulate - 1) / cfg.accumulate);

  const int last_epoch = cfg.stop_after_epoch > 0 ? std::min(cfg.epochs, cfg.stop_after_epoch) : cfg.epochs;
  for (int epoch = first_epoch; epoch <= last_epoch; ++epoch) {
    const auto t0 = std::chrono::steady_clock::now();
    // Seeds per epoch, so a resumed run draws what the uninterrupted one would have.
    torch::manual_seed(cfg.seed * 1000003ULL + static_cast<std::uint64_t>(epoch));
    std::mt19937_64 rng(cfg.seed * 7919ULL + static_cast<std::uint64_t>(epoch));
    std::vector<std::size_t> order = train_set.draws();
    std::shuffle(order.begin(), order.end(), rng);

    net->train();
    opt->zero_grad();
    double sum_loss = 0, sum_wce = 0, sum_lovasz = 0;
    std::size_t counted = 0, skipped = 0;
    for (std::size_t pass = 0; pass < passes; ++pass) {
      const std::size_t begin = pass * per_pass, end = std::min(n, begin + per_pass);
      const Batch b = makeBatch(train_set, order, begin, end, pipeline, cfg.augment, true, rng);
      const Losses l = computeLosses(net->forward(b.x), b.y, weights, cfg.lovasz_weight);
      if (l.valid) {
        (l.total / static_cast<double>(cfg.accumulate)).backward();
        sum_loss += l.total.item<double>();
        sum_wce += l.wce.item<double>();
        sum_lovasz += l.lovasz.item<double>();
        ++counted;
      } else {
        ++skipped;
      }
      if ((pass + 1) % static_cast<std::size_t>(cfg.accumulate) == 0 || pass + 1 == passes) {
        setRate(*opt, scheduledRate(cfg, step, steps_per_epoch));
        opt->step();
        opt->zero_grad();
        ++step;
      }
      if (progress) progress({epoch, cfg.epochs, end, n, counted ? sum_loss / counted : 0.0});
    }
    if (skipped) core::logWarn("epoch " + std::to_string(epoch) + ": " + std::to_string(skipped) + " batches without labelled pixels skipped");

    EpochRecord rec;
    rec.epoch = epoch;
    rec.steps = step;
    rec.learning_rate = scheduledRate(cfg, step, steps_per_epoch);
    rec.loss = counted ? sum_loss / counted : 0.0;
    rec.wce = counted ? sum_wce / counted : 0.0;
    rec.lovasz = counted ? sum_lovasz / counted : 0.0;
    bool best = !val_set;
    if (val_set && !val_set->empty()) {
      net->eval();
      const eval::ConfusionMatrix cm = evaluateSegmenter(sharedSegmenter(cfg.model, net), *val_set);
      rec.val_miou = cm.meanIou();
      rec.val_accuracy = cm.accuracy();
      best = *rec.val_miou > result.best_val_miou || result.best_epoch == 0;
    }
    rec.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    result.epochs.push_back(rec);
    if (best) {
      result.best_epoch = epoch;
      result.best_val_miou = rec.val_miou.value_or(0.0);
      net->eval();
      perception::writeCheckpoint(cfg.out_dir / "best.pt", net, cfg.model);
    }
    nlohmann::json state = {{"steps", step}, {"best_epoch", result.best_epoch}, {"best_val_miou", result.best_val_miou}};
    state["records"] = nlohmann::json::array();
    for (const auto& r : result.epochs) state["records"].push_back(recordJson(r));
    perception::writeCheckpoint(cfg.out_dir / "last.pt", net, cfg.model, opt.get(), state.dump());
    writeLog(cfg.out_dir / "train_log.csv", result.epochs);
    std::ostringstream msg;
    msg << "epoch " << epoch << "/" << cfg.epochs << ": loss " << rec.loss << " (wCE " << rec.wce << ", Lovasz "
        << rec.lovasz << "), lr " << rec.learning_rate;
    if (rec.val_miou) msg << ", val mIoU " << 100.0 * *rec.val_miou << " %";
    msg << ", " << rec.seconds << " s";
    core::logInfo(msg.str());
  }
  return result;
}

}  // namespace semfuse::learning

#include "semfuse/io/columns.hpp"

#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <optional>

#include "semfuse/core/error.hpp"
#include "semfuse/core/log_prob.hpp"
#include "semfuse/io/file_util.hpp"

namespace semfuse::io {

using core::FileError;

std::size_t scalarSize(ScalarType type) {
  switch (type) {
    case ScalarType::kInt8:
    case ScalarType::kUInt8: return 1;
    case ScalarType::kInt16:
    case ScalarType::kUInt16: return 2;
    case ScalarType::kInt32:
    case ScalarType::kUInt32:
    case ScalarType::kFloat32: return 4;
    case ScalarType::kFloat64: return 8;
  }
  return 0;
}

namespace {
template <typename T>
T load(const char* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return v;
}
template <typename T>
void store(double value, char* p) {
  const T v = static_cast<T>(value);
  std::memcpy(p, &v, sizeof(T));
}
}  // namespace

double readScalar(ScalarType type, const char* p) {
  switch (type) {
    case ScalarType::kInt8: return load<std::int8_t>(p);
    case ScalarType::kUInt8: return load<std::uint8_t>(p);
    case ScalarType::kInt16: return load<std::int16_t>(p);
    case ScalarType::kUInt16: return load<std::uint16_t>(p);
    case ScalarType::kInt32: return load<std::int32_t>(p);
    case ScalarType::kUInt32: return load<std::uint32_t>(p);
    case ScalarType::kFloat32: return load<float>(p);
    case ScalarType::kFloat64: return load<double>(p);
  }
  return 0.0;
}

void writeScalar(ScalarType type, double value, char* p) {
  switch (type) {
    case ScalarType::kInt8: store<std::int8_t>(value, p); break;
    case ScalarType::kUInt8: store<std::uint8_t>(value, p); break;
    case ScalarType::kInt16: store<std::int16_t>(value, p); break;
    case ScalarType::kUInt16: store<std::uint16_t>(value, p); break;
    case ScalarType::kInt32: store<std::int32_t>(value, p); break;
    case ScalarType::kUInt32: store<std::uint32_t>(value, p); break;
    case ScalarType::kFloat32: store<float>(value, p); break;
    case ScalarType::kFloat64: store<double>(value, p); break;
  }
}

std::vector<Column> columnsFromCloud(const core::PointCloud& cloud, const core::LabelSpace* space,
                                     const CloudColumnsOptions& options) {
  cloud.validate();
  const std::size_t n = cloud.size();
  std::vector<Column> cols;
  auto add = [&](const std::string& name, ScalarType type) -> std::vector<double>& {
    cols.push_back({name, type, std::vector<double>(n)});
    return cols.back().values;
  };
  for (int axis = 0; axis < 3; ++axis) {
    auto& v = add(std::string(1, "xyz"[axis]), ScalarType::kFloat32);
    for (std::size_t i = 0; i < n; ++i) v[i] = cloud.positions[i][axis];
  }
  {
    auto& v = add("intensity", ScalarType::kFloat32);
    for (std::size_t i = 0; i < n; ++i) v[i] = cloud.intensity[i];
  }
  {
    auto& v = add("t", ScalarType::kFloat32);
    for (std::size_t i = 0; i < n; ++i) v[i] = cloud.time_offset_s[i];
  }
  {
    auto& v = add("ring", ScalarType::kUInt16);
    for (std::size_t i = 0; i < n; ++i) v[i] = cloud.ring[i];
  }
  std::vector<core::ClassId> labels = cloud.labels;
  if (labels.empty() && cloud.hasLogProbs()) labels = cloud.argmaxLabels();
  if (!labels.empty()) {
    auto& v = add("label", ScalarType::kUInt8);
    for (std::size_t i = 0; i < n; ++i) v[i] = labels[i];
    if (options.colors && space) {
      for (int c = 0; c < 3; ++c) {
        auto& col = add(c == 0 ? "red" : c == 1 ? "green" : "blue", ScalarType::kUInt8);
        for (std::size_t i = 0; i < n; ++i) col[i] = space->colorOf(labels[i])[c];
      }
    }
  }
  if (options.probabilities && cloud.hasLogProbs()) {
    for (std::size_t k = 0; k < cloud.numClasses(); ++k) {
      auto& v = add("prob_" + std::to_string(k), ScalarType::kFloat32);
      for (std::size_t i = 0; i < n; ++i) v[i] = std::exp(cloud.logProbs(i)[k]);
    }
  }
  return cols;
}

core::PointCloud cloudFromColumns(const std::vector<Column>& columns,
                                  const std::filesystem::path& path) {
  std::map<std::string, const Column*> by_name;
  for (const auto& c : columns) by_name.emplace(c.name, &c);
  auto find = [&](std::initializer_list<const char*> names) -> const Column* {
    for (const char* name : names) {
      if (auto it = by_name.find(name); it != by_name.end()) return it->second;
    }
    return nullptr;
  };
  const Column* x = find({"x"});
  const Column* y = find({"y"});
  const Column* z = find({"z"});
  if (!x || !y || !z) throw FileError(path, "no x, y, z fields");
  const std::size_t n = x->values.size();
  // A finite double beyond float's range may not be converted (undefined; found by
  // fuzz_clouds): such a value is an error naming the point. NaN passes to the checks below.
  const auto asFloat = [&](double v, std::size_t i, const std::string& field) {
    return narrowToFloat(v, path, "point " + std::to_string(i) + ": " + field);
  };
  core::PointCloud cloud;
  cloud.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    cloud.positions[i] = {asFloat(x->values[i], i, "x"), asFloat(y->values[i], i, "y"), asFloat(z->values[i], i, "z")};
    if (!cloud.positions[i].allFinite()) {
      throw FileError(path, "point " + std::to_string(i) + " has a non-finite coordinate");
    }
  }
  if (const Column* c = find({"intensity", "reflectance", "remission", "scalar_intensity"})) {
    for (std::size_t i = 0; i < n; ++i) cloud.intensity[i] = asFloat(c->values[i], i, c->name);
  }
  if (const Column* c = find({"t", "time"})) {
    for (std::size_t i = 0; i < n; ++i) cloud.time_offset_s[i] = asFloat(c->values[i], i, c->name);
  }
  if (const Column* c = find({"ring"})) {
    for (std::size_t i = 0; i < n; ++i) {
      const double v = c->values[i];
      if (!(v >= 0 && v <= 65535) || v != std::floor(v)) {
        char text[32];
        std::snprintf(text, sizeof text, "%g", v);
        throw FileError(path, "point " + std::to_string(i) + ": ring " + text + " is not a beam 0..65535");
      }
      cloud.ring[i] = static_cast<std::uint16_t>(v);
    }
  }
  if (const Column* c = find({"label"})) {
    cloud.labels.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      const double v = c->values[i];
      if (!(v >= 0 && v <= 255) || v != std::floor(v)) {
        throw FileError(path, "point " + std::to_string(i) + ": label " + std::to_string(v) +
                                  " is not a class id 0..255");
      }
      cloud.labels[i] = static_cast<core::ClassId>(v);
    }
  }
  std::vector<const Column*> probs;
  while (const Column* c = find({("prob_" + std::to_string(probs.size())).c_str()})) {
    probs.push_back(c);
  }
  if (probs.size() == 1) throw FileError(path, "a single prob_0 field is no distribution");
  if (probs.size() >= 2) {
    cloud.initLogProbs(probs.size());
    std::vector<float> p(probs.size());
    for (std::size_t i = 0; i < n; ++i) {
      double sum = 0;
      for (std::size_t k = 0; k < probs.size(); ++k) {
        p[k] = asFloat(probs[k]->values[i], i, probs[k]->name);
        sum += p[k];
        if (!(p[k] >= 0.0f && p[k] <= 1.0f)) {
          throw FileError(path, "point " + std::to_string(i) + ": prob_" + std::to_string(k) +
                                    " = " + std::to_string(p[k]) + " is not a probability");
        }
      }
      if (std::abs(sum - 1.0) > 1e-2) {
        throw FileError(path, "point " + std::to_string(i) + ": probabilities sum to " +
                                  std::to_string(sum));
      }
      core::probToLog(p.data(), cloud.logProbs(i), p.size());
    }
  }
  return cloud;
}

void checkPointsFit(std::size_t n, std::size_t min_point_bytes, std::size_t available, const std::filesystem::path& path) {
  if (min_point_bytes > 0 && n > available / min_point_bytes) {
    throw core::FileError(path, "truncated: " + std::to_string(n) + " points need at least " + std::to_string(min_point_bytes) +
                                    " bytes each, the file has " + std::to_string(available) + " after its header");
  }
}

}  // namespace semfuse::io

#pragma once
/// Strict reading of YAML settings files (training runs, pipeline configs): every key of a
/// map is read into a field or is an error naming it, so a misspelt setting never passes
/// silently. Header-only; include it only where yaml-cpp is linked.

#include <yaml-cpp/yaml.h>

#include <filesystem>
#include <set>
#include <string>

#include "semfuse/core/error.hpp"

namespace semfuse::io {

/// A node that holds a value (not absent, not null).
inline bool yamlPresent(const YAML::Node& n) { return n.IsDefined() && !n.IsNull(); }

/// Reads the keys of one YAML map into fields; any other key is an error naming it.
class YamlMapReader {
 public:
  /// `where`: the dotted path of this map in the file ("" at the top), for errors.
  YamlMapReader(const YAML::Node& node, std::string where, const std::filesystem::path& file)
      : node_(node), where_(std::move(where)), file_(file) {
    if (yamlPresent(node_) && !node_.IsMap()) fail("", "must be a map");
  }
  /// Reads `key` into `out` when present (out keeps its default otherwise).
  template <typename T>
  void read(const std::string& key, T& out) {
    known_.insert(key);
    if (!yamlPresent(node_) || !yamlPresent(node_[key])) return;
    try {
      out = node_[key].as<T>();
    } catch (const YAML::Exception& e) {
      fail(key, e.what());
    }
  }
  /// Whether `key` holds a value.
  bool has(const std::string& key) const { return yamlPresent(node_) && yamlPresent(node_[key]); }
  YAML::Node child(const std::string& key) {
    known_.insert(key);
    return yamlPresent(node_) ? YAML::Node(node_[key]) : YAML::Node();
  }
  std::string path(const std::string& key) const { return where_.empty() ? key : where_ + "." + key; }
  /// Call after every read: unknown keys are errors.
  void finish() const {
    if (!yamlPresent(node_)) return;
    for (const auto& kv : node_) {
      const std::string key = kv.first.as<std::string>();
      if (!known_.count(key)) fail(key, "not a setting here");
    }
  }
  [[noreturn]] void fail(const std::string& key, const std::string& why) const {
    const std::string at = key.empty() ? where_ : path(key);
    throw core::FileError(file_, "'" + at + "': " + why);
  }

 private:
  YAML::Node node_;
  std::string where_;
  std::filesystem::path file_;
  std::set<std::string> known_;
};

}  // namespace semfuse::io

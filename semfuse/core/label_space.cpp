#include "semfuse/core/label_space.hpp"

#include <yaml-cpp/yaml.h>

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "semfuse/core/error.hpp"

#ifndef SEMFUSE_SOURCE_CONFIG_DIR
#define SEMFUSE_SOURCE_CONFIG_DIR ""
#endif
#ifndef SEMFUSE_INSTALL_CONFIG_DIR
#define SEMFUSE_INSTALL_CONFIG_DIR ""
#endif

namespace semfuse::core {

LabelMapping::LabelMapping(std::string name, std::vector<Entry> entries)
    : name_(std::move(name)), entries_(std::move(entries)) {
  for (std::size_t i = 0; i < entries_.size(); ++i) {
    if (!index_.emplace(entries_[i].external_id, i).second) {
      throw std::invalid_argument("mapping '" + name_ + "': external id " +
                                  std::to_string(entries_[i].external_id) + " listed twice");
    }
  }
}

bool LabelMapping::contains(std::uint32_t external_id) const {
  return index_.count(external_id) > 0;
}

std::optional<ClassId> LabelMapping::tryMap(std::uint32_t external_id) const {
  const auto it = index_.find(external_id);
  if (it == index_.end()) return std::nullopt;
  return entries_[it->second].target;
}

ClassId LabelMapping::map(std::uint32_t external_id) const {
  const auto target = tryMap(external_id);
  if (!target) {
    throw std::out_of_range("mapping '" + name_ + "' has no entry for external id " +
                            std::to_string(external_id));
  }
  return *target;
}

std::optional<std::string> LabelMapping::externalName(std::uint32_t external_id) const {
  const auto it = index_.find(external_id);
  if (it == index_.end()) return std::nullopt;
  return entries_[it->second].external_name;
}

namespace {

[[noreturn]] void fail(const std::string& source, const std::string& field,
                       const std::string& what) {
  throw FileError(source, "field '" + field + "': " + what);
}

ClassInfo parseClass(const YAML::Node& node, const std::string& source,
                     const std::string& field) {
  if (!node.IsMap()) fail(source, field, "expected a map with name, color, ground, dynamic");
  ClassInfo info;
  if (!node["name"] || node["name"].as<std::string>().empty()) {
    fail(source, field + ".name", "missing or empty");
  }
  info.name = node["name"].as<std::string>();
  const YAML::Node color = node["color"];
  if (!color || !color.IsSequence() || color.size() != 3) {
    fail(source, field + ".color", "expected [r, g, b]");
  }
  for (std::size_t c = 0; c < 3; ++c) {
    const int v = color[c].as<int>();
    if (v < 0 || v > 255) fail(source, field + ".color", "component outside 0..255");
    info.color[c] = static_cast<std::uint8_t>(v);
  }
  info.ground = node["ground"] ? node["ground"].as<bool>() : false;
  info.dynamic = node["dynamic"] ? node["dynamic"].as<bool>() : false;
  return info;
}

LabelMapping parseMapping(const std::string& name, const YAML::Node& node,
                          const LabelSpace& space, const std::string& source) {
  const std::string field = "mappings." + name;
  if (!node.IsSequence()) fail(source, field, "expected a list of [id, name, target]");
  std::vector<LabelMapping::Entry> entries;
  for (std::size_t i = 0; i < node.size(); ++i) {
    const YAML::Node e = node[i];
    const std::string ef = field + "[" + std::to_string(i) + "]";
    if (!e.IsSequence() || e.size() != 3) fail(source, ef, "expected [id, name, target]");
    LabelMapping::Entry entry;
    const long long id = e[0].as<long long>();
    if (id < 0 || id > 0xffffffffLL) fail(source, ef, "external id out of range");
    entry.external_id = static_cast<std::uint32_t>(id);
    entry.external_name = e[1].as<std::string>();
    if (!e[2].IsNull()) {
      const std::string target = e[2].as<std::string>();
      const auto cls = space.find(target);
      if (!cls) fail(source, ef, "target class '" + target + "' is not in the label space");
      entry.target = *cls;
    }
    entries.push_back(std::move(entry));
  }
  try {
    return LabelMapping(name, std::move(entries));
  } catch (const std::invalid_argument& e) {
    fail(source, field, e.what());
  }
}

}  // namespace

LabelSpace LabelSpace::fromYamlString(const std::string& text, const std::string& source) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw FileError(source, std::string("invalid YAML: ") + e.what());
  }
  LabelSpace space;
  try {
    space.name_ = root["name"] ? root["name"].as<std::string>() : std::string("unnamed");
    const YAML::Node classes = root["classes"];
    if (!classes || !classes.IsSequence() || classes.size() == 0) {
      fail(source, "classes", "missing or empty list");
    }
    if (classes.size() >= kUnknownClass) fail(source, "classes", "at most 254 classes");
    for (std::size_t i = 0; i < classes.size(); ++i) {
      ClassInfo info = parseClass(classes[i], source, "classes[" + std::to_string(i) + "]");
      if (space.find(info.name)) {
        fail(source, "classes[" + std::to_string(i) + "].name", "'" + info.name + "' twice");
      }
      space.classes_.push_back(std::move(info));
    }
    if (const YAML::Node maps = root["mappings"]) {
      if (!maps.IsMap()) fail(source, "mappings", "expected a map of tables");
      for (const auto& kv : maps) {
        const std::string name = kv.first.as<std::string>();
        space.mappings_.emplace(name, parseMapping(name, kv.second, space, source));
      }
    }
  } catch (const YAML::Exception& e) {
    throw FileError(source, std::string("malformed value: ") + e.what());
  }
  return space;
}

LabelSpace LabelSpace::fromYaml(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw FileError(path, "cannot open label space file");
  std::stringstream buffer;
  buffer << in.rdbuf();
  return fromYamlString(buffer.str(), path.string());
}

LabelSpace LabelSpace::semfuse15() {
  return fromYaml(defaultConfigDir() / "labels" / "semfuse15.yaml");
}

const ClassInfo& LabelSpace::info(ClassId id) const {
  if (id >= classes_.size()) {
    throw std::out_of_range("class id " + std::to_string(id) + " not in label space '" +
                            name_ + "' of " + std::to_string(classes_.size()) + " classes");
  }
  return classes_[id];
}

std::optional<ClassId> LabelSpace::find(const std::string& name) const {
  for (std::size_t i = 0; i < classes_.size(); ++i) {
    if (classes_[i].name == name) return static_cast<ClassId>(i);
  }
  return std::nullopt;
}

ClassId LabelSpace::id(const std::string& name) const {
  if (const auto cls = find(name)) return *cls;
  std::string known;
  for (const auto& c : classes_) known += (known.empty() ? "" : ", ") + c.name;
  throw std::out_of_range("class '" + name + "' not in label space '" + name_ + "' (" + known +
                          ")");
}

std::string LabelSpace::nameOf(ClassId id) const {
  return id < classes_.size() ? classes_[id].name : std::string("unknown");
}

Rgb LabelSpace::colorOf(ClassId id) const {
  return id < classes_.size() ? classes_[id].color : Rgb{0, 0, 0};
}

const LabelMapping& LabelSpace::mapping(const std::string& name) const {
  const auto it = mappings_.find(name);
  if (it == mappings_.end()) {
    throw std::out_of_range("label space '" + name_ + "' has no mapping '" + name + "'");
  }
  return it->second;
}

std::vector<std::string> LabelSpace::mappingNames() const {
  std::vector<std::string> names;
  for (const auto& kv : mappings_) names.push_back(kv.first);
  return names;
}

std::filesystem::path defaultConfigDir() {
  if (const char* env = std::getenv("SEMFUSE_CONFIG_DIR"); env && *env) return env;
  const std::filesystem::path source = SEMFUSE_SOURCE_CONFIG_DIR;
  if (!source.empty() && std::filesystem::exists(source / "labels")) return source;
  return SEMFUSE_INSTALL_CONFIG_DIR;
}

}  // namespace semfuse::core

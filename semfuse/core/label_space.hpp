#pragma once
/// The label space: class names, colours, ground and dynamic flags, and the tables that map
/// external label spaces (Cityscapes, COCO, SemanticKITTI) into it. Loaded from YAML
/// (config/labels/semfuse15.yaml) and passed explicitly: there is no global label space.

#include <array>
#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace semfuse::core {

/// Index of a class in its label space (0..C-1).
using ClassId = std::uint8_t;
/// Label of a point or pixel whose class is not known (not one of the C classes).
inline constexpr ClassId kUnknownClass = 255;

using Rgb = std::array<std::uint8_t, 3>;

struct ClassInfo {
  std::string name;
  Rgb color{0, 0, 0};
  bool ground = false;   ///< lies on the ground plane (label propagation's ground reset)
  bool dynamic = false;  ///< can move (temporal smoothing, map horizon, virtual scans)
};

/// Maps the ids of an external label space into a LabelSpace.
class LabelMapping {
 public:
  struct Entry {
    std::uint32_t external_id = 0;
    std::string external_name;
    ClassId target = kUnknownClass;  ///< kUnknownClass: no counterpart
  };

  LabelMapping() = default;
  LabelMapping(std::string name, std::vector<Entry> entries);

  const std::string& name() const { return name_; }
  const std::vector<Entry>& entries() const { return entries_; }
  bool contains(std::uint32_t external_id) const;
  /// The target class, kUnknownClass for an external class without counterpart. An id not
  /// in the table at all throws std::out_of_range naming the table and the id.
  ClassId map(std::uint32_t external_id) const;
  /// Like map(), but an id not in the table gives std::nullopt.
  std::optional<ClassId> tryMap(std::uint32_t external_id) const;
  /// The external class name, or std::nullopt for an id not in the table.
  std::optional<std::string> externalName(std::uint32_t external_id) const;

 private:
  std::string name_;
  std::vector<Entry> entries_;
  std::map<std::uint32_t, std::size_t> index_;
};

class LabelSpace {
 public:
  /// Loads a label space YAML; errors name the file and the field at fault.
  static LabelSpace fromYaml(const std::filesystem::path& path);
  /// Parses YAML text; `source` names it in errors.
  static LabelSpace fromYamlString(const std::string& text, const std::string& source);
  /// The built-in semfuse15 label space (config/labels/semfuse15.yaml).
  static LabelSpace semfuse15();

  const std::string& name() const { return name_; }
  std::size_t size() const { return classes_.size(); }
  const std::vector<ClassInfo>& classes() const { return classes_; }
  /// Class info by id; throws std::out_of_range for an id not below size().
  const ClassInfo& info(ClassId id) const;
  /// The class of a name, or std::nullopt.
  std::optional<ClassId> find(const std::string& name) const;
  /// The class of a name; throws std::out_of_range listing the known names.
  ClassId id(const std::string& name) const;
  /// Name of a class; "unknown" for kUnknownClass.
  std::string nameOf(ClassId id) const;
  /// Colour of a class; black for kUnknownClass.
  Rgb colorOf(ClassId id) const;
  bool isGround(ClassId id) const { return id < classes_.size() && classes_[id].ground; }
  bool isDynamic(ClassId id) const { return id < classes_.size() && classes_[id].dynamic; }

  bool hasMapping(const std::string& name) const { return mappings_.count(name) > 0; }
  /// A mapping table by name ("cityscapes", "coco", "semantickitti"); throws if absent.
  const LabelMapping& mapping(const std::string& name) const;
  std::vector<std::string> mappingNames() const;

 private:
  std::string name_;
  std::vector<ClassInfo> classes_;
  std::map<std::string, LabelMapping> mappings_;
};

/// The folder of the built-in configuration: $SEMFUSE_CONFIG_DIR if set, else the source
/// tree's config/ when it exists, else the installed share/semfuse/config.
std::filesystem::path defaultConfigDir();

}  // namespace semfuse::core

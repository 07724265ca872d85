#pragma once
/// Procedural worlds from a small description and a seed, deterministic: the same
/// configuration gives the same world, triangle for triangle.

#include <filesystem>
#include <string>

#include "semfuse/core/label_space.hpp"
#include "semfuse/sim/world.hpp"

namespace semfuse::sim {

struct WorldConfig {
  std::string preset = "campus";  ///< "campus" or "disaster"
  std::uint64_t seed = 1;
  double size_m = 240.0;          ///< side of the square world
  double block_m = 60.0;          ///< street spacing (campus)
  double road_width_m = 8.0;
  double sidewalk_width_m = 3.0;
  double ground_cell_m = 1.0;     ///< resolution of the ground class map
  int persons = 16;               ///< walking persons (at least 10 in the presets)
  int moving_cars = 6;
  int moving_trucks = 2;
  int moving_bicycles = 3;        ///< each with a rider (a person)
  int parked_cars_per_block = 3;
  int trees_per_block = 10;
  int clutter_per_block = 6;
  /// The class of lawns and grass: "vegetation" (the presets' convention, which every
  /// committed model and figure was made with) or "terrain", Cityscapes' and SemanticKITTI's
  /// (grass is terrain; vegetation is trees and bushes), for networks meant for real data.
  /// The surface keeps its material (grass) either way.
  std::string grass_class = "vegetation";
  /// The ground with relief (off in the presets): curbs, uneven grass and terrain, water a
  /// little down (Builder::reliefAt). Flat, only the surface's class and intensity tell a
  /// road from a lawn; on a real street its height and roughness do too.
  bool ground_relief = false;
  /// The world and sensor as a LiDAR network meets them on a real street (off in the
  /// presets; docs/simulator.md): cars shaped as cars, foliage the beam enters
  /// (Material::penetration_m), windows it passes (window_transmission), car paint whose
  /// reflectivity follows its colour, the remission calibrated on real KITTI scans
  /// (Material::remission, remission_zero_share), and on the sensor mixed pixels at depth
  /// edges and the remission's steps (LidarModel::withRealism).
  bool lidar_realism = false;
  /// With lidar_realism: the remission varies over each surface as on the real frames
  /// (Material::remission_variation). Off by default: measured, it did not help the network
  /// for real scans (docs/lidar.md).
  bool remission_variation = false;
  /// Throws std::invalid_argument naming the field.
  void validate() const;
};

/// Parses a world description (YAML map of the WorldConfig fields). Unknown keys and bad
/// values throw core::FileError naming `source` and the field.
WorldConfig worldConfigFromYaml(const std::string& text, const std::string& source);
WorldConfig loadWorldConfig(const std::filesystem::path& path);
/// A preset by name with its defaults ("campus", "disaster").
WorldConfig presetWorldConfig(const std::string& preset, std::uint64_t seed);

World generateWorld(const WorldConfig& config, const core::LabelSpace& space);

}  // namespace semfuse::sim

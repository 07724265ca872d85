#pragma once
// The scene the benchmarks measure on: the default campus world, its ray caster, the
// default flight and the UAV rig.
#include "semfuse/sim/simulation.hpp"

namespace semfuse::bench {

struct CampusScene {
  /// `lidar_realism`: the same world with sim::WorldConfig::lidar_realism.
  explicit CampusScene(bool lidar_realism = false) : world(makeWorld(lidar_realism)) {}
  static sim::WorldConfig worldConfig(bool lidar_realism) {
    sim::WorldConfig c = sim::presetWorldConfig("campus", 1);
    c.lidar_realism = lidar_realism;
    return c;
  }
  sim::World makeWorld(bool lidar_realism) const { return sim::generateWorld(worldConfig(lidar_realism), space); }

  core::LabelSpace space = core::LabelSpace::semfuse15();
  sim::World world;
  sim::RayCaster caster{world};
  geometry::Trajectory flight = sim::generateFlight(world, sim::FlightConfig{});
  sim::SensorRig rig = sim::SensorRig::uav();
};

}  // namespace semfuse::bench

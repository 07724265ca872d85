#pragma once
// The scene the benchmarks measure on: the default campus world, its ray caster, the
// default flight and the UAV rig.
#include "semfuse/sim/simulation.hpp"

namespace semfuse::bench {

struct CampusScene {
  core::LabelSpace space = core::LabelSpace::semfuse15();
  sim::World world = sim::generateWorld(sim::presetWorldConfig("campus", 1), space);
  sim::RayCaster caster{world};
  geometry::Trajectory flight = sim::generateFlight(world, sim::FlightConfig{});
  sim::SensorRig rig = sim::SensorRig::uav();
};

}  // namespace semfuse::bench

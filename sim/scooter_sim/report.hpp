// The run report of DESIGN.md section 9 (JSON) and the picture of a run (PNG). Every key the
// contract names is present; what a run did not compute is null, never left out.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "sim/scooter_sim/lockstep.hpp"
#include "sim/world.hpp"

namespace scooter::sim {

nlohmann::ordered_json make_report(const World& world, const LockstepOptions& options,
                                   const LockstepResult& result);

// A top view: the world's surfaces, the route, the true, odometry and estimated trajectories,
// with a legend and a scale bar. PNG bytes.
std::vector<uint8_t> render_plot(const World& world, const LockstepResult& result);

// One CSV line per daemon cycle of every phase (header first): time, mode, truth, odometry
// and estimate poses, the estimate's sigma, clearance, pan and the localization fix.
std::string trace_csv(const LockstepResult& result);

}  // namespace scooter::sim

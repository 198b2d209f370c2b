#pragma once
// The paper's chute, ready to use:
//
//   #include <granular/chute.hpp>
//   granular::ChuteParameters c;            // paper defaults, theta = 35 deg
//   auto sim = granular::make_chute_simulation(c);
//   sim.run(1000);
//
// ChuteSimulation = Simulator<LinearSpringDashpot, VerletList, ChuteBoundary, VelocityVerlet>.
#include "granular/boundary/chute.hpp"
#include "granular/chute_setup.hpp"
#include "granular/contact/contact_law.hpp"
#include "granular/integrator/integrators.hpp"
#include "granular/materials.hpp"
#include "granular/neighbour/all_pairs.hpp"
#include "granular/neighbour/linked_cells.hpp"
#include "granular/neighbour/verlet_list.hpp"
#include "granular/observables.hpp"
#include "granular/simulator.hpp"
#include "granular/state_check.hpp"
#include "granular/state_io.hpp"

namespace granular {

template <NeighbourSearch N = VerletList, Integrator I = VelocityVerlet>
using BasicChuteSimulation = Simulator<LinearSpringDashpot, N, ChuteBoundary, I>;
using ChuteSimulation = BasicChuteSimulation<>;

/// Materials of the paper for the chute (two species of the same material).
inline MaterialTable paper_materials(double grain_friction = paper_grain_grain().friction) {
    MaterialPair gg = paper_grain_grain();
    gg.friction = grain_friction;
    return MaterialTable(2, gg, paper_grain_wall());
}

/// The whole chute of the paper: particles from `c`, boundary, materials, dt = 2e-5.
inline ChuteSimulation make_chute_simulation(const ChuteParameters& c, const MaterialTable& materials = paper_materials(),
                                             SimulationOptions options = {}, double skin = default_verlet_skin) {
    return ChuteSimulation(make_chute_particles(c), ChuteBoundary(c.length, c.width, c.angle), materials, options,
                           VerletList(skin));
}

} // namespace granular

#pragma once
// granular/coarse_graining.hpp — coarse graining of particle data into continuum fields
// (Weinhart et al. 2012 with the Lucy kernel; MercuryCG-style policies CoarseGrainer<Coordinates,
// Kernel, Fields>, the fields policy defaulting to the full per-species set), for the chute
// cross-sections of the paper: packing fraction, species concentrations, velocities, kinetic
// stress and the granular temperatures T_S, T_L, T = (n_S T_S + n_L T_L)/n, X, c_L/c, mass flux,
// time averaged with block standard errors; CSV and VTK output.
//
// Depends only on Eigen and the standard library.  See docs/coarse_graining.md.
//
//   using namespace granular::cg;
//   CoarseGrainer<YZ, Lucy> cg(Domain::chute(20, 40, 20), {.cutoff = default_cutoff(rS, rL), .grid_spacing = 0.25});
//   TimeAverage avg(cg, /*snapshots_per_block=*/20);
//   avg.add(cg.moments(particles));            // for every snapshot
//   write_csv(avg.result(), "fields.csv");
//   CoarseGrainer<YZ, Lucy, DensityFields> cheap(...);  // n, c, rho only; BasicTimeAverage avg2(cheap);

#include "granular/cg/validation.hpp"
#include "granular/cg/kernel.hpp"
#include "granular/cg/coordinates.hpp"
#include "granular/cg/domain.hpp"
#include "granular/cg/particles.hpp"
#include "granular/cg/fields.hpp"
#include "granular/cg/coarse_grainer.hpp"
#include "granular/cg/time_average.hpp"
#include "granular/cg/chute.hpp"
#include "granular/cg/io.hpp"

#pragma once
// Set up a chute simulation from a state file whose header carries the contact parameters
// and geometry, in the format of ../shared/bench/chute35_mono_state.txt (LAMMPS-made):
//   "particle-particle: en = .. et = .. kn = .." / "mu = .." and "particle-wall: ..." lines,
//   "L = ..", "W = ..", "theta = ..".
#include <cmath>
#include <string>

#include <fmt/format.h>

#include "granular/chute.hpp"
#include "granular/state_check.hpp"

namespace granular {

struct StateSetup {
    StateFile state;
    MaterialTable materials;
    double length, width, angle;
};

/// Throws file_error naming the file (and line) if the state is malformed, if the header lacks
/// a parameter, or if a particle lies outside the header's cell or overlaps another particle or
/// a wall by more than overlap_tolerance (see validate_state_geometry).
inline StateSetup setup_from_state_file(const std::string& path,
                                        double overlap_tolerance = default_state_overlap_tolerance) {
    StateFile s = read_state(path);
    auto need = [&](const char* key, std::size_t occurrence) {
        const double v = header_value(s.header, key, occurrence);
        if (!std::isfinite(v))
            throw file_error(fmt::format("{}: header has no '{} = <number>' (occurrence {})", path, key, occurrence + 1));
        return v;
    };
    MaterialPair pp{need("kn", 0), need("en", 0), need("et", 0), need("mu", 0), -1.0};
    MaterialPair pw{need("kn", 1), need("en", 1), need("et", 1), need("mu", 1), -1.0};
    const int species = std::max(1, s.particles.species_count());
    const double length = need("L", 0), width = need("W", 0), angle = need("theta", 0);
    // particles inside the cell of the header, no overlap beyond the tolerance (file:line)
    validate_state_geometry(s, ChuteBoundary(length, width, angle), overlap_tolerance);
    return {std::move(s), MaterialTable(species, pp, pw), length, width, angle};
}

} // namespace granular

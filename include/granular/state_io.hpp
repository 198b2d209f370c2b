#pragma once
// Particle state as plain text, the format of ../shared/bench/chute35_mono_state.txt:
//   lines starting with '#' are comments (header), then one particle per line:
//   id radius mass x y z vx vy vz wx wy wz [species]
// The 13th column (species) is optional; every data line must have the same count. Without
// it, species come from the caller's classifier (default: all species 0).
#include <charconv>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>
#include <string_view>
#include <unordered_set>
#include <vector>

#include <fmt/format.h>
#include <fmt/os.h>

#include "granular/error.hpp"
#include "granular/particles.hpp"

namespace granular {

struct StateFile {
    ParticleData particles;
    std::vector<std::string> header;  ///< comment lines, without the leading '#'
};

namespace detail {
inline bool parse_double(std::string_view tok, double& out) {
    // std::from_chars for double is available in GCC >= 11
    const auto* b = tok.data();
    const auto* e = tok.data() + tok.size();
    auto [ptr, ec] = std::from_chars(b, e, out);
    return ec == std::errc() && ptr == e;
}
} // namespace detail

/// Classifier from radius to species: r > threshold -> 1 (large), else 0 (small).
inline std::function<int(double)> species_by_radius(double threshold) {
    return [threshold](double r) { return r > threshold ? 1 : 0; };
}

/// Read a state file. Throws file_error naming the file and line on any malformed input
/// (wrong column count, non-numeric or non-finite value, radius or mass <= 0, duplicate id).
inline StateFile read_state(const std::string& path, std::function<int(double)> classify = {}) {
    std::ifstream in(path);
    if (!in) throw file_error(fmt::format("{}: cannot open state file", path));
    StateFile out;
    std::string line;
    std::size_t lineno = 0;
    std::size_t columns = 0;
    std::unordered_set<std::int64_t> seen;
    std::vector<std::string_view> tok;
    while (std::getline(in, line)) {
        ++lineno;
        if (!line.empty() && line.back() == '\r') line.pop_back();
        const auto first = line.find_first_not_of(" \t");
        if (first == std::string::npos) continue;
        if (line[first] == '#') { out.header.push_back(line.substr(first + 1)); continue; }
        tok.clear();
        std::string_view sv(line);
        std::size_t pos = 0;
        while (pos < sv.size()) {
            while (pos < sv.size() && (sv[pos] == ' ' || sv[pos] == '\t')) ++pos;
            std::size_t end = pos;
            while (end < sv.size() && sv[end] != ' ' && sv[end] != '\t') ++end;
            if (end > pos) tok.push_back(sv.substr(pos, end - pos));
            pos = end;
        }
        if (tok.size() != 12 && tok.size() != 13)
            throw file_error(fmt::format("{}:{}: expected 12 or 13 columns (id radius mass x y z vx vy vz wx wy wz "
                                         "[species]), found {}",
                                         path, lineno, tok.size()));
        if (columns == 0) columns = tok.size();
        else if (tok.size() != columns)
            throw file_error(fmt::format("{}:{}: {} columns, but earlier lines have {}", path, lineno, tok.size(),
                                         columns));
        double v[13];
        for (std::size_t c = 0; c < tok.size(); ++c)
            if (!detail::parse_double(tok[c], v[c]) || !std::isfinite(v[c]))
                throw file_error(fmt::format("{}:{}: column {} = '{}' is not a finite number", path, lineno, c + 1,
                                             tok[c]));
        if (v[0] != std::floor(v[0]) || std::abs(v[0]) > 9.0e15)
            throw file_error(fmt::format("{}:{}: id = '{}' is not an integer", path, lineno, tok[0]));
        const auto gid = static_cast<std::int64_t>(v[0]);
        if (!seen.insert(gid).second) throw file_error(fmt::format("{}:{}: duplicate id {}", path, lineno, gid));
        if (!(v[1] > 0)) throw file_error(fmt::format("{}:{}: radius = {} must be > 0", path, lineno, tok[1]));
        if (!(v[2] > 0)) throw file_error(fmt::format("{}:{}: mass = {} must be > 0", path, lineno, tok[2]));
        int sp = 0;
        if (tok.size() == 13) {
            if (v[12] != std::floor(v[12]) || v[12] < 0 || v[12] > 1000)
                throw file_error(fmt::format("{}:{}: species = '{}' must be an integer in [0, 1000]", path, lineno,
                                             tok[12]));
            sp = static_cast<int>(v[12]);
        } else if (classify) {
            sp = classify(v[1]);
        }
        out.particles.add(gid, v[1], v[2], {v[3], v[4], v[5]}, {v[6], v[7], v[8]}, {v[9], v[10], v[11]}, sp);
    }
    if (out.particles.empty()) throw file_error(fmt::format("{}: no particle lines found", path));
    return out;
}

/// Write a state file (13 columns, full double precision, %.17g), atomically: to path.tmp,
/// then renamed over path, so an interrupted write never leaves a truncated file.
inline void write_state(const std::string& path, const ParticleData& p, const std::vector<std::string>& header = {}) {
    const std::string tmp = path + ".tmp";
    {
        auto out = fmt::output_file(tmp);
        for (const auto& h : header) out.print("#{}\n", h);
        out.print("# columns: id radius mass x y z vx vy vz wx wy wz species\n");
        for (std::size_t i = 0; i < p.size(); ++i)
            out.print("{} {:.17g} {:.17g} {:.17g} {:.17g} {:.17g} {:.17g} {:.17g} {:.17g} {:.17g} {:.17g} {:.17g} {}\n",
                      p.id[i], p.radius[i], p.mass[i], p.x[i], p.y[i], p.z[i], p.vx[i], p.vy[i], p.vz[i], p.wx[i],
                      p.wy[i], p.wz[i], p.species[i]);
    }
    if (std::rename(tmp.c_str(), path.c_str()) != 0)
        throw file_error(fmt::format("{}: cannot rename {} into place", path, tmp));
}

/// Parse "key = value" pairs out of header lines (e.g. "kn = 200000" in the bench file):
/// returns the value after the first occurrence of `key =` anywhere in the header, or NaN.
inline double header_value(const std::vector<std::string>& header, std::string_view key, std::size_t occurrence = 0) {
    std::size_t found = 0;
    for (const auto& line : header) {
        std::size_t pos = 0;
        while ((pos = line.find(key, pos)) != std::string::npos) {
            const bool word_start = pos == 0 || line[pos - 1] == ' ' || line[pos - 1] == ',';
            std::size_t q = pos + key.size();
            while (q < line.size() && line[q] == ' ') ++q;
            if (word_start && q < line.size() && line[q] == '=') {
                if (found++ == occurrence) {
                    ++q;
                    while (q < line.size() && line[q] == ' ') ++q;
                    std::size_t e = q;
                    while (e < line.size() && line[e] != ' ' && line[e] != ',' && line[e] != ')') ++e;
                    double v = NAN;
                    if (detail::parse_double(std::string_view(line).substr(q, e - q), v)) return v;
                    return NAN;
                }
            }
            pos += key.size();
        }
    }
    return NAN;
}

} // namespace granular

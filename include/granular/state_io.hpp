#pragma once
// Particle state as plain text, the format of ../shared/bench/chute35_mono_state.txt:
//   lines starting with '#' are comments (header), then one particle per line:
//   id radius mass x y z vx vy vz wx wy wz [species]
// The 13th column (species) is optional; every data line must have the same count. Without
// it, species come from the caller's classifier (default: all species 0). write_state adds
// a "# particle_count = N" line; when present the reader checks it (truncated files).
#include <array>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <functional>
#include <istream>
#include <sstream>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include <fmt/format.h>
#include <fmt/os.h>

#include "granular/error.hpp"
#include "granular/particles.hpp"

namespace granular {

struct StateFile {
    ParticleData particles;
    std::vector<std::string> header;  ///< comment lines, without the leading '#'
    std::string source;               ///< file name (or stream name) for messages
    std::vector<std::size_t> line;    ///< line number of particle i in the source (1-based)
};

namespace detail {
inline bool parse_double(std::string_view tok, double& out) {
    // std::from_chars for double is available in GCC >= 11
    const auto* b = tok.data();
    const auto* e = tok.data() + tok.size();
    auto [ptr, ec] = std::from_chars(b, e, out);
    return ec == std::errc() && ptr == e;
}

inline constexpr std::array<const char*, 13> state_column_names{"id", "radius", "mass", "x",  "y",  "z",      "vx",
                                                               "vy", "vz",     "wx",   "wy", "wz", "species"};

/// "particle_count = N" in a header line written by write_state (absent in other files).
inline bool declared_particle_count(std::string_view h, std::size_t& n) {
    constexpr std::string_view key = "particle_count =";
    const auto first = h.find_first_not_of(" \t");
    if (first == std::string_view::npos || h.substr(first, key.size()) != key) return false;
    auto rest = h.substr(first + key.size());
    while (!rest.empty() && rest.front() == ' ') rest.remove_prefix(1);
    while (!rest.empty() && (rest.back() == ' ' || rest.back() == '\t')) rest.remove_suffix(1);
    auto [ptr, ec] = std::from_chars(rest.data(), rest.data() + rest.size(), n);
    return ec == std::errc() && ptr == rest.data() + rest.size() && !rest.empty();
}
} // namespace detail

/// Classifier from radius to species: r > threshold -> 1 (large), else 0 (small).
inline std::function<int(double)> species_by_radius(double threshold) {
    return [threshold](double r) { return r > threshold ? 1 : 0; };
}

/// Read a state file from a stream; `name` stands for the file in messages. Throws file_error
/// "NAME:LINE: what" on any malformed input: wrong column count, non-numeric or non-finite
/// value, non-integer id or species, radius or mass <= 0, duplicate id, a last line without
/// its newline or fewer particles than a "particle_count = N" header declares (truncated file).
inline StateFile read_state(std::istream& in, const std::string& name, const std::function<int(double)>& classify = {}) {
    StateFile out;
    out.source = name;
    std::string line;
    std::size_t lineno = 0;
    std::size_t columns = 0;
    std::size_t declared = 0, declared_line = 0;
    std::unordered_map<std::int64_t, std::size_t> seen;  // id -> line
    std::vector<std::string_view> tok;
    while (std::getline(in, line)) {
        ++lineno;
        if (!line.empty() && line.back() == '\r') line.pop_back();
        const auto first = line.find_first_not_of(" \t");
        if (first == std::string::npos) continue;
        if (in.eof())  // getline stopped at the end of the data, not at a newline
            throw file_error(fmt::format("{}:{}: last line has no terminating newline (truncated file?)", name,
                                         lineno));
        if (line[first] == '#') {
            out.header.push_back(line.substr(first + 1));
            std::size_t n = 0;
            if (detail::declared_particle_count(out.header.back(), n)) {
                declared = n;
                declared_line = lineno;
            }
            continue;
        }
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
                                         name, lineno, tok.size()));
        if (columns == 0) columns = tok.size();
        else if (tok.size() != columns)
            throw file_error(fmt::format("{}:{}: {} columns, but earlier lines have {}", name, lineno, tok.size(),
                                         columns));
        std::array<double, 13> v{};
        for (std::size_t c = 0; c < tok.size(); ++c)
            if (!detail::parse_double(tok[c], v[c]) || !std::isfinite(v[c]))
                throw file_error(fmt::format("{}:{}: column {} ({}) = '{}' is not a finite number", name, lineno,
                                             c + 1, detail::state_column_names[c], tok[c]));
        if (v[0] != std::floor(v[0]) || std::abs(v[0]) > 9.0e15)
            throw file_error(fmt::format("{}:{}: id = '{}' is not an integer in [-9e15, 9e15]", name, lineno, tok[0]));
        const auto gid = static_cast<std::int64_t>(v[0]);
        if (const auto [it, inserted] = seen.emplace(gid, lineno); !inserted)
            throw file_error(fmt::format("{}:{}: duplicate id {} (first on line {})", name, lineno, gid, it->second));
        if (!(v[1] > 0))
            throw file_error(fmt::format("{}:{}: radius = {} is outside the allowed range (0, inf)", name, lineno, tok[1]));
        if (!(v[2] > 0))
            throw file_error(fmt::format("{}:{}: mass = {} is outside the allowed range (0, inf)", name, lineno, tok[2]));
        int sp = 0;
        if (tok.size() == 13) {
            if (v[12] != std::floor(v[12]) || v[12] < 0 || v[12] > 1000)
                throw file_error(fmt::format("{}:{}: species = '{}' is not an integer in the allowed range [0, 1000]",
                                             name, lineno, tok[12]));
            sp = static_cast<int>(v[12]);
        } else if (classify) {
            sp = classify(v[1]);
        }
        try {
            out.particles.add(gid, v[1], v[2], {v[3], v[4], v[5]}, {v[6], v[7], v[8]}, {v[9], v[10], v[11]}, sp);
        } catch (const parameter_error& e) {
            throw file_error(fmt::format("{}:{}: {}", name, lineno, e.what()));
        }
        out.line.push_back(lineno);
    }
    if (in.bad()) throw file_error(fmt::format("{}:{}: read error", name, lineno));
    if (out.particles.empty()) throw file_error(fmt::format("{}:{}: no particle lines found", name, lineno));
    if (declared_line != 0 && declared != out.particles.size())
        throw file_error(fmt::format("{}:{}: {} particle lines, but line {} declares particle_count = {} (truncated "
                                     "file?)",
                                     name, lineno, out.particles.size(), declared_line, declared));
    return out;
}

/// Read a state file (see the stream overload); "PATH: cannot open state file" if unreadable.
inline StateFile read_state(const std::string& path, const std::function<int(double)>& classify = {}) {
    std::ifstream in(path);
    if (!in) throw file_error(fmt::format("{}: cannot open state file", path));
    return read_state(in, path, classify);
}

/// Write a state file (13 columns, full double precision, %.17g), atomically: to path.tmp,
/// then renamed over path, so an interrupted write never leaves a truncated file.
inline void write_state(const std::string& path, const ParticleData& p, const std::vector<std::string>& header = {}) {
    const std::string tmp = path + ".tmp";
    {
        auto out = fmt::output_file(tmp);
        for (const auto& h : header) out.print("#{}\n", h);
        out.print("# particle_count = {}\n", p.size());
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

#pragma once
// Checkpoints: everything needed to continue a run bit-identically.
//
//   Checkpoint cp = granular::capture(sim);          // particles incl. forces/torques of the last
//   cp.sections["study"] = ...;                      // evaluation, pair list + history, wall history,
//   granular::write_checkpoint("run/checkpoint.bin", cp);   // step, time; plus named blobs
//   ...
//   Checkpoint back = granular::read_checkpoint("run/checkpoint.bin");   // validated in full
//   granular::restore(sim, back);                    // Simulator::restore: no force re-evaluation
//
// File layout (little-endian on the platforms we build for; native doubles, bit-exact):
//   "GRANCKPT"  8 bytes magic
//   u32 format version (1), u32 byte-order mark 0x01020304
//   u64 payload size, u64 FNV-1a-64 checksum of the payload
//   payload: u32 section count, then per section: string name, string bytes
// Standard sections: "meta" (library version, free text), "particles", "pairs", "walls",
// "clock"; callers add their own (the run driver stores its phase, steady-state detector,
// averaged observables and coarse-graining averages; studies store their progress).
//
// Writing is atomic: the file is written to PATH.tmp, fsync'ed, renamed over PATH and the
// directory fsync'ed, so a crash or kill -9 at any moment leaves either the previous or the
// new checkpoint, never a partial one. Reading checks the magic, version, size and checksum
// and parses every section before anything is returned: a truncated or corrupted file throws
// file_error naming the file and what is wrong, and nothing is half-loaded.
#include <cerrno>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <fcntl.h>
#include <unistd.h>

#include <fmt/format.h>

#include "granular/binary_io.hpp"
#include "granular/error.hpp"
#include "granular/neighbour/pair_list.hpp"
#include "granular/particles.hpp"
#include "granular/version.hpp"

namespace granular {

struct Checkpoint {
    ParticleData particles;
    PairList pairs;
    std::vector<std::vector<Vec3>> wall_history;
    std::size_t step = 0;
    double time = 0.0;
    std::string library_version = version_string;
    /// Caller state by name (binary blobs), e.g. "driver", "cg_average", "study".
    std::map<std::string, std::string> sections;

    [[nodiscard]] bool has(const std::string& name) const { return sections.count(name) != 0; }
};

inline constexpr std::uint32_t checkpoint_format_version = 1;

namespace detail {
inline constexpr char checkpoint_magic[8] = {'G', 'R', 'A', 'N', 'C', 'K', 'P', 'T'};
inline constexpr std::size_t checkpoint_header_bytes = 8 + 4 + 4 + 8 + 8;

inline std::string serialise_particles(const ParticleData& p) {
    std::ostringstream os(std::ios::binary);
    using binary::put_vector;
    for (const auto* v : {&p.x, &p.y, &p.z, &p.vx, &p.vy, &p.vz, &p.wx, &p.wy, &p.wz, &p.fx, &p.fy, &p.fz, &p.tx,
                          &p.ty, &p.tz, &p.radius, &p.mass, &p.inv_mass, &p.inv_inertia})
        put_vector(os, *v);
    put_vector(os, p.species);
    put_vector(os, p.id);
    return std::move(os).str();
}
inline ParticleData parse_particles(const std::string& bytes) {
    std::istringstream is(bytes, std::ios::binary);
    ParticleData p;
    const char* names[] = {"x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz", "fx", "fy", "fz", "tx", "ty", "tz",
                           "radius", "mass", "inv_mass", "inv_inertia"};
    std::vector<double>* arrays[] = {&p.x,  &p.y,  &p.z,  &p.vx, &p.vy,     &p.vz,   &p.wx,       &p.wy,
                                     &p.wz, &p.fx, &p.fy, &p.fz, &p.tx,     &p.ty,   &p.tz,       &p.radius,
                                     &p.mass, &p.inv_mass, &p.inv_inertia};
    for (std::size_t k = 0; k < std::size(arrays); ++k)
        *arrays[k] = binary::get_vector<double>(is, std::string("particles.") + names[k]);
    p.species = binary::get_vector<int>(is, "particles.species");
    p.id = binary::get_vector<std::int64_t>(is, "particles.id");
    const std::size_t n = p.x.size();
    for (std::size_t k = 0; k < std::size(arrays); ++k)
        if (arrays[k]->size() != n)
            throw std::runtime_error(fmt::format("particles.{} has {} entries, particles.x has {}", names[k],
                                                 arrays[k]->size(), n));
    if (p.species.size() != n || p.id.size() != n)
        throw std::runtime_error("particles.species or particles.id has the wrong length");
    for (std::size_t i = 0; i < n; ++i)
        if (!(p.radius[i] > 0) || !(p.mass[i] > 0) || p.species[i] < 0)
            throw std::runtime_error(fmt::format("particle index {}: radius, mass or species out of range", i));
    return p;
}
inline std::string serialise_pairs(const PairList& pl) {
    std::ostringstream os(std::ios::binary);
    binary::put_vector(os, pl.first);
    binary::put_vector(os, pl.second);
    binary::put_vector(os, pl.history());  // one spring per pair (zero: none)
    return std::move(os).str();
}
inline PairList parse_pairs(const std::string& bytes, std::size_t particles) {
    std::istringstream is(bytes, std::ios::binary);
    PairList pl;
    pl.first = binary::get_vector<PairList::index_type>(is, "pairs.first");
    pl.second = binary::get_vector<PairList::index_type>(is, "pairs.second");
    const auto history = binary::get_vector<Vec3>(is, "pairs.history");
    if (pl.second.size() != pl.first.size() || history.size() != pl.first.size())
        throw std::runtime_error("pairs.first, pairs.second and pairs.history differ in length");
    pl.set_history(history);
    for (std::size_t k = 0; k < pl.size(); ++k)
        if (pl.first[k] >= pl.second[k] || pl.second[k] >= particles)
            throw std::runtime_error(fmt::format("pair {} = ({}, {}) is not a valid pair of {} particles", k,
                                                 pl.first[k], pl.second[k], particles));
    return pl;
}
inline std::string serialise_walls(const std::vector<std::vector<Vec3>>& w) {
    std::ostringstream os(std::ios::binary);
    binary::put<std::uint64_t>(os, w.size());
    for (const auto& h : w) binary::put_vector(os, h);
    return std::move(os).str();
}
inline std::vector<std::vector<Vec3>> parse_walls(const std::string& bytes, std::size_t particles) {
    std::istringstream is(bytes, std::ios::binary);
    const auto nw = binary::get<std::uint64_t>(is, "walls.count");
    if (nw > 64) throw std::runtime_error(fmt::format("walls.count = {} is outside [0, 64]", nw));
    std::vector<std::vector<Vec3>> w;
    for (std::uint64_t k = 0; k < nw; ++k) {
        w.push_back(binary::get_vector<Vec3>(is, fmt::format("walls[{}]", k)));
        if (w.back().size() != particles)
            throw std::runtime_error(fmt::format("walls[{}] holds {} particles, the state has {}", k,
                                                 w.back().size(), particles));
    }
    return w;
}

inline void write_all(int fd, const char* data, std::size_t n, const std::string& path) {
    while (n > 0) {
        const ssize_t w = ::write(fd, data, n);
        if (w < 0) {
            if (errno == EINTR) continue;
            throw file_error(fmt::format("{}: write failed: {}", path, std::strerror(errno)));
        }
        data += w;
        n -= static_cast<std::size_t>(w);
    }
}
} // namespace detail

/// Write `bytes` to `path` atomically and durably (PATH.tmp, fsync, rename, fsync of the folder).
inline void write_file_atomically(const std::string& path, std::string_view bytes) {
    const std::string tmp = path + ".tmp";
    const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd < 0) throw file_error(fmt::format("{}: cannot open for writing: {}", tmp, std::strerror(errno)));
    try {
        detail::write_all(fd, bytes.data(), bytes.size(), tmp);
        if (::fsync(fd) != 0) throw file_error(fmt::format("{}: fsync failed: {}", tmp, std::strerror(errno)));
    } catch (...) {
        ::close(fd);
        throw;
    }
    if (::close(fd) != 0) throw file_error(fmt::format("{}: close failed: {}", tmp, std::strerror(errno)));
    if (std::rename(tmp.c_str(), path.c_str()) != 0)
        throw file_error(fmt::format("{}: cannot rename {} into place: {}", path, tmp, std::strerror(errno)));
    auto dir = std::filesystem::path(path).parent_path();
    if (dir.empty()) dir = ".";
    const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (dfd >= 0) {
        ::fsync(dfd);
        ::close(dfd);
    }
}

/// The checkpoint as bytes (header + payload).
inline std::string serialise_checkpoint(const Checkpoint& cp) {
    std::map<std::string, std::string> s = cp.sections;
    for (const char* reserved : {"meta", "particles", "pairs", "walls", "clock"})
        if (s.count(reserved)) throw parameter_error(fmt::format("checkpoint section name '{}' is reserved", reserved));
    {
        std::ostringstream os(std::ios::binary);
        binary::put_string(os, cp.library_version);
        s["meta"] = std::move(os).str();
    }
    s["particles"] = detail::serialise_particles(cp.particles);
    s["pairs"] = detail::serialise_pairs(cp.pairs);
    s["walls"] = detail::serialise_walls(cp.wall_history);
    {
        std::ostringstream os(std::ios::binary);
        binary::put<std::uint64_t>(os, cp.step);
        binary::put<double>(os, cp.time);
        s["clock"] = std::move(os).str();
    }
    std::ostringstream payload(std::ios::binary);
    binary::put<std::uint32_t>(payload, static_cast<std::uint32_t>(s.size()));
    for (const auto& [name, bytes] : s) {
        binary::put_string(payload, name);
        binary::put_string(payload, bytes);
    }
    const std::string body = std::move(payload).str();
    std::ostringstream out(std::ios::binary);
    out.write(detail::checkpoint_magic, 8);
    binary::put<std::uint32_t>(out, checkpoint_format_version);
    binary::put<std::uint32_t>(out, 0x01020304u);
    binary::put<std::uint64_t>(out, body.size());
    binary::put<std::uint64_t>(out, binary::fnv1a(body));
    out.write(body.data(), static_cast<std::streamsize>(body.size()));
    return std::move(out).str();
}

/// Parse a checkpoint from bytes; `source` names the file in messages. Throws file_error.
inline Checkpoint parse_checkpoint(const std::string& bytes, const std::string& source) {
    auto fail = [&](const std::string& what) -> file_error {
        return file_error(fmt::format("{}: not a usable checkpoint: {}", source, what));
    };
    if (bytes.size() < detail::checkpoint_header_bytes)
        throw fail(fmt::format("truncated: {} bytes, shorter than the {}-byte header", bytes.size(),
                               detail::checkpoint_header_bytes));
    if (std::memcmp(bytes.data(), detail::checkpoint_magic, 8) != 0)
        throw fail("wrong magic bytes (not a granular checkpoint file)");
    std::uint32_t version, bom;
    std::uint64_t size, sum;
    std::memcpy(&version, bytes.data() + 8, 4);
    std::memcpy(&bom, bytes.data() + 12, 4);
    std::memcpy(&size, bytes.data() + 16, 8);
    std::memcpy(&sum, bytes.data() + 24, 8);
    if (bom != 0x01020304u) throw fail("written on a machine of the other byte order");
    if (version != checkpoint_format_version)
        throw fail(fmt::format("format version {} (this build reads version {})", version, checkpoint_format_version));
    const std::size_t have = bytes.size() - detail::checkpoint_header_bytes;
    if (size != have)
        throw fail(fmt::format("{}: the header announces {} payload bytes, the file holds {}",
                               have < size ? "truncated" : "trailing bytes", size, have));
    const std::string_view body(bytes.data() + detail::checkpoint_header_bytes, have);
    if (binary::fnv1a(body) != sum) throw fail("checksum mismatch (the file is corrupted)");
    try {
        std::istringstream is{std::string(body), std::ios::binary};
        const auto count = binary::get<std::uint32_t>(is, "section count");
        std::map<std::string, std::string> s;
        for (std::uint32_t k = 0; k < count; ++k) {
            std::string name = binary::get_string(is, "section name");
            s[name] = binary::get_string(is, "section " + name);
        }
        for (const char* need : {"meta", "particles", "pairs", "walls", "clock"})
            if (!s.count(need)) throw std::runtime_error(fmt::format("section '{}' is missing", need));
        Checkpoint cp;
        {
            std::istringstream m(s["meta"], std::ios::binary);
            cp.library_version = binary::get_string(m, "meta.library_version");
        }
        cp.particles = detail::parse_particles(s["particles"]);
        cp.pairs = detail::parse_pairs(s["pairs"], cp.particles.size());
        cp.wall_history = detail::parse_walls(s["walls"], cp.particles.size());
        {
            std::istringstream c(s["clock"], std::ios::binary);
            cp.step = binary::get<std::uint64_t>(c, "clock.step");
            cp.time = binary::get<double>(c, "clock.time");
        }
        for (const char* reserved : {"meta", "particles", "pairs", "walls", "clock"}) s.erase(reserved);
        cp.sections = std::move(s);
        return cp;
    } catch (const file_error&) {
        throw;
    } catch (const std::exception& e) {
        throw fail(e.what());
    }
}

inline void write_checkpoint(const std::string& path, const Checkpoint& cp) {
    write_file_atomically(path, serialise_checkpoint(cp));
}

inline Checkpoint read_checkpoint(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw file_error(fmt::format("{}: cannot open checkpoint file", path));
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (in.bad()) throw file_error(fmt::format("{}: read error", path));
    return parse_checkpoint(bytes, path);
}

/// Everything of a simulator's state that a continuation needs (see Simulator::restore).
template <class Sim>
Checkpoint capture(const Sim& sim) {
    Checkpoint cp;
    cp.particles = sim.particles();
    cp.pairs.first = sim.pairs().first;
    cp.pairs.second = sim.pairs().second;
    cp.pairs.set_history(sim.pairs().history());
    cp.wall_history = sim.wall_history();
    cp.step = sim.step_count();
    cp.time = sim.time();
    return cp;
}

/// Put a checkpoint's state back into `sim` (bit-identical continuation). The particle count
/// must match the simulator's walls; throws parameter_error otherwise (sim is then unchanged).
template <class Sim>
void restore(Sim& sim, const Checkpoint& cp) {
    sim.restore(cp.particles, cp.pairs, cp.wall_history, cp.step, cp.time);
}

} // namespace granular

// Malformed input files (issue 7): state files and fields CSV files that are truncated, have
// the wrong column count, non-numeric or non-finite values, duplicate ids or grid points,
// overlapping particles or particles outside the cell are refused, and the message names the
// file and the line.
#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <sstream>
#include <string>

#include <granular/bench_state.hpp>
#include <granular/chute.hpp>
#include <granular/kinetic_theory.hpp>
#include <granular/state_check.hpp>

#include "support/refused.hpp"

using namespace granular;
namespace fs = std::filesystem;
namespace kt = granular::kinetic_theory;

namespace {

using testing::refused;

StateFile state(const std::string& text, const std::string& name = "mem_state.txt") {
    std::istringstream in(text);
    return read_state(in, name);
}

kt::FieldsTable csv(const std::string& text, const std::string& name = "mem.csv") {
    std::istringstream in(text);
    return kt::parse_fields_csv(in, name);
}

const std::string good1 = "1 0.5 1 1 1 1 0 0 0 0 0 0\n";
const std::string good2 = "2 0.5 1 3 1 1 0 0 0 0 0 0\n";

fs::path scratch_file(const std::string& name) {
    const fs::path d = fs::path(GRANULAR_BINARY_DIR) / "test_input_files";
    fs::create_directories(d);
    return d / name;
}

} // namespace

// =======================================================================================
// State files: read_state (file_error "NAME:LINE: ...")
// =======================================================================================

TEST_CASE("state file: the stream reader records source and lines", "[state][io]") {
    const auto s = state("# header\n\n" + good1 + "# between\n" + good2, "x.txt");
    CHECK(s.source == "x.txt");
    REQUIRE(s.particles.size() == 2);
    CHECK(s.line == std::vector<std::size_t>{3, 5});
    CHECK(s.header == std::vector<std::string>{" header", " between"});
}

TEST_CASE("state file: truncated in the middle of a line (no final newline)", "[state][io]") {
    refused<file_error>([] { state(good1 + "2 0.5 1 3 1 1 0 0 0 0 0 0.12", "cut.txt"); },
                        {"cut.txt:2", "no terminating newline", "truncated"});
}

TEST_CASE("state file: truncated after a whole line (particle_count header)", "[state][io]") {
    ChuteParameters c = ChuteParameters::monodisperse();
    c.length = 6;
    c.width = 6;
    c.hold_up = 1;
    const auto p = make_chute_particles(c);
    const fs::path f = scratch_file("truncated_state.txt");
    write_state(f.string(), p, {" test"});
    CHECK(read_state(f.string()).particles.size() == p.size());  // the full file reads
    // drop the last three lines
    std::ifstream in(f);
    std::string all((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    for (int k = 0; k < 3; ++k) all.erase(all.find_last_of('\n', all.size() - 2) + 1);
    std::ofstream(f) << all;
    refused<file_error>([&] { read_state(f.string()); },
                        {f.string() + ":", fmt::format("{} particle lines", p.size() - 3),
                         fmt::format("declares particle_count = {}", p.size()), "truncated"});
}

TEST_CASE("state file: wrong column count", "[state][io]") {
    refused<file_error>([] { state(good1 + "2 0.5 1 3 1 1 0 0 0 0 0\n"); },
                        {"mem_state.txt:2", "expected 12 or 13 columns", "found 11"});
    refused<file_error>([] { state(good1 + "2 0.5 1 3 1 1 0 0 0 0 0 0 1\n"); },
                        {"mem_state.txt:2", "13 columns, but earlier lines have 12"});
}

TEST_CASE("state file: non-numeric value", "[state][io]") {
    refused<file_error>([] { state(good1 + "2 0.5 1 3 1 1 0 fast 0 0 0 0\n"); },
                        {"mem_state.txt:2", "column 8 (vy) = 'fast' is not a finite number"});
    refused<file_error>([] { state(good1 + "2 0.5 1 3 1 1,5 0 0 0 0 0 0\n"); }, {":2", "'1,5'"});
}

TEST_CASE("state file: NaN and infinity", "[state][io]") {
    refused<file_error>([] { state(good1 + "2 0.5 1 3 nan 1 0 0 0 0 0 0\n"); },
                        {"mem_state.txt:2", "column 5 (y) = 'nan' is not a finite number"});
    refused<file_error>([] { state("1 0.5 1 1 1 1 0 0 inf 0 0 0\n"); }, {"mem_state.txt:1", "(vz) = 'inf'"});
}

TEST_CASE("state file: duplicate id", "[state][io]") {
    refused<file_error>([] { state(good1 + good2 + "1 0.5 1 5 1 1 0 0 0 0 0 0\n"); },
                        {"mem_state.txt:3", "duplicate id 1 (first on line 1)"});
}

TEST_CASE("state file: id, radius, mass and species ranges", "[state][io]") {
    refused<file_error>([] { state("1.5 0.5 1 1 1 1 0 0 0 0 0 0\n"); }, {":1", "id = '1.5' is not an integer"});
    refused<file_error>([] { state("1 0 1 1 1 1 0 0 0 0 0 0\n"); }, {":1", "radius = 0", "(0, inf)"});
    refused<file_error>([] { state("1 0.5 -1 1 1 1 0 0 0 0 0 0\n"); }, {":1", "mass = -1", "(0, inf)"});
    refused<file_error>([] { state("1 0.5 1 1 1 1 0 0 0 0 0 0 0.5\n"); }, {":1", "species = '0.5'", "[0, 1000]"});
    refused<file_error>([] { state("1 0.5 1 1 1 1 0 0 0 0 0 0 -1\n"); }, {":1", "species = '-1'"});
}

TEST_CASE("state file: empty, comments only, missing", "[state][io]") {
    refused<file_error>([] { state(""); }, {"mem_state.txt", "no particle lines"});
    refused<file_error>([] { state("# only\n# comments\n"); }, {"mem_state.txt:2", "no particle lines"});
    refused<file_error>([] { read_state("/nonexistent/state.txt"); }, {"/nonexistent/state.txt", "cannot open"});
}

TEST_CASE("state file: CRLF line ends and tabs are accepted", "[state][io]") {
    const auto s = state("# h\r\n1\t0.5 1 1 1 1 0 0 0 0 0 0\r\n");
    REQUIRE(s.particles.size() == 1);
    CHECK(s.particles.radius[0] == 0.5);
}

// =======================================================================================
// State geometry: validate_state_geometry (file_error "NAME:LINE: ...")
// =======================================================================================

TEST_CASE("state geometry: a valid state passes, with and without line numbers", "[state][geometry]") {
    const auto s = state(good1 + good2 + "3 0.5 1 9.7 1 1 0 0 0 0 0 0\n");
    CHECK_NOTHROW(validate_state_geometry(s, ChuteBoundary(10, 10, 35)));
    // particles 1 and 3 are 1.3 apart through the periodic boundary: no overlap
    CHECK_NOTHROW(validate_state_geometry(s.particles, ChuteBoundary(10, 10, 35)));
    // touching the walls within the tolerance is fine
    const auto t = state("1 0.5 1 1 0.49 0.48 0 0 0 0 0 0\n2 0.5 1 1 9.51 3 0 0 0 0 0 0\n");
    CHECK_NOTHROW(validate_state_geometry(t, ChuteBoundary(10, 10, 35)));
}

TEST_CASE("state geometry: overlapping particles beyond the tolerance", "[state][geometry]") {
    const auto s = state(good1 + good2 + "3 0.5 1 1.9 1.1 1 0 0 0 0 0 0\n", "ov.txt");
    refused<file_error>([&] { validate_state_geometry(s, ChuteBoundary(10, 10, 35)); },
                        {"ov.txt:3", "particle id 3 overlaps particle id 1 (line 1)", "overlap / smaller radius = 0.189",
                         "[0, overlap_tolerance = 0.05]"});
    CHECK_NOTHROW(validate_state_geometry(s, ChuteBoundary(10, 10, 35), 0.2));
    // without line numbers the index is named
    refused<file_error>([&] { validate_state_geometry(s.particles, ChuteBoundary(10, 10, 35), 0.05, "p"); },
                        {"p: particle index 2", "(index 0)"});
}

TEST_CASE("state geometry: overlap through the periodic boundary", "[state][geometry]") {
    const auto s = state("1 0.5 1 0.2 5 1 0 0 0 0 0 0\n2 0.5 1 5 5 1 0 0 0 0 0 0\n3 0.5 1 9.5 5 1 0 0 0 0 0 0\n",
                         "per.txt");
    refused<file_error>([&] { validate_state_geometry(s, ChuteBoundary(10, 10, 35)); },
                        {"per.txt:3", "particle id 3 overlaps particle id 1", "= 0.6"});
}

TEST_CASE("state geometry: many particles, one overlap found by the cell search", "[state][geometry]") {
    ChuteParameters c = ChuteParameters::monodisperse();
    c.length = 10;
    c.width = 10;
    c.hold_up = 3;
    auto p = make_chute_particles(c);
    CHECK_NOTHROW(validate_state_geometry(p, ChuteBoundary(10, 10, 35)));
    const std::size_t k = p.size() / 2;
    p.x[k + 7] = p.x[k];  // on top of particle k, same size: overlaps k only
    p.y[k + 7] = p.y[k];
    p.z[k + 7] = p.z[k];
    p.radius[k + 7] = p.radius[k];
    refused<file_error>([&] { validate_state_geometry(p, ChuteBoundary(10, 10, 35)); },
                        {fmt::format("particle id {} overlaps particle id {}", p.id[k + 7], p.id[k])});
}

TEST_CASE("state geometry: particles outside the cell", "[state][geometry]") {
    const ChuteBoundary b(10, 10, 35);
    refused<file_error>([&] { validate_state_geometry(state(good1 + "2 0.5 1 12 1 1 0 0 0 0 0 0\n", "a.txt"), b); },
                        {"a.txt:2", "particle id 2 is outside the cell", "x = 12", "[0, L = 10]"});
    refused<file_error>([&] { validate_state_geometry(state(good1 + "2 0.5 1 -1 1 1 0 0 0 0 0 0\n", "b.txt"), b); },
                        {"b.txt:2", "x = -1"});
    refused<file_error>([&] { validate_state_geometry(state(good1 + "2 0.5 1 3 -2 1 0 0 0 0 0 0\n", "c.txt"), b); },
                        {"c.txt:2", "outside the cell, beyond the side wall y = 0", "overlap / radius = 5"});
    refused<file_error>([&] { validate_state_geometry(state(good1 + "2 0.5 1 3 11 1 0 0 0 0 0 0\n", "d.txt"), b); },
                        {"d.txt:2", "beyond the side wall y = W = 10"});
    refused<file_error>([&] { validate_state_geometry(state(good1 + "2 0.5 1 3 5 -0.2 0 0 0 0 0 0\n", "e.txt"), b); },
                        {"e.txt:2", "beyond the floor z = 0", "overlap / radius = 1.4"});
}

TEST_CASE("state geometry: wall overlap beyond the tolerance", "[state][geometry]") {
    const auto s = state(good1 + "2 0.5 1 3 5 0.4 0 0 0 0 0 0\n", "w.txt");
    refused<file_error>([&] { validate_state_geometry(s, ChuteBoundary(10, 10, 35)); },
                        {"w.txt:2", "is overlapping the floor z = 0", "overlap / radius = 0.2",
                         "[0, overlap_tolerance = 0.05]"});
}

TEST_CASE("state geometry: the shared LAMMPS state passes, and setup_from_state_file checks it", "[state][geometry]") {
    const std::string bench = std::string(GRANULAR_SHARED_DIR) + "/bench/chute35_mono_state.txt";
    if (!std::ifstream(bench)) {
        WARN("shared bench state not found at " << bench);
        return;
    }
    const auto s = read_state(bench);
    CHECK_NOTHROW(validate_state_geometry(s, ChuteBoundary(20, 40, 35)));
    // made for L = 20, W = 40: a narrower cell puts particles outside it
    refused<file_error>([&] { validate_state_geometry(s, ChuteBoundary(10, 40, 35)); },
                        {bench + ":", "is outside the cell", "[0, L = 10]"});
    CHECK_NOTHROW(setup_from_state_file(bench));
    // a strict tolerance refuses the flowing state (overlaps of ~1e-3 of the radius)
    refused<file_error>([&] { setup_from_state_file(bench, 1e-4); }, {bench + ":", "overlap_tolerance = 0.0001"});
}

// =======================================================================================
// Fields CSV: parse_fields_csv / read_fields_csv (std::runtime_error "NAME:LINE: ...")
// =======================================================================================

TEST_CASE("fields CSV: truncated (cut mid-line, missing rows)", "[csv][io]") {
    using E = std::runtime_error;
    refused<E>([] { csv("y,z,T\n0,0,1\n0,1,1\n1,0,1\n1,1,0.5", "cut.csv"); },
               {"cut.csv:5", "no terminating newline", "truncated"});
    refused<E>([] { csv("y,z,T\n0,0,1\n0,1,1\n1,0,1\n1,1\n", "cut2.csv"); }, {"cut2.csv:5", "expected 3", "found 2"});
    refused<E>([] { csv("y,z,T\n0,0,1\n0,1,1\n1,0,1\n", "rows.csv"); }, {"rows.csv:4", "do not form a full grid"});
}

TEST_CASE("fields CSV: wrong column count", "[csv][io]") {
    refused<std::runtime_error>([] { csv("y,z,T\n0,0,1,7\n", "cols.csv"); },
                                {"cols.csv:2", "expected 3 comma-separated values", "header on line 1", "found 4"});
}

TEST_CASE("fields CSV: non-numeric value", "[csv][io]") {
    refused<std::runtime_error>([] { csv("# c\ny,z,T\n0,0,hot\n", "nn.csv"); },
                                {"nn.csv:3", "column 'T': 'hot' is not a number"});
}

TEST_CASE("fields CSV: NaN coordinates refused, NaN fields accepted", "[csv][io]") {
    refused<std::runtime_error>([] { csv("y,z,T\nnan,0,1\n", "nan.csv"); }, {"nan.csv:2", "'y' must be finite"});
    refused<std::runtime_error>([] { csv("y,z,T\n0,-inf,1\n", "inf.csv"); }, {"inf.csv:2", "'z' must be finite"});
    const auto t = csv("y,z,T\n0,0,nan\n");
    CHECK(std::isnan(t.field("T")(0, 0)));
}

TEST_CASE("fields CSV: duplicate grid point (the CSV's duplicate id)", "[csv][io]") {
    refused<std::runtime_error>([] { csv("y,z,T\n0,0,1\n0,1,1\n0,0,2\n1,1,1\n", "dup.csv"); },
                                {"dup.csv:4", "duplicate grid point (y = 0, z = 0), first on line 2"});
}

TEST_CASE("fields CSV: header problems and missing file", "[csv][io]") {
    using E = std::runtime_error;
    refused<E>([] { csv("", "empty.csv"); }, {"empty.csv:0", "no header row"});
    refused<E>([] { csv("y,T\n0,1\n", "noz.csv"); }, {"noz.csv:1", "required column 'z' is missing"});
    refused<E>([] { csv("y,z,y\n0,0,1\n", "dupcol.csv"); }, {"dupcol.csv:1", "duplicate column 'y'"});
    refused<E>([] { kt::read_fields_csv("/nonexistent/fields.csv"); }, {"/nonexistent/fields.csv", "cannot open"});
}

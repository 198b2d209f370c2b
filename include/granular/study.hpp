#pragma once
// Building blocks of the paper's studies (examples/regime_map, composition_sweep,
// theory_comparison) and of granular-chute: scales, cases, resumable case runs, output folders.
//
// A study is a list of cases (one chute run each). run_cases() runs them (optionally several at
// once), each in OUTPUT/<case>/ through the RunDriver; a case that finished earlier (its
// result.json exists, same parameters) is skipped and its result re-read, a case with a
// checkpoint resumes from it, so a study interrupted at any point (even kill -9) continues where
// it stopped when the same command is run again. Every case folder holds timeseries.csv,
// steady_state.csv, fields.csv/.vti, final_state.txt and result.json (all written
// atomically; result.json last).
#include <algorithm>
#include <atomic>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <fmt/format.h>

#include "granular/chute.hpp"
#include "granular/coarse_graining.hpp"
#include "granular/run_driver.hpp"
#include "granular/version.hpp"

namespace granular::study {

namespace fs = std::filesystem;

// ---------------------------------------------------------------------------------------------
// Scales
// ---------------------------------------------------------------------------------------------

enum class Scale { tiny, reduced, paper };

inline Scale parse_scale(const std::string& s) {
    if (s == "tiny") return Scale::tiny;
    if (s == "reduced") return Scale::reduced;
    if (s == "paper") return Scale::paper;
    throw parameter_error(fmt::format("--scale = '{}' is not one of the allowed values: tiny, reduced, paper", s));
}

/// Cell, time step and run plan of a scale. Studies may change the times per study.
struct ScaleSettings {
    std::string name;
    std::string description;
    double length = 20, width = 40, hold_up = 6, dt = 2e-5;
    double grid_spacing = 0.25;  ///< coarse-graining grid [D]
    RunPlan plan;
};

/// paper: the paper's cell and times. reduced: a quarter of the cell area, H = 4 and tens of time
/// units (minutes on 2 cores, far from the paper's steady states). tiny: seconds, for tests.
inline ScaleSettings scale_settings(Scale s) {
    ScaleSettings c;
    switch (s) {
    case Scale::paper:
        c.name = "paper";
        c.description = "paper scale: L = 20, W = 40, H = 6, dt = 2e-5, transient up to 1000 time units "
                        "(steady-state windows of 50), fields averaged over 200";
        c.plan.max_transient = 1000;
        c.plan.average_time = 200;
        c.plan.steady.window = 50;
        c.plan.sample_every = 0.1;
        c.plan.cg_every = 0.2;
        c.plan.checkpoint_every = 10;
        c.plan.snapshots_per_block = 50;
        break;
    case Scale::reduced:
        c.name = "reduced";
        c.length = 10;
        c.width = 20;
        c.hold_up = 4;
        c.description = "reduced scale: L = 10, W = 20, H = 4, dt = 2e-5, transient up to 20 time units "
                        "(steady-state windows of 2.5), fields averaged over 5; NOT the paper's steady states";
        c.plan.max_transient = 20;
        c.plan.average_time = 5;
        c.plan.steady.window = 2.5;
        c.plan.sample_every = 0.05;
        c.plan.cg_every = 0.1;
        c.plan.checkpoint_every = 5;
        c.plan.snapshots_per_block = 10;
        break;
    case Scale::tiny:
        c.name = "tiny";
        c.length = 5;
        c.width = 6;
        c.hold_up = 2;
        c.grid_spacing = 0.5;
        c.description = "tiny scale (tests only): L = 5, W = 6, H = 2, dt = 2e-5, transient up to 0.4 time "
                        "units, fields averaged over 0.2";
        c.plan.max_transient = 0.4;
        c.plan.average_time = 0.2;
        c.plan.steady.window = 0.1;
        c.plan.sample_every = 0.01;
        c.plan.cg_every = 0.02;
        c.plan.checkpoint_every = 0.1;
        c.plan.snapshots_per_block = 2;
        break;
    }
    return c;
}

// ---------------------------------------------------------------------------------------------
// Records (flat JSON objects, numbers written with 17 digits so they read back exactly)
// ---------------------------------------------------------------------------------------------

class Record {
public:
    void set(const std::string& key, double v) { put(key, std::isfinite(v) ? fmt::format("{:.17g}", v) : "null"); }
    void set(const std::string& key, int v) { put(key, fmt::format("{}", v)); }
    void set(const std::string& key, std::size_t v) { put(key, fmt::format("{}", v)); }
    void set(const std::string& key, bool v) { put(key, v ? "true" : "false"); }
    void set(const std::string& key, const std::string& v) { put(key, quote(v)); }
    void set(const std::string& key, const char* v) { put(key, quote(v)); }
    /// A raw JSON value (nested object or array).
    void set_raw(const std::string& key, std::string json) { put(key, std::move(json)); }

    [[nodiscard]] bool has(const std::string& key) const { return find(key) != nullptr; }
    [[nodiscard]] double number(const std::string& key) const {
        const std::string* v = find(key);
        if (!v) throw parameter_error(fmt::format("record: no key '{}'", key));
        if (*v == "null") return std::numeric_limits<double>::quiet_NaN();
        if (*v == "true") return 1;
        if (*v == "false") return 0;
        double d = 0;
        const auto r = std::from_chars(v->data(), v->data() + v->size(), d);
        if (r.ec != std::errc() || r.ptr != v->data() + v->size())
            throw parameter_error(fmt::format("record: '{}' = {} is not a number", key, *v));
        return d;
    }
    [[nodiscard]] std::string text(const std::string& key) const {
        const std::string* v = find(key);
        if (!v) throw parameter_error(fmt::format("record: no key '{}'", key));
        return unquote(*v);
    }
    /// The value as written in a CSV cell (numbers as they are, strings unquoted, null as nan).
    [[nodiscard]] std::string cell(const std::string& key) const {
        const std::string* v = find(key);
        if (!v || *v == "null") return "nan";
        return (*v)[0] == '"' ? unquote(*v) : *v;
    }
    [[nodiscard]] std::string json(int indent = 2) const {
        std::string s = "{\n";
        for (std::size_t k = 0; k < items_.size(); ++k)
            s += fmt::format("{:{}}{}: {}{}\n", "", indent, quote(items_[k].first), items_[k].second,
                             k + 1 < items_.size() ? "," : "");
        return s + "}\n";
    }
    [[nodiscard]] const std::vector<std::pair<std::string, std::string>>& items() const noexcept { return items_; }

    /// Parse a flat JSON object written by json() (strings, numbers, true/false/null).
    static Record parse(const std::string& text, const std::string& source) {
        Record r;
        std::size_t i = 0;
        auto fail = [&](const std::string& what) -> file_error {
            std::size_t line = 1 + static_cast<std::size_t>(std::count(text.begin(), text.begin() + static_cast<long>(std::min(i, text.size())), '\n'));
            return file_error(fmt::format("{}:{}: {}", source, line, what));
        };
        auto ws = [&] { while (i < text.size() && std::isspace(static_cast<unsigned char>(text[i]))) ++i; };
        auto str = [&]() {
            if (i >= text.size() || text[i] != '"') throw fail("expected a string");
            const std::size_t b = i++;
            while (i < text.size() && text[i] != '"') i += text[i] == '\\' ? 2 : 1;
            if (i >= text.size()) throw fail("unterminated string");
            ++i;
            return text.substr(b, i - b);
        };
        ws();
        if (i >= text.size() || text[i++] != '{') throw fail("expected '{'");
        ws();
        if (i < text.size() && text[i] == '}') return r;
        while (true) {
            ws();
            const std::string key = unquote(str());
            ws();
            if (i >= text.size() || text[i++] != ':') throw fail("expected ':'");
            ws();
            std::string value;
            if (i < text.size() && text[i] == '"') value = str();
            else {
                const std::size_t b = i;
                while (i < text.size() && text[i] != ',' && text[i] != '}' && !std::isspace(static_cast<unsigned char>(text[i]))) ++i;
                value = text.substr(b, i - b);
                if (value.empty() || value[0] == '{' || value[0] == '[') throw fail("expected a flat value for '" + key + "'");
            }
            r.put(key, value);
            ws();
            if (i >= text.size()) throw fail("unexpected end (truncated file?)");
            if (text[i] == ',') { ++i; continue; }
            if (text[i] == '}') break;
            throw fail("expected ',' or '}'");
        }
        return r;
    }
    static Record read(const std::string& path) {
        std::ifstream in(path);
        if (!in) throw file_error(fmt::format("{}: cannot open", path));
        std::stringstream ss;
        ss << in.rdbuf();
        return parse(ss.str(), path);
    }
    void write(const std::string& path) const { write_file_atomically(path, json()); }

    static std::string quote(std::string_view s) {
        std::string q = "\"";
        for (char ch : s) {
            if (ch == '"' || ch == '\\') { q += '\\'; q += ch; }
            else if (ch == '\n') q += "\\n";
            else q += ch;
        }
        return q + "\"";
    }
    static std::string unquote(const std::string& q) {
        if (q.size() < 2 || q.front() != '"') return q;
        std::string s;
        for (std::size_t k = 1; k + 1 < q.size(); ++k) {
            if (q[k] == '\\' && k + 2 < q.size()) { ++k; s += q[k] == 'n' ? '\n' : q[k]; }
            else s += q[k];
        }
        return s;
    }

private:
    void put(const std::string& key, std::string v) {
        for (auto& it : items_)
            if (it.first == key) { it.second = std::move(v); return; }
        items_.emplace_back(key, std::move(v));
    }
    [[nodiscard]] const std::string* find(const std::string& key) const {
        for (const auto& it : items_)
            if (it.first == key) return &it.second;
        return nullptr;
    }
    std::vector<std::pair<std::string, std::string>> items_;
};

// ---------------------------------------------------------------------------------------------
// Cases
// ---------------------------------------------------------------------------------------------

/// One chute run of a study.
struct CaseSpec {
    std::string name;            ///< folder name, e.g. "bi_theta35"
    ChuteParameters chute;
    double mu_gg = paper_grain_grain().friction;
    double dt = 2e-5;
    double skin = default_verlet_skin;
    double grid_spacing = 0.25;
    double zmax = -1;            ///< top of the coarse-graining grid; < 0: 4 H + 4
    std::string state;           ///< start from this state file instead of the lattice (optional)
    RunPlan plan;

    [[nodiscard]] double grid_top() const { return zmax > 0 ? zmax : 4 * chute.hold_up + 4; }
    /// Check every parameter (before anything is written); throws parameter_error.
    void validate() const {
        chute.validate();
        plan.validate();
        require_positive("dt", dt);
        require_positive("skin", skin);
        require_positive("grid", grid_spacing);
        (void)paper_materials(mu_gg);
        if (plan.steady.window < plan.sample_every)
            throw parameter_error(fmt::format("steady window = {:g} is outside the allowed range [sample interval = "
                                              "{:g}, inf)", plan.steady.window, plan.sample_every));
    }
    [[nodiscard]] double cutoff() const {
        return cg::default_cutoff(0.5 * chute.diameter_small, 0.5 * chute.diameter_large);
    }
    /// Every parameter that changes the result, to 17 digits, and the Verlet skin (which does
    /// not: it is left out where fingerprints are compared, result_fingerprint).
    [[nodiscard]] std::string fingerprint() const {
        const auto& c = chute;
        return fmt::format("granular {} | angle={:.17g} L={:.17g} W={:.17g} H={:.17g} dS={:.17g} dL={:.17g} "
                           "phiS={:.17g} poly={:.17g} rho={:.17g} v0={:.17g} drop={:.17g} gap={:.17g} jitter={:.17g} "
                           "seed={} mu_gg={:.17g} dt={:.17g} skin={:.17g} grid={:.17g} zmax={:.17g} state={}",
                           version_string, c.angle, c.length, c.width, c.hold_up, c.diameter_small, c.diameter_large,
                           c.small_fraction, c.polydispersity, c.density, c.initial_velocity, c.drop_height,
                           c.lattice_gap, c.lattice_jitter, c.seed, mu_gg, dt, skin, grid_spacing, grid_top(), state);
    }
};

struct StudyOptions {
    std::string output = "out/study";
    bool quiet = false;
    bool fresh = false;             ///< ignore (delete) earlier results and checkpoints of the cases
    bool keep_checkpoints = false;  ///< keep each case's last checkpoint after it finished
    int jobs = 1;                   ///< cases run at the same time (one core each)
};

/// JSON of a case's set-up (materials included).
inline std::string case_json(const CaseSpec& s) {
    const auto& c = s.chute;
    const MaterialTable m = paper_materials(s.mu_gg);
    const auto& gg = m.pair(0, 0);
    const auto& gw = m.wall(0);
    return fmt::format(
        "{{\"name\": \"{}\", \"angle\": {:.17g}, \"length\": {:.17g}, \"width\": {:.17g}, \"hold_up\": {:.17g}, "
        "\"diameter_small\": {:.17g}, \"diameter_large\": {:.17g}, \"small_fraction\": {:.17g}, "
        "\"polydispersity\": {:.17g}, \"density\": {:.17g}, \"initial_velocity\": {:.17g}, \"drop_height\": {:.17g}, "
        "\"seed\": {}, \"state\": {}, \"dt\": {:.17g}, \"skin\": {:.17g}, "
        "\"grain_grain\": {{\"kn\": {:.17g}, \"en\": {:.17g}, \"et\": {:.17g}, \"mu\": {:.17g}, \"kt\": {:.17g}}}, "
        "\"grain_wall\": {{\"kn\": {:.17g}, \"en\": {:.17g}, \"et\": {:.17g}, \"mu\": {:.17g}, \"kt\": {:.17g}}}, "
        "\"coarse_graining\": {{\"coordinates\": \"YZ\", \"kernel\": \"Lucy\", \"cutoff\": {:.17g}, "
        "\"grid_spacing\": {:.17g}, \"zmax\": {:.17g}}}, "
        "\"plan\": {{\"max_transient\": {:.17g}, \"average_time\": {:.17g}, \"sample_every\": {:.17g}, "
        "\"cg_every\": {:.17g}, \"checkpoint_every\": {:.17g}, \"detect_steady\": {}, \"steady_window\": {:.17g}, "
        "\"steady_tolerance\": {:.17g}, \"steady_consecutive\": {}, \"snapshots_per_block\": {}}}}}",
        s.name, c.angle, c.length, c.width, c.hold_up, c.diameter_small, c.diameter_large, c.small_fraction,
        c.polydispersity, c.density, c.initial_velocity, c.drop_height, c.seed, Record::quote(s.state), s.dt, s.skin,
        gg.normal_stiffness, gg.normal_restitution, gg.tangential_restitution, gg.friction, tangential_stiffness(gg),
        gw.normal_stiffness, gw.normal_restitution, gw.tangential_restitution, gw.friction, tangential_stiffness(gw),
        s.cutoff(), s.grid_spacing, s.grid_top(), s.plan.max_transient, s.plan.average_time, s.plan.sample_every,
        s.plan.cg_every, s.plan.checkpoint_every, s.plan.detect_steady, s.plan.steady.window, s.plan.steady.tolerance,
        s.plan.steady.consecutive, s.plan.snapshots_per_block);
}

/// parameters.json of a study: program, version, scale, command line, study parameters, cases.
inline void write_parameters(const std::string& path, const std::string& program, const ScaleSettings& scale,
                             const std::string& command_line, const Record& study,
                             const std::vector<CaseSpec>& cases) {
    for (const auto& c : cases) c.validate();  // refuse bad input before writing anything
    std::string s = "{\n";
    s += fmt::format("  \"program\": {},\n  \"library\": \"granular\",\n  \"version\": \"{}\",\n", Record::quote(program),
                     version_string);
    s += fmt::format("  \"scale\": {},\n  \"scale_description\": {},\n  \"command_line\": {},\n",
                     Record::quote(scale.name), Record::quote(scale.description), Record::quote(command_line));
    s += "  \"study\": {";
    for (std::size_t k = 0; k < study.items().size(); ++k)
        s += fmt::format("{}{}: {}", k ? ", " : "", Record::quote(study.items()[k].first), study.items()[k].second);
    s += "},\n  \"cases\": [\n";
    for (std::size_t k = 0; k < cases.size(); ++k)
        s += "    " + case_json(cases[k]) + (k + 1 < cases.size() ? ",\n" : "\n");
    s += "  ]\n}\n";
    fs::create_directories(fs::path(path).parent_path());
    write_file_atomically(path, s);
}

/// A case's folder, OUTPUT/<case name>, and its result record in it (written last by
/// run_case; a study that redoes an analysis of a finished case re-writes it).
inline std::string case_folder(const StudyOptions& opt, const CaseSpec& spec) { return opt.output + "/" + spec.name; }
inline std::string case_result_path(const StudyOptions& opt, const CaseSpec& spec) {
    return case_folder(opt, spec) + "/result.json";
}

/// Called after a case finished, before result.json is written: add study-specific entries.
using Analyse = std::function<void(const CaseSpec&, const RunResult&, const std::string& folder, Record&)>;

/// Run one case in OUTPUT/<name>/ (or skip / resume it, see the file comment).
inline Record run_case(const CaseSpec& spec, const StudyOptions& opt, const Analyse& analyse = {},
                       bool line_progress = false) {
    const std::string folder = case_folder(opt, spec);
    const std::string result_path = case_result_path(opt, spec);
    const std::string fp = spec.fingerprint();
    if (opt.fresh && fs::exists(folder)) fs::remove_all(folder);
    if (fs::exists(result_path)) {
        Record r = Record::read(result_path);
        if (!r.has("fingerprint") || result_fingerprint(r.text("fingerprint")) != result_fingerprint(fp + " | " + spec.plan.fingerprint()))
            throw file_error(fmt::format("{}: this case finished earlier with other parameters; use --fresh or "
                                         "another --output", result_path));
        if (!opt.quiet) fmt::print(stderr, "[{}] finished earlier, result read from {}\n", spec.name, result_path);
        return r;
    }
    fs::create_directories(folder);
    ParticleData particles;
    if (!spec.state.empty()) {
        const double threshold = 0.25 * (spec.chute.diameter_small + spec.chute.diameter_large);
        particles = read_state(spec.state, species_by_radius(threshold)).particles;
    } else {
        particles = make_chute_particles(spec.chute);
    }
    ChuteSimulation sim(std::move(particles), ChuteBoundary(spec.chute.length, spec.chute.width, spec.chute.angle),
                        paper_materials(spec.mu_gg), SimulationOptions{spec.dt}, VerletList(spec.skin));
    cg::CoarseGrainer<cg::YZ, cg::Lucy> cgr(cg::Domain::chute(spec.chute.length, spec.chute.width, spec.grid_top()),
                                            {.cutoff = spec.cutoff(), .grid_spacing = spec.grid_spacing});
    RunDriver driver(sim, cgr, spec.plan, folder, fp, Progress(opt.quiet, spec.name, line_progress));
    if (driver.resume() && !opt.quiet)
        fmt::print(stderr, "[{}] resumed from {} at t = {:g}\n", spec.name, driver.checkpoint_path(), sim.time());
    const RunResult r = driver.run();
    Record rec;
    rec.set("name", spec.name);
    rec.set("fingerprint", driver.fingerprint());
    rec.set("angle", spec.chute.angle);
    rec.set("small_fraction", spec.chute.small_fraction);
    rec.set("diameter_small", spec.chute.diameter_small);
    rec.set("diameter_large", spec.chute.diameter_large);
    rec.set("particles", r.particles);
    rec.set("steady_reached", r.steady_reached);
    rec.set("steady_time", r.steady_time);
    rec.set("transient_end", r.transient_end);
    rec.set("end_time", r.end_time);
    rec.set("max_transient", spec.plan.max_transient);
    rec.set("average_time", spec.plan.average_time);
    rec.set("samples_averaged", r.samples_averaged);
    rec.set("cg_snapshots", r.fields.snapshots);
    rec.set("com_height", r.mean.com_height);
    rec.set("com_height_small", r.mean.com_height_small);
    rec.set("com_height_large", r.mean.com_height_large);
    rec.set("mean_vx", r.mean.mean_vx);
    rec.set("mass_flow", r.mean.mass_flow);
    rec.set("mass_flow_small", r.mean.mass_flow_small);
    rec.set("mass_flow_large", r.mean.mass_flow_large);
    rec.set("kinetic_energy", r.mean.kinetic_translational);
    const auto q = cg::mass_flow_rate(r.fields);
    rec.set("cg_mass_flow", q.total());
    rec.set("cg_mass_flow_small", q.small);
    rec.set("cg_mass_flow_large", q.large);
    rec.set("resumed", r.resumed);
    rec.set("wall_seconds", r.total_wall_seconds);
    rec.set("particle_steps_per_second", r.particle_steps_per_second);
    if (analyse) analyse(spec, r, folder, rec);
    rec.write(result_path);
    if (!opt.keep_checkpoints && fs::exists(driver.checkpoint_path())) fs::remove(driver.checkpoint_path());
    if (!opt.quiet)
        fmt::print(stderr, "[{}] done: t = {:g}, steady {}, {:.0f} s, {:.3g} particle-steps/s\n", spec.name, r.end_time,
                   r.steady_reached ? fmt::format("at t = {:g}", r.steady_time) : std::string("not reached"),
                   r.wall_seconds, r.particle_steps_per_second);
    return rec;
}

/// Run all cases, `opt.jobs` at a time (each on one thread); results in the order of `cases`.
inline std::vector<Record> run_cases(const std::vector<CaseSpec>& cases, const StudyOptions& opt,
                                     const Analyse& analyse = {}) {
    require_range("jobs", opt.jobs, 1, bound::closed, 256, bound::closed);
    std::vector<Record> out(cases.size());
    if (opt.jobs == 1) {
        for (std::size_t k = 0; k < cases.size(); ++k) {
            if (!opt.quiet) fmt::print(stderr, "case {}/{}: {}\n", k + 1, cases.size(), cases[k].name);
            out[k] = run_case(cases[k], opt, analyse);
        }
        return out;
    }
    std::atomic<std::size_t> next{0};
    std::mutex m;
    std::exception_ptr error;
    auto worker = [&] {
        while (true) {
            const std::size_t k = next++;
            if (k >= cases.size()) return;
            {
                std::lock_guard<std::mutex> lock(m);
                if (error) return;
            }
            try {
                out[k] = run_case(cases[k], opt, analyse, true);
            } catch (...) {
                std::lock_guard<std::mutex> lock(m);
                if (!error) error = std::current_exception();
            }
        }
    };
    std::vector<std::thread> pool;
    for (int j = 0; j < std::min<int>(opt.jobs, static_cast<int>(cases.size())); ++j) pool.emplace_back(worker);
    for (auto& t : pool) t.join();
    if (error) std::rethrow_exception(error);
    return out;
}

/// summary.csv: one row per record, the given keys as columns.
inline void write_summary(const std::string& path, const std::vector<Record>& rows, const std::vector<std::string>& keys,
                          const std::vector<std::string>& comments = {}) {
    std::string s;
    for (const auto& c : comments) s += "# " + c + "\n";
    for (std::size_t k = 0; k < keys.size(); ++k) {
        if (k) s += ',';
        s += keys[k];
    }
    s += '\n';
    for (const auto& r : rows) {
        for (std::size_t k = 0; k < keys.size(); ++k) {
            if (k) s += ',';
            s += r.cell(keys[k]);
        }
        s += '\n';
    }
    write_file_atomically(path, s);
}

/// Run /usr/bin/python3 SCRIPT ARGS...; prints the command and returns false on failure.
inline bool run_plot(const std::string& script, const std::vector<std::string>& args, bool quiet) {
    auto q = [](const std::string& a) {
        std::string r = "'";
        for (char ch : a) r += ch == '\'' ? std::string("'\\''") : std::string(1, ch);
        return r + "'";
    };
    // appended piece by piece: `" " + q(a)` draws a false -Wrestrict from GCC 12's <string>
    std::string cmd = "/usr/bin/python3 ";
    cmd += q(script);
    for (const auto& a : args) {
        cmd += ' ';
        cmd += q(a);
    }
    if (!fs::exists(script) || !fs::exists("/usr/bin/python3")) {
        fmt::print(stderr, "plot skipped ({} or /usr/bin/python3 missing); run: {}\n", script, cmd);
        return false;
    }
    if (!quiet) fmt::print(stderr, "plotting: {}\n", cmd);
    std::fflush(stdout);
    if (std::system(cmd.c_str()) != 0) {
        fmt::print(stderr, "warning: plotting failed (install python3-matplotlib): {}\n", cmd);
        return false;
    }
    return true;
}

/// The command line as one string (for parameters.json).
inline std::string command_line(int argc, char** argv) {
    std::string s;
    for (int k = 0; k < argc; ++k) {
        if (k) s += ' ';
        s += argv[k];
    }
    return s;
}

/// Parse a comma-separated list of numbers ("19,25,30,35"); names the option on error.
inline std::vector<double> parse_list(const std::string& text, const std::string& option) {
    std::vector<double> v;
    std::size_t b = 0;
    while (b <= text.size()) {
        const std::size_t e = std::min(text.find(',', b), text.size());
        const std::string tok = text.substr(b, e - b);
        double d = 0;
        const auto r = std::from_chars(tok.data(), tok.data() + tok.size(), d);
        if (tok.empty() || r.ec != std::errc() || r.ptr != tok.data() + tok.size() || !std::isfinite(d))
            throw parameter_error(fmt::format("{} = '{}': '{}' is not a number (expected a comma-separated list)",
                                              option, text, tok));
        v.push_back(d);
        b = e + 1;
    }
    return v;
}

} // namespace granular::study

// End-to-end smoke tests of the three studies at the tiny scale (the compiled programs, as a
// user runs them), resume of a study killed with SIGKILL, bad options, and the study records.
// The programs are built by the default target (cmake --build); pictures are tested when
// /usr/bin/python3 with matplotlib is present.
#include <catch2/catch.hpp>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <fcntl.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include <granular/study.hpp>
#include <granular/version.hpp>

namespace fs = std::filesystem;
using granular::study::Record;

#ifndef GRANULAR_HAVE_EXAMPLES
#define GRANULAR_HAVE_EXAMPLES 1
#endif

namespace {

/// The study program, or SKIP-like early return when this configuration builds no examples
/// (e.g. the sanitize preset with -DGRANULAR_BUILD_EXAMPLES=OFF).
#define REQUIRE_EXAMPLES()                                                                        \
    do {                                                                                         \
        if (!GRANULAR_HAVE_EXAMPLES) {                                                           \
            WARN("examples not built in this configuration: study smoke test skipped");         \
            return;                                                                              \
        }                                                                                        \
    } while (0)

std::string program(const std::string& dir, const std::string& exe) {
    const std::string p = std::string(GRANULAR_BINARY_DIR) + "/examples/" + dir + "/" + exe;
    if (!fs::exists(p)) FAIL(p << " is missing: build the examples (cmake --build <build dir>) before the tests");
    return p;
}

std::string scratch(const std::string& name) {
    const fs::path p = fs::path(GRANULAR_BINARY_DIR) / "test_studies" / name;
    fs::remove_all(p);
    fs::create_directories(p.parent_path());
    return p.string();
}

bool have_matplotlib() {
    static const bool ok = std::system("/usr/bin/python3 -c 'import matplotlib, numpy' > /dev/null 2>&1") == 0;
    return ok;
}

/// Run a shell command, capture stdout+stderr into `output`; returns the exit status.
int run(const std::string& cmd, std::string* output = nullptr) {
    // one log per process and call: CTest runs the cases of this file in parallel
    static int calls = 0;
    const std::string log = std::string(GRANULAR_BINARY_DIR) + "/test_studies/command_" + std::to_string(::getpid()) +
                            "_" + std::to_string(calls++) + ".log";
    fs::create_directories(fs::path(log).parent_path());
    const int rc = std::system((cmd + " > '" + log + "' 2>&1").c_str());
    std::ifstream in(log);
    std::stringstream ss;
    ss << in.rdbuf();
    if (output) *output = ss.str();
    UNSCOPED_INFO("command: " << cmd << "\noutput:\n" << ss.str());
    return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

std::string slurp(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

std::vector<std::string> data_lines(const std::string& path) {
    std::vector<std::string> out;
    std::ifstream in(path);
    for (std::string l; std::getline(in, l);)
        if (!l.empty() && l[0] != '#') out.push_back(l);
    return out;
}

std::string plot_flag() { return have_matplotlib() ? "" : " --no-plot"; }

} // namespace

TEST_CASE("regime map, tiny scale: every output of the study", "[studies][smoke]") {
    REQUIRE_EXAMPLES();
    const std::string out = scratch("regime_map");
    std::string log;
    REQUIRE(run(program("regime_map", "granular-regime-map") + " --scale tiny --angles 20,35 -o " + out + plot_flag(),
                &log) == 0);
    CHECK(log.find("tiny scale") != std::string::npos);        // the scale is stated
    CHECK(log.find("critical angle") != std::string::npos);
    const auto rows = data_lines(out + "/summary.csv");
    REQUIRE(rows.size() == 5);  // header + 2 mixtures x 2 angles
    CHECK(rows[0].rfind("name,mixture,angle", 0) == 0);
    const std::string params = slurp(out + "/parameters.json");
    CHECK(params.find(std::string("\"version\": \"") + granular::version_string + "\"") != std::string::npos);
    CHECK(params.find("\"scale\": \"tiny\"") != std::string::npos);
    CHECK(params.find("\"grain_wall\"") != std::string::npos);
    for (const char* c : {"mono_theta20", "mono_theta35", "bi_theta20", "bi_theta35"}) {
        INFO(c);
        for (const char* f : {"timeseries.csv", "steady_state.csv", "fields.csv", "fields.vti", "final_state.txt",
                              "result.json"})
            CHECK(fs::exists(out + "/" + c + "/" + f));
        CHECK_FALSE(fs::exists(out + "/" + c + "/checkpoint.bin"));  // removed when the case finished
        const Record r = Record::read(out + "/" + c + "/result.json");
        CHECK(r.text("regime").size() > 0);
        CHECK(r.number("end_time") == Approx(0.6));
        CHECK(r.number("particles") > 100);
    }
    CHECK(Record::read(out + "/results.json").has("critical_angle_bi_text"));
    if (have_matplotlib())
        for (const char* png : {"fig2_mono_maps.png", "fig3_bi_maps.png", "fig3_bi_profiles.png", "fig4_centre_of_mass.png"})
            CHECK(fs::file_size(out + "/" + png) > 1000);
    // running the same command again re-uses every finished case
    REQUIRE(run(program("regime_map", "granular-regime-map") + " --scale tiny --angles 20,35 --no-plot -o " + out, &log) == 0);
    CHECK(log.find("finished earlier") != std::string::npos);
    // other regime thresholds on the same folder: the cases are not run again, but decided
    // again from their measured D_b, R and <V_x>. With D_b < 0.9 and R < 0.5 in every case
    // (flowing), every case is dense by the criterion; with the defaults again, as before.
    const std::vector<std::string> names{"mono_theta20", "mono_theta35", "bi_theta20", "bi_theta35"};
    std::vector<std::string> before;
    for (const auto& c : names) before.push_back(Record::read(out + "/" + c + "/result.json").text("regime"));
    CHECK(std::count(before.begin(), before.end(), "dense") < 4);  // so the thresholds change something
    REQUIRE(run(program("regime_map", "granular-regime-map") +
                    " --scale tiny --angles 20,35 --support-dilution 0.9 --roll-ratio 0.5 --no-plot -o " + out,
                &log) == 0);
    CHECK(log.find("finished earlier") != std::string::npos);
    for (const auto& c : names) {
        INFO(c);
        const Record r = Record::read(out + "/" + c + "/result.json");
        REQUIRE(r.number("basal_dilution") < 0.9);
        REQUIRE(r.number("roll_strength") < 0.5);
        REQUIRE(std::abs(r.number("section_mean_vx")) >= 0.05);
        CHECK(r.text("regime") == "dense");
        CHECK(r.number("rolls") == 0);
    }
    for (const auto& row : data_lines(out + "/summary.csv"))
        if (row.rfind("name,", 0) != 0) CHECK(row.find(",dense,") != std::string::npos);
    REQUIRE(run(program("regime_map", "granular-regime-map") + " --scale tiny --angles 20,35 --no-plot -o " + out, &log) == 0);
    for (std::size_t q = 0; q < names.size(); ++q)
        CHECK(Record::read(out + "/" + names[q] + "/result.json").text("regime") == before[q]);
    // the same folder with other parameters is refused, naming the file
    CHECK(run(program("regime_map", "granular-regime-map") + " --scale tiny --angles 20 --mu-gg 0.5 --no-plot -o " + out,
              &log) == 1);
    CHECK(log.find("result.json") != std::string::npos);
    CHECK(log.find("other parameters") != std::string::npos);
}

TEST_CASE("composition sweep, tiny scale", "[studies][smoke]") {
    REQUIRE_EXAMPLES();
    const std::string out = scratch("composition");
    std::string log;
    REQUIRE(run(program("composition_sweep", "granular-composition-sweep") +
                    " --scale tiny --phi 0,0.5,1 --angles 20 -q -o " + out + plot_flag(), &log) == 0);
    const auto rows = data_lines(out + "/summary.csv");
    REQUIRE(rows.size() == 4);
    for (const char* c : {"theta20_phi0.00", "theta20_phi0.50", "theta20_phi1.00"}) {
        INFO(c);
        CHECK(data_lines(out + "/" + c + "/profile_centre.csv").size() > 5);
    }
    const Record large = Record::read(out + "/theta20_phi0.00/result.json");
    CHECK(large.number("mass_flow_small") == 0.0);  // Phi_S = 0: all the flow is large grains
    CHECK(large.number("mass_flow_large") > 0.0);
    const Record small = Record::read(out + "/theta20_phi1.00/result.json");
    CHECK(small.number("mass_flow_large") == 0.0);
    const Record mixed = Record::read(out + "/theta20_phi0.50/result.json");
    CHECK(mixed.number("mass_flow_small") + mixed.number("mass_flow_large") == Approx(mixed.number("mass_flow")));
    if (have_matplotlib())
        for (const char* png : {"fig5_profiles.png", "fig6_mass_flow.png"}) CHECK(fs::file_size(out + "/" + png) > 1000);
}

TEST_CASE("theory comparison, tiny scale", "[studies][smoke]") {
    REQUIRE_EXAMPLES();
    const std::string out = scratch("theory");
    std::string log;
    REQUIRE(run(program("theory_comparison", "granular-theory-comparison") + " --scale tiny -q -o " + out + plot_flag(),
                &log) == 0);
    CHECK(log.find("rms") != std::string::npos);
    const Record r = Record::read(out + "/theta35_phi0.50/result.json");
    CHECK(r.number("region_cells") > 0);
    CHECK(std::isfinite(r.number("rms")));
    CHECK(data_lines(out + "/theta35_phi0.50/segregation_prediction.csv").size() > 10);
    if (have_matplotlib()) CHECK(fs::file_size(out + "/fig7_segregation.png") > 1000);

    // the same folder with another threshold: the case is not run again, but the prediction is
    // redone with it (the threshold is not part of the case's fingerprint)
    const std::string case_dir = out + "/theta35_phi0.50";
    const double cmax = r.number("threshold_used") / 0.9;  // tiny scale: no cell has c > 0.5
    REQUIRE(cmax < 0.5);
    const double lower = 0.5 * cmax;
    REQUIRE(run(program("theory_comparison", "granular-theory-comparison") + " --scale tiny --no-plot -o " + out +
                    fmt::format(" --threshold {}", lower), &log) == 0);
    CHECK(log.find("finished earlier") != std::string::npos);
    const Record again = Record::read(case_dir + "/result.json");
    CHECK(again.number("threshold_used") == Approx(lower));
    CHECK(again.number("region_cells") > r.number("region_cells"));  // c > cmax/2 holds more cells
    CHECK(again.number("end_time") == r.number("end_time"));  // the same run
    CHECK(slurp(case_dir + "/segregation_prediction.csv").find(fmt::format("threshold = {:g},", lower)) != std::string::npos);

    // fields whose concentration is NaN everywhere: an error that names the file, no prediction
    {
        std::istringstream in(slurp(case_dir + "/fields.csv"));
        std::string text, line;
        int c_column = -1;
        while (std::getline(in, line)) {
            if (line.empty() || line[0] == '#') {
                text += line + "\n";
                continue;
            }
            std::vector<std::string> cells;
            std::stringstream row(line);
            for (std::string cell; std::getline(row, cell, ',');) cells.push_back(cell);
            if (c_column < 0) {  // the header
                for (std::size_t k = 0; k < cells.size(); ++k)
                    if (cells[k] == "c") c_column = static_cast<int>(k);
                REQUIRE(c_column >= 0);
            } else {
                cells[static_cast<std::size_t>(c_column)] = "nan";
            }
            for (std::size_t k = 0; k < cells.size(); ++k) text += (k ? "," : "") + cells[k];
            text += "\n";
        }
        std::ofstream(case_dir + "/fields.csv") << text;
    }
    CHECK(run(program("theory_comparison", "granular-theory-comparison") + " --scale tiny --no-plot -o " + out, &log) == 1);
    CHECK(log.find("fields.csv: no cell has a finite concentration c") != std::string::npos);
}

TEST_CASE("a study killed with SIGKILL resumes where it stopped and gives the same results", "[studies][kill]") {
    REQUIRE_EXAMPLES();
    const std::string ref = scratch("killed_reference"), out = scratch("killed");
    const std::string exe = program("regime_map", "granular-regime-map");
    const std::vector<std::string> args{exe, "--scale", "tiny", "--angles", "20,35", "--mixtures", "mono",
                                        "--max-transient", "1.5", "--checkpoint-every", "0.05", "--no-plot", "-q"};
    auto command = [&](const std::string& dir) {
        std::string s;
        for (const auto& a : args) s += a + " ";
        return s + "-o " + dir;
    };
    REQUIRE(run(command(ref)) == 0);
    // the same study in a child process, killed during its second case
    const pid_t pid = ::fork();
    REQUIRE(pid >= 0);
    if (pid == 0) {
        std::vector<std::string> a = args;
        a.push_back("-o");
        a.push_back(out);
        std::vector<char*> argv;
        for (auto& s : a) argv.push_back(s.data());
        argv.push_back(nullptr);
        const int devnull = ::open("/dev/null", O_WRONLY);
        ::dup2(devnull, 1);
        ::dup2(devnull, 2);
        ::execv(exe.c_str(), argv.data());
        ::_exit(127);
    }
    const std::string marker = out + "/mono_theta35/checkpoint.bin";
    const auto t0 = std::chrono::steady_clock::now();
    while (!fs::exists(marker) && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(60))
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
    ::kill(pid, SIGKILL);
    int status = 0;
    REQUIRE(::waitpid(pid, &status, 0) == pid);
    REQUIRE(WIFSIGNALED(status));
    CHECK(fs::exists(out + "/mono_theta20/result.json"));        // the first case had finished
    CHECK_FALSE(fs::exists(out + "/mono_theta35/result.json"));  // the second had not
    std::string log;
    REQUIRE(run(command(out) + " 2>&1", &log) == 0);  // resume (-q hides the progress lines)
    for (const char* c : {"mono_theta20", "mono_theta35"})
        for (const char* f : {"timeseries.csv", "steady_state.csv", "fields.csv", "final_state.txt"}) {
            INFO(c << "/" << f);
            CHECK(slurp(ref + "/" + c + "/" + f) == slurp(out + "/" + c + "/" + f));
        }
    CHECK(Record::read(out + "/mono_theta35/result.json").number("resumed") == 1);
    // the summaries agree except for the wall-clock column
    auto strip_wall = [](const std::string& path) {
        std::string s;
        for (const auto& l : data_lines(path)) s += l.substr(0, l.rfind(',')) + "\n";
        return s;
    };
    CHECK(strip_wall(ref + "/summary.csv") == strip_wall(out + "/summary.csv"));
}

TEST_CASE("study programs refuse bad options with the option, value and allowed range", "[studies]") {
    REQUIRE_EXAMPLES();
    const std::string out = scratch("bad");
    const std::string exe = program("regime_map", "granular-regime-map");
    std::string log;
    CHECK(run(exe + " --scale huge -o " + out, &log) != 0);
    CHECK(log.find("--scale") != std::string::npos);
    CHECK(run(exe + " --scale tiny --angles 19,x -o " + out, &log) == 1);
    CHECK(log.find("--angles = '19,x'") != std::string::npos);
    CHECK(run(exe + " --scale tiny --angles 95 -o " + out, &log) == 1);
    CHECK(log.find("--angles = 95 is outside the allowed range (0, 90)") != std::string::npos);
    CHECK(run(exe + " --scale tiny --steady-tolerance 2 -o " + out, &log) == 1);
    CHECK(log.find("steady tolerance = 2") != std::string::npos);
    CHECK(run(program("composition_sweep", "granular-composition-sweep") + " --scale tiny --phi 1.5 -o " + out, &log) == 1);
    CHECK(log.find("--phi = 1.5 is outside the allowed range [0, 1]") != std::string::npos);
    std::string help;
    for (const auto& [d, e] : std::vector<std::pair<std::string, std::string>>{
             {"regime_map", "granular-regime-map"}, {"composition_sweep", "granular-composition-sweep"},
             {"theory_comparison", "granular-theory-comparison"}}) {
        REQUIRE(run(program(d, e) + " --help", &help) == 0);
        CHECK(help.find("--scale") != std::string::npos);
        CHECK(help.find("--output") != std::string::npos);
        CHECK(help.find("--quiet") != std::string::npos);
    }
}

TEST_CASE("study records: exact round trip, truncated files rejected, version matches CMake", "[studies]") {
    Record r;
    r.set("name", "bi \"theta\" 35");
    r.set("x", 0.1 + 0.2);
    r.set("n", std::size_t{12});
    r.set("nan", std::nan(""));
    r.set("flag", true);
    const std::string dir = scratch("record");
    fs::create_directories(dir);
    r.write(dir + "/r.json");
    const Record b = Record::read(dir + "/r.json");
    CHECK(b.text("name") == "bi \"theta\" 35");
    CHECK(b.number("x") == 0.1 + 0.2);
    CHECK(b.number("n") == 12);
    CHECK(std::isnan(b.number("nan")));
    CHECK(b.number("flag") == 1);
    const std::string text = slurp(dir + "/r.json");
    std::ofstream(dir + "/cut.json") << text.substr(0, text.size() / 2);
    CHECK_THROWS_WITH(Record::read(dir + "/cut.json"), Catch::Contains("cut.json"));
    // granular::version_string is the project version of the top CMakeLists.txt
    const std::string cmake = slurp(std::string(GRANULAR_SOURCE_DIR) + "/CMakeLists.txt");
    const std::string key = "project(granular VERSION ";
    const std::size_t at = cmake.find(key);
    REQUIRE(at != std::string::npos);
    const std::size_t from = at + key.size(), to = cmake.find_first_not_of("0123456789.", from);
    REQUIRE(to != std::string::npos);
    REQUIRE(to > from);
    CHECK(cmake.substr(from, to - from) == granular::version_string);
}

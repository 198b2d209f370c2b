// libFuzzer target: the state-file reader (read_state from a stream), the header parser
// (header_value) and the geometry check on what was read. Any input must either parse or be
// refused with granular::file_error / parameter_error; anything else (a crash, a sanitizer
// report, another exception) is a bug.
//
//   tests/fuzz/run_fuzzers.sh 60      # builds with clang -fsanitize=fuzzer,address,undefined
#include <cstddef>
#include <cstdint>
#include <sstream>
#include <string>

#include <granular/boundary/chute.hpp>
#include <granular/error.hpp>
#include <granular/state_check.hpp>
#include <granular/state_io.hpp>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    std::istringstream in(std::string(reinterpret_cast<const char*>(data), size));
    try {
        const granular::StateFile s = granular::read_state(in, "fuzz_state.txt", granular::species_by_radius(0.5));
        for (const char* key : {"kn", "en", "L", "W", "theta", "particle_count"})
            (void)granular::header_value(s.header, key, 0);
        (void)granular::header_value(s.header, "kn", 1);
        granular::validate_state_geometry(s, granular::ChuteBoundary(20.0, 40.0, 35.0));
    } catch (const granular::file_error&) {
    } catch (const granular::parameter_error&) {
    }
    return 0;
}

// libFuzzer target: the coarse-grained fields CSV reader (parse_fields_csv from a stream) and
// the field lookup. Any input must either parse or be refused with std::runtime_error
// "NAME:LINE: ..."; anything else (a crash, a sanitizer report, another exception) is a bug.
#include <cstddef>
#include <cstdint>
#include <sstream>
#include <stdexcept>
#include <string>

#include <granular/kt/fields_csv.hpp>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    std::istringstream in(std::string(reinterpret_cast<const char*>(data), size));
    try {
        const auto t = granular::kinetic_theory::parse_fields_csv(in, "fuzz_fields.csv");
        double sum = 0;
        for (const auto& [name, f] : t.fields) sum += f.size() > 0 ? f(0, 0) : 0.0;
        if (t.has("T")) sum += t.field("T")(static_cast<Eigen::Index>(t.grid.ny() - 1),
                                            static_cast<Eigen::Index>(t.grid.nz() - 1));
        (void)sum;
    } catch (const std::invalid_argument&) {
        throw;  // not expected from the reader: let the fuzzer report it
    } catch (const std::runtime_error&) {
    }
    return 0;
}

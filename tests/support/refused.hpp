#pragma once
// Test helper: f() must throw E, and its message must contain every given part (the
// parameter's name, its value, the allowed range...).
#include <initializer_list>
#include <string>

#include <catch2/catch.hpp>

namespace granular::testing {

template <class E, class F>
void refused(F&& f, std::initializer_list<std::string> parts) {
    bool thrown = false;
    try {
        f();
    } catch (const E& e) {
        thrown = true;
        const std::string m = e.what();
        INFO("message: " << m);
        for (const auto& p : parts) CHECK_THAT(m, Catch::Contains(p));
    }
    CHECK(thrown);
}

} // namespace granular::testing

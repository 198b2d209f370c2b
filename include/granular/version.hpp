#pragma once
// Library version (kept equal to project(granular VERSION ...) in the top CMakeLists.txt;
// tests/test_studies.cpp checks it). Written into every parameters.json and checkpoint.
namespace granular {
inline constexpr const char* version_string = "0.1.0";
} // namespace granular

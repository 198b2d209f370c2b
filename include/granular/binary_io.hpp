#pragma once
// Exact binary (de)serialisation helpers for checkpoints: trivially copyable values and
// vectors of them are written as raw bytes (native endianness, IEEE doubles, so a value
// reads back bit for bit on the same platform). Readers are bounds-checked and throw
// std::runtime_error naming what was being read; never a partial object.
#include <cstdint>
#include <cstring>
#include <istream>
#include <ostream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

namespace granular::binary {

template <class T>
concept Pod = std::is_trivially_copyable_v<T>;

template <Pod T>
void put(std::ostream& os, const T& v) {
    os.write(reinterpret_cast<const char*>(&v), sizeof(T));
}
template <Pod T>
void put_vector(std::ostream& os, const std::vector<T>& v) {
    put<std::uint64_t>(os, v.size());
    if (!v.empty()) os.write(reinterpret_cast<const char*>(v.data()), static_cast<std::streamsize>(v.size() * sizeof(T)));
}
inline void put_string(std::ostream& os, std::string_view s) {
    put<std::uint64_t>(os, s.size());
    os.write(s.data(), static_cast<std::streamsize>(s.size()));
}

/// Bytes left in a seekable input stream (the upper bound for a vector length).
inline std::uint64_t remaining(std::istream& is) {
    const auto here = is.tellg();
    if (here < 0) return UINT64_MAX;
    is.seekg(0, std::ios::end);
    const auto end = is.tellg();
    is.seekg(here);
    return static_cast<std::uint64_t>(end - here);
}

template <Pod T>
T get(std::istream& is, std::string_view what) {
    T v;
    if (!is.read(reinterpret_cast<char*>(&v), sizeof(T)))
        throw std::runtime_error("truncated data while reading " + std::string(what));
    return v;
}
template <Pod T>
std::vector<T> get_vector(std::istream& is, std::string_view what) {
    const auto n = get<std::uint64_t>(is, what);
    if (n > remaining(is) / sizeof(T))
        throw std::runtime_error("truncated data while reading " + std::string(what) + " (" + std::to_string(n) +
                                 " elements announced, fewer bytes left)");
    std::vector<T> v(static_cast<std::size_t>(n));
    if (n != 0 && !is.read(reinterpret_cast<char*>(v.data()), static_cast<std::streamsize>(n * sizeof(T))))
        throw std::runtime_error("truncated data while reading " + std::string(what));
    return v;
}
inline std::string get_string(std::istream& is, std::string_view what) {
    const auto v = get_vector<char>(is, what);
    return {v.begin(), v.end()};
}

/// Check a 4-byte tag (e.g. "TAVG") that starts a serialised object.
inline void expect_tag(std::istream& is, std::string_view tag, std::string_view what) {
    char buf[8] = {};
    if (tag.size() > sizeof(buf) || !is.read(buf, static_cast<std::streamsize>(tag.size())))
        throw std::runtime_error("truncated data while reading " + std::string(what));
    if (std::string_view(buf, tag.size()) != tag)
        throw std::runtime_error("not a serialised " + std::string(what) + " (tag '" + std::string(tag) + "' missing)");
}

/// 64-bit FNV-1a of a byte range (corruption check of checkpoints; not cryptographic).
inline std::uint64_t fnv1a(std::string_view bytes) noexcept {
    std::uint64_t h = 0xcbf29ce484222325ULL;
    for (unsigned char c : bytes) {
        h ^= c;
        h *= 0x100000001b3ULL;
    }
    return h;
}

} // namespace granular::binary

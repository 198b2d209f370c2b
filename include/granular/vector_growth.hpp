#pragma once
// Resizing a buffer that is kept between steps or builds without libstdc++'s doubling:
// std::vector::resize past the capacity at least doubles it, so a buffer grown by a quarter
// would hold up to twice what it needs, and for the buffers that follow the threads' chunks
// (whose bounds follow measured times) the memory held would follow the run's timing.
#include <cstddef>
#include <vector>

namespace granular {

/// v.resize(n) with the capacity reserved to exactly n first (when it grows).
template <class T, class A>
void resize_exactly(std::vector<T, A>& v, std::size_t n) {
    v.reserve(n);
    v.resize(n);
}

} // namespace granular

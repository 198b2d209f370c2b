#pragma once
// Material sets per species pair and per species-wall, and their precomputed parameter
// tables: the hot loop indexes table[s_i * S + s_j] and does no derivation.
#include <cstddef>
#include <vector>

#include "granular/contact/contact_law.hpp"
#include "granular/error.hpp"

namespace granular {

class MaterialTable {
public:
    /// All species pairs share `pair`, all species-wall contacts share `wall`.
    MaterialTable(int species_count, const MaterialPair& pair, const MaterialPair& wall)
        : n_(species_count) {
        if (species_count < 1) require_range("species_count", species_count, 1, bound::closed, 1e9, bound::closed);
        pair.validate("grain-grain material");
        wall.validate("grain-wall material");
        pairs_.assign(static_cast<std::size_t>(n_) * static_cast<std::size_t>(n_), pair);
        walls_.assign(static_cast<std::size_t>(n_), wall);
    }
    /// The paper's sets (section 2) for `species_count` species of the same material.
    static MaterialTable paper(int species_count = 2) {
        return MaterialTable(species_count, paper_grain_grain(), paper_grain_wall());
    }

    [[nodiscard]] int species_count() const noexcept { return n_; }
    [[nodiscard]] const MaterialPair& pair(int a, int b) const { return pairs_.at(index(a, b)); }
    [[nodiscard]] const MaterialPair& wall(int a) const { return walls_.at(check(a)); }
    void set_pair(int a, int b, const MaterialPair& m) {
        m.validate("grain-grain material");
        pairs_.at(index(a, b)) = m;
        pairs_.at(index(b, a)) = m;
    }
    void set_wall(int a, const MaterialPair& m) {
        m.validate("grain-wall material");
        walls_.at(check(a)) = m;
    }

private:
    std::size_t check(int a) const {
        if (a < 0 || a >= n_)
            require_range("species", a, 0, bound::closed, n_ - 1, bound::closed);
        return static_cast<std::size_t>(a);
    }
    std::size_t index(int a, int b) const { return check(a) * static_cast<std::size_t>(n_) + check(b); }

    int n_;
    std::vector<MaterialPair> pairs_, walls_;
};

/// Precomputed per-pair and per-wall parameters of contact model C.
template <ContactModel C>
struct ParameterTables {
    int species_count = 0;
    std::vector<typename C::parameters> pair;  ///< [s_i * S + s_j]
    std::vector<typename C::parameters> wall;  ///< [s_i]

    explicit ParameterTables(const MaterialTable& m) : species_count(m.species_count()) {
        for (int a = 0; a < species_count; ++a)
            for (int b = 0; b < species_count; ++b) pair.push_back(C::make_parameters(m.pair(a, b)));
        for (int a = 0; a < species_count; ++a) wall.push_back(C::make_parameters(m.wall(a)));
    }
};

} // namespace granular

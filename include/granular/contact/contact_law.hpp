#pragma once
// A contact law composed from a normal and a tangential force law (MercuryDPM-style species
// composition), evaluated by one inlined function (HOOMD-style evaluator).
#include <concepts>

#include "granular/contact/coulomb_tangential.hpp"
#include "granular/contact/kinematics.hpp"
#include "granular/contact/linear_normal.hpp"

namespace granular {

/// A normal force law: parameters built from a MaterialPair, and the force magnitude.
template <class N>
concept NormalForceLaw = requires(const typename N::parameters& p, const MaterialPair& m, double x) {
    { N::make(m) } -> std::same_as<typename N::parameters>;
    { N::magnitude(p, x, x, x) } noexcept -> std::same_as<double>;
};

/// A tangential force law with (possibly empty) per-contact history Vec3.
template <class T>
concept TangentialForceLaw = requires(const typename T::parameters& p, const MaterialPair& m, const Vec3& v,
                                      Vec3& h, double x) {
    { T::make(m) } -> std::same_as<typename T::parameters>;
    { T::force(p, v, v, x, x, h, x) } noexcept -> std::same_as<Vec3>;
    { T::has_history } -> std::convertible_to<bool>;
};

/// What the simulator needs from a contact model: parameters per material pair and one
/// evaluate() returning the force on body i, updating the contact's history in place.
template <class C>
concept ContactModel = requires(const typename C::parameters& p, const MaterialPair& m,
                                const ContactKinematics& k, Vec3& history, double dt) {
    { C::make_parameters(m) } -> std::same_as<typename C::parameters>;
    { C::evaluate(p, k, history, dt) } noexcept -> std::same_as<ContactForce>;
};

template <NormalForceLaw Normal, TangentialForceLaw Tangential>
struct ContactLaw {
    using normal_law = Normal;
    using tangential_law = Tangential;
    struct parameters {
        typename Normal::parameters normal;
        typename Tangential::parameters tangential;
    };

    static parameters make_parameters(const MaterialPair& m) {
        m.validate("material");
        return {Normal::make(m), Tangential::make(m)};
    }

    [[gnu::always_inline]] static inline ContactForce evaluate(const parameters& p, const ContactKinematics& k,
                                                               Vec3& history, double dt) noexcept {
        const double vn = dot(k.contact_velocity, k.normal);
        const double fn = Normal::magnitude(p.normal, k.overlap, vn, k.sqrt_effective_mass);
        const Vec3 vt = k.contact_velocity - vn * k.normal;
        const Vec3 ft = Tangential::force(p.tangential, k.normal, vt, fn, k.sqrt_effective_mass, history, dt);
        return {fn * k.normal + ft, ft};
    }
};

/// The paper's model: linear spring-dashpot, normal force clipped at zero, Coulomb friction.
using LinearSpringDashpot = ContactLaw<LinearNormal<normal_clipping::non_negative>, CoulombSpringDashpot>;
/// Same without clipping (the normal force may become attractive at the end of a contact).
using LinearSpringDashpotUnclipped = ContactLaw<LinearNormal<normal_clipping::none>, CoulombSpringDashpot>;
/// LAMMPS's gran/hooke/history with dampflag 1 (and fix wall/gran hooke/history): unclipped
/// normal force, tangential spring projected as LAMMPS does. With the coefficients of
/// MaterialPair (k_t from the paper's relation, gamma_t with the 2/7 mass) it is the contact
/// law of the header of ../shared/bench/chute35_mono_state.txt; for comparisons with LAMMPS
/// (benchmarks/lammps/, tests/test_lammps_reference.cpp).
using LammpsHookeHistory = ContactLaw<LinearNormal<normal_clipping::none>, ProjectedCoulombSpringDashpot>;
/// Frictionless linear spring-dashpot (for gas tests and comparisons).
using FrictionlessSpringDashpot = ContactLaw<LinearNormal<normal_clipping::none>, Frictionless>;

static_assert(ContactModel<LinearSpringDashpot>);
static_assert(ContactModel<FrictionlessSpringDashpot>);
static_assert(ContactModel<LammpsHookeHistory>);

} // namespace granular

// granular/kinetic_theory.hpp -- kinetic theory of segregation in dense binary mixtures
// (section 5 of the paper, eqs. 5.1-5.23; Jenkins & Mancini 1987/1989, Arnarson & Jenkins
// 2004, Larcher & Jenkins 2013, 2015), usable without the simulator.
//
//   kt/formulas.hpp    scalar formulas: delta_r, delta_m, lambda, G, H, g_IJ, K_IJ, p_L, p_S,
//                      P, d mu_L/d n_I, K_T, D_LS, the coefficients of (5.20)-(5.23), X(w; w0)
//                      and the local diffusion velocity v_L - v_S (5.20)
//   kt/fields.hpp      field-level API on a (y, z) grid: predicted X with w0 given or
//                      solved by conservation of the large grains, (5.21) integrated along z
//                      for different materials, v_L - v_S fields, comparison metrics
//   kt/fields_csv.hpp  reader of the coarse-grained fields CSV
//
// Everything lives in namespace granular::kinetic_theory and depends only on the standard
// library and Eigen. Bad parameters throw std::invalid_argument naming the parameter, the
// value and the allowed range; malformed CSV files throw std::runtime_error "FILE:LINE: ...".
// See docs/kinetic_theory.md for the equations, the printing errors found in the paper and
// the assumptions of the field-level API.
#pragma once

#include "kt/validation.hpp"
#include "kt/formulas.hpp"
#include "kt/fields.hpp"
#include "kt/fields_csv.hpp"

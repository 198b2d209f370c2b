#pragma once
// granular/cg/io.hpp — output of coarse-grained fields.
//
// Both writers take the fields of any fields policy F and write the columns of F::table.
// CSV (the contract read by other tools; column names are stable):
//   * lines starting with '#': producer, coordinates, kernel, fields policy, cutoff, grid spacing and
//     counts, number of snapshots and blocks, wall treatment, domain, units, the policy's notes, one
//     line per column with its unit;
//   * one header row:  <resolved axes>, <fields of F::table in order>, [psi for YZ if F has ρ and V_y], <field>_se ...
//     e.g. for YZ:  y,z,n,n_S,n_L,c,c_S,c_L,rho,...,T,T_S,T_L,T_per_mass,cL_over_c,X,rhoVx,psi,n_se,...
//   * one row per grid point, the last resolved axis fastest (z fastest for YZ).
//   Numbers are written in shortest round-trip form; an unavailable standard error is "nan".
// VTK: ASCII ImageData (.vti) with every field, its standard error (<name>_se), psi (YZ) and the
//   velocity vector V (if F has V_x, V_y, V_z) as point data; averaged axes have a single point.

#include <array>
#include <charconv>
#include <concepts>
#include <cstddef>
#include <fstream>
#include <ostream>
#include <stdexcept>
#include <string>
#include <string_view>

#include "granular/cg/chute.hpp"
#include "granular/cg/time_average.hpp"

namespace granular::cg {

namespace detail {
inline void put_number(std::ostream& os, double v) {
  std::array<char, 32> buf{};
  const auto res = std::to_chars(buf.data(), buf.data() + buf.size(), v);
  os.write(buf.data(), res.ptr - buf.data());
}
inline std::string boundary_text(const AxisExtent& a) {
  if (a.periodic) return "periodic";
  std::string s = a.wall_at_lower ? "wall at 0" : "open at 0";
  s += a.wall_at_upper ? ", wall at max" : ", open at max";
  return s;
}
inline bool is_yz(const Grid& g) { return g.dimension == 2 && g.axes[0] == 1 && g.axes[1] == 2; }
inline std::ofstream open_for_writing(const std::string& path) {
  std::ofstream f(path);
  if (!f) throw std::runtime_error("granular::cg: cannot open '" + path + "' for writing");
  return f;
}
template <class V>
concept HasVelocity = requires(const V& v) {
  { v.Vx } -> std::convertible_to<const Eigen::ArrayXd&>;
  { v.Vy } -> std::convertible_to<const Eigen::ArrayXd&>;
  { v.Vz } -> std::convertible_to<const Eigen::ArrayXd&>;
};
}  // namespace detail

/// Write the fields as CSV (format in the header comment of this file).
template <CoarseGrainingFields F>
void write_csv(const BasicCoarseGrainedFields<F>& fields, std::ostream& os) {
  const Grid& g = fields.grid;
  const auto& md = fields.metadata;
  constexpr bool has_psi = HasTransverseMassFlux<typename F::Values>;
  const bool yz = has_psi && detail::is_yz(g);
  os << "# granular coarse-grained fields\n";
  os << "# coordinates: " << md.coordinates << " (averaged over";
  if (g.dimension == 3) os << " nothing";
  for (int a = 0; a < 3; ++a) {
    bool resolved = false;
    for (int d = 0; d < g.dimension; ++d) resolved = resolved || g.axes[static_cast<std::size_t>(d)] == a;
    if (!resolved) os << ' ' << axis_name(a);
  }
  os << ")\n";
  os << "# kernel: " << md.kernel << "\n";
  os << "# fields: " << F::name << "\n";
  os << "# cutoff: " << md.parameters.cutoff << "\n";
  os << "# grid_spacing_requested: " << md.parameters.grid_spacing << "\n";
  os << "# grid_spacing:";
  for (int d = 0; d < g.dimension; ++d) os << ' ' << axis_name(g.axes[static_cast<std::size_t>(d)]) << '=' << g.spacing[static_cast<std::size_t>(d)];
  os << "\n# grid_points:";
  for (int d = 0; d < g.dimension; ++d) os << ' ' << axis_name(g.axes[static_cast<std::size_t>(d)]) << '=' << g.count[static_cast<std::size_t>(d)];
  os << "\n# snapshots: " << fields.snapshots << "\n";
  os << "# blocks: " << fields.blocks << " (snapshots_per_block " << fields.snapshots_per_block << ")\n";
  os << "# walls: " << (md.parameters.renormalise_at_walls ? "kernel renormalised by its mass inside the walls" : "kernel mass past a wall is lost") << "\n";
  for (int a = 0; a < 3; ++a)
    os << "# domain " << axis_name(a) << ": [0, " << md.domain.axis(a).length << "] " << detail::boundary_text(md.domain.axis(a)) << "\n";
  os << "# units: L, M, T = length, mass, time units of the input (paper: D, m*, sqrt(D/g))";
  if (find_field<F>("T") != nullptr) os << "; temperatures T, T_S, T_L are energies 1/2 m <|v-V|^2>";
  os << "\n";
  if constexpr (HasFieldNotes<F>)
    for (const auto& note : F::notes) os << "# " << note << "\n";
  os << "# ordering: one row per grid point, " << axis_name(g.axes[static_cast<std::size_t>(g.dimension - 1)]) << " fastest\n";
  for (int d = 0; d < g.dimension; ++d) os << "# column " << axis_name(g.axes[static_cast<std::size_t>(d)]) << " [L]: grid coordinate\n";
  for (const auto& info : F::table) os << "# column " << info.name << " [" << info.unit << "]: " << info.description << "\n";
  if (yz) os << "# column psi [M L^-1 T^-1]: stream function of the transverse mass flux, d(psi)/dz = rho Vy, d(psi)/dy = -rho Vz, psi = 0 at z = 0\n";
  os << "# column <name>_se: block-averaged standard error of the time mean of <name> (nan if fewer than 2 blocks)\n";
  // header row
  for (int d = 0; d < g.dimension; ++d) os << (d ? "," : "") << axis_name(g.axes[static_cast<std::size_t>(d)]);
  for (const auto& info : F::table) os << ',' << info.name;
  if (yz) os << ",psi";
  for (const auto& info : F::table) os << ',' << info.name << "_se";
  os << '\n';
  Eigen::ArrayXd psi;
  if constexpr (has_psi)
    if (yz) psi = stream_function(g, fields.mean);
  for (std::size_t i = 0; i < g.size(); ++i) {
    const auto idx = g.unflatten(i);
    const auto e = static_cast<Eigen::Index>(i);
    for (int d = 0; d < g.dimension; ++d) {
      if (d) os << ',';
      detail::put_number(os, g.coordinate(d, idx[static_cast<std::size_t>(d)]));
    }
    for (const auto& info : F::table) {
      os << ',';
      detail::put_number(os, (fields.mean.*(info.member))(e));
    }
    if (yz) {
      os << ',';
      detail::put_number(os, psi(e));
    }
    for (const auto& info : F::table) {
      os << ',';
      detail::put_number(os, (fields.se.*(info.member))(e));
    }
    os << '\n';
  }
}

/// Write the fields as CSV to `path` (throws std::runtime_error if it cannot be opened).
template <CoarseGrainingFields F>
void write_csv(const BasicCoarseGrainedFields<F>& fields, const std::string& path) {
  auto f = detail::open_for_writing(path);
  write_csv(fields, f);
  if (!f) throw std::runtime_error("granular::cg: write to '" + path + "' failed");
}

/// Write the fields as ASCII VTK ImageData (.vti) for ParaView.
template <CoarseGrainingFields F>
void write_vti(const BasicCoarseGrainedFields<F>& fields, std::ostream& os) {
  using Values = typename F::Values;
  const Grid& g = fields.grid;
  std::array<std::size_t, 3> n{1, 1, 1};
  std::array<double, 3> h{1, 1, 1};
  for (int d = 0; d < g.dimension; ++d) {
    const auto a = static_cast<std::size_t>(g.axes[static_cast<std::size_t>(d)]);
    n[a] = g.count[static_cast<std::size_t>(d)];
    h[a] = g.spacing[static_cast<std::size_t>(d)];
  }
  os << "<?xml version=\"1.0\"?>\n<!-- granular coarse-grained fields: coordinates " << fields.metadata.coordinates
     << ", kernel " << fields.metadata.kernel << ", fields " << F::name << ", cutoff " << fields.metadata.parameters.cutoff << ", snapshots "
     << fields.snapshots << " -->\n";
  os << "<VTKFile type=\"ImageData\" version=\"0.1\" byte_order=\"LittleEndian\">\n";
  os << "  <ImageData WholeExtent=\"0 " << n[0] - 1 << " 0 " << n[1] - 1 << " 0 " << n[2] - 1
     << "\" Origin=\"0 0 0\" Spacing=\"" << h[0] << ' ' << h[1] << ' ' << h[2] << "\">\n";
  os << "    <Piece Extent=\"0 " << n[0] - 1 << " 0 " << n[1] - 1 << " 0 " << n[2] - 1 << "\">\n";
  const std::string_view scalars = find_field<F>("c") != nullptr ? std::string_view("c") : F::table[0].name;
  os << "      <PointData Scalars=\"" << scalars << '"';
  if constexpr (detail::HasVelocity<Values>) os << " Vectors=\"V\"";
  os << ">\n";
  // VTK order: x fastest, then y, then z
  auto flat = [&](std::size_t i, std::size_t j, std::size_t k) {
    const std::array<std::size_t, 3> ijk{i, j, k};
    std::size_t gidx = 0;
    for (int d = 0; d < g.dimension; ++d) {
      const auto a = static_cast<std::size_t>(g.axes[static_cast<std::size_t>(d)]);
      gidx = gidx * g.count[static_cast<std::size_t>(d)] + ijk[a];
    }
    return static_cast<Eigen::Index>(gidx);
  };
  auto write_array = [&](const std::string& name, const Eigen::ArrayXd& a) {
    os << "        <DataArray type=\"Float64\" Name=\"" << name << "\" format=\"ascii\">\n";
    for (std::size_t k = 0; k < n[2]; ++k)
      for (std::size_t j = 0; j < n[1]; ++j) {
        os << "         ";
        for (std::size_t i = 0; i < n[0]; ++i) {
          os << ' ';
          detail::put_number(os, a(flat(i, j, k)));
        }
        os << '\n';
      }
    os << "        </DataArray>\n";
  };
  if constexpr (detail::HasVelocity<Values>) {
    os << "        <DataArray type=\"Float64\" Name=\"V\" NumberOfComponents=\"3\" format=\"ascii\">\n";
    for (std::size_t k = 0; k < n[2]; ++k)
      for (std::size_t j = 0; j < n[1]; ++j)
        for (std::size_t i = 0; i < n[0]; ++i) {
          const auto e = flat(i, j, k);
          os << "          ";
          detail::put_number(os, fields.mean.Vx(e));
          os << ' ';
          detail::put_number(os, fields.mean.Vy(e));
          os << ' ';
          detail::put_number(os, fields.mean.Vz(e));
          os << '\n';
        }
    os << "        </DataArray>\n";
  }
  for (const auto& info : F::table) write_array(std::string(info.name), fields.mean.*(info.member));
  if constexpr (HasTransverseMassFlux<Values>)
    if (detail::is_yz(g)) write_array("psi", stream_function(g, fields.mean));
  for (const auto& info : F::table) write_array(std::string(info.name) + "_se", fields.se.*(info.member));
  os << "      </PointData>\n    </Piece>\n  </ImageData>\n</VTKFile>\n";
}

/// Write the fields as .vti to `path` (throws std::runtime_error if it cannot be opened).
template <CoarseGrainingFields F>
void write_vti(const BasicCoarseGrainedFields<F>& fields, const std::string& path) {
  auto f = detail::open_for_writing(path);
  write_vti(fields, f);
  if (!f) throw std::runtime_error("granular::cg: write to '" + path + "' failed");
}

}  // namespace granular::cg

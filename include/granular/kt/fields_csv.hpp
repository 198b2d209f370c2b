// granular/kt/fields_csv.hpp -- reader of the coarse-grained fields CSV of the chute
// cross-section (as written by granular/coarse_graining.hpp).
//
// Contract: lines whose first non-blank character is '#' are comments (anywhere); blank
// lines are ignored; the first other line is a header of comma-separated column names;
// then one row per grid point, z varying fastest. Columns are read by name; y and z are
// required, all others are optional here and checked when asked for (field()). The grid is
// rebuilt from the unique y and z values (equal within 1e-9 of the coordinate range), and
// every (y, z) pair must appear exactly once. Values are parsed with std::from_chars; "nan"
// and "inf" are accepted except in y and z (a coarse-graining writer may mark empty cells
// with NaN). The last line must end with a newline (a file cut short mid-line is refused).
// Any malformed input throws std::runtime_error "FILE:LINE: what".
//
// Standard library and Eigen only.
#pragma once

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <istream>
#include <map>
#include <stdexcept>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

#include "fields.hpp"

namespace granular::kinetic_theory {

/// Columns of the fields CSV contract this library relies on.
inline const std::vector<std::string>& fields_csv_columns() {
  static const std::vector<std::string> cols{"y",  "z",  "n",  "n_S", "n_L",       "c", "c_S",
                                             "c_L", "rho", "Vx", "Vy", "Vz",        "T", "T_S",
                                             "T_L", "cL_over_c", "X"};
  return cols;
}

/// A fields CSV read into grid fields.
struct FieldsTable {
  std::string source;                  ///< file name (for messages)
  std::vector<std::string> columns;    ///< header order
  std::vector<std::string> comments;   ///< comment lines, without the leading '#'
  Grid grid;
  std::map<std::string, Field> fields; ///< every column except y and z, on the grid

  bool has(const std::string& name) const { return fields.count(name) != 0; }

  /// The field of column name; throws std::runtime_error naming the file if absent.
  const Field& field(const std::string& name) const {
    auto it = fields.find(name);
    if (it == fields.end()) {
      std::string have;
      for (const auto& c : columns) have += (have.empty() ? "" : ",") + c;
      throw std::runtime_error(source + ": required column '" + name +
                               "' is missing (columns: " + have + ")");
    }
    return it->second;
  }
};

namespace detail {

inline std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t' || s.front() == '\r')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

inline std::vector<std::string_view> split_commas(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t start = 0;
  while (true) {
    const std::size_t p = line.find(',', start);
    out.push_back(trim(line.substr(start, p == std::string_view::npos ? std::string_view::npos : p - start)));
    if (p == std::string_view::npos) break;
    start = p + 1;
  }
  return out;
}

[[noreturn]] inline void csv_error(const std::string& source, std::size_t line, const std::string& what) {
  throw std::runtime_error(source + ":" + std::to_string(line) + ": " + what);
}

inline double parse_number(std::string_view tok, const std::string& source, std::size_t line,
                           const std::string& column) {
  if (!tok.empty() && tok.front() == '+') tok.remove_prefix(1);
  double v = 0;
  const auto* b = tok.data();
  const auto* e = tok.data() + tok.size();
  const auto r = std::from_chars(b, e, v);
  if (tok.empty() || r.ec != std::errc() || r.ptr != e)
    csv_error(source, line, "column '" + column + "': '" + std::string(tok) + "' is not a number");
  return v;
}

/// Unique sorted values, merging those within tol.
inline std::vector<double> unique_coordinates(std::vector<double> v, double tol) {
  std::sort(v.begin(), v.end());
  std::vector<double> u;
  for (double x : v)
    if (u.empty() || x - u.back() > tol) u.push_back(x);
  return u;
}

inline std::size_t locate(const std::vector<double>& u, double x, double tol) {
  auto it = std::lower_bound(u.begin(), u.end(), x - tol);
  return static_cast<std::size_t>(it - u.begin());  // valid by construction
}

}  // namespace detail

/// Parse a fields CSV from a stream; source names it in error messages.
inline FieldsTable parse_fields_csv(std::istream& in, const std::string& source) {
  FieldsTable t;
  t.source = source;
  std::string raw;
  std::size_t lineno = 0, header_line = 0;
  std::vector<std::vector<double>> cols;
  std::vector<std::size_t> row_lines;
  int iy_col = -1, iz_col = -1;
  while (std::getline(in, raw)) {
    ++lineno;
    const std::string_view line = detail::trim(raw);
    if (line.empty()) continue;
    if (in.eof())  // getline stopped at the end of the data, not at a newline
      detail::csv_error(source, lineno, "last line has no terminating newline (truncated file?)");
    if (line.front() == '#') {
      t.comments.emplace_back(line.substr(1));
      continue;
    }
    const auto tok = detail::split_commas(line);
    if (t.columns.empty()) {
      header_line = lineno;
      for (std::size_t i = 0; i < tok.size(); ++i) {
        const std::string name(tok[i]);
        if (name.empty()) detail::csv_error(source, lineno, "header: column " + std::to_string(i + 1) + " has an empty name");
        if (std::find(t.columns.begin(), t.columns.end(), name) != t.columns.end())
          detail::csv_error(source, lineno, "header: duplicate column '" + name + "'");
        if (name == "y") iy_col = static_cast<int>(i);
        if (name == "z") iz_col = static_cast<int>(i);
        t.columns.push_back(name);
      }
      if (iy_col < 0 || iz_col < 0)
        detail::csv_error(source, lineno, std::string("header: required column '") + (iy_col < 0 ? "y" : "z") +
                                              "' is missing (got '" + std::string(line) + "')");
      cols.resize(t.columns.size());
      continue;
    }
    if (tok.size() != t.columns.size())
      detail::csv_error(source, lineno, "expected " + std::to_string(t.columns.size()) +
                                            " comma-separated values (as in the header on line " +
                                            std::to_string(header_line) + "), found " + std::to_string(tok.size()));
    for (std::size_t i = 0; i < tok.size(); ++i) {
      const double v = detail::parse_number(tok[i], source, lineno, t.columns[i]);
      if ((static_cast<int>(i) == iy_col || static_cast<int>(i) == iz_col) && !std::isfinite(v))
        detail::csv_error(source, lineno, "column '" + t.columns[i] + "' must be finite, got '" + std::string(tok[i]) + "'");
      cols[i].push_back(v);
    }
    row_lines.push_back(lineno);
  }
  if (in.bad()) throw std::runtime_error(source + ": read error");
  if (t.columns.empty()) detail::csv_error(source, lineno, "no header row (file empty or only comments)");
  if (row_lines.empty()) detail::csv_error(source, lineno, "no data rows after the header on line " + std::to_string(header_line));

  const auto& ys = cols[static_cast<std::size_t>(iy_col)];
  const auto& zs = cols[static_cast<std::size_t>(iz_col)];
  auto span_of = [](const std::vector<double>& v) {
    const auto [a, b] = std::minmax_element(v.begin(), v.end());
    return std::max(1.0, *b - *a);
  };
  const double ty = 1e-9 * span_of(ys), tz = 1e-9 * span_of(zs);
  t.grid.y = detail::unique_coordinates(ys, ty);
  t.grid.z = detail::unique_coordinates(zs, tz);
  const std::size_t ny = t.grid.ny(), nz = t.grid.nz();
  if (ny * nz != row_lines.size())
    detail::csv_error(source, row_lines.back(),
                      "the " + std::to_string(row_lines.size()) + " data rows do not form a full grid of the " +
                          std::to_string(ny) + " unique y x " + std::to_string(nz) + " unique z values (" +
                          std::to_string(ny * nz) + " rows expected)");
  std::vector<std::size_t> where(ny * nz, 0);  // row index + 1
  for (std::size_t r = 0; r < row_lines.size(); ++r) {
    const std::size_t iy = detail::locate(t.grid.y, ys[r], ty), iz = detail::locate(t.grid.z, zs[r], tz);
    const std::size_t idx = iy * nz + iz;
    if (where[idx] != 0)
      detail::csv_error(source, row_lines[r], "duplicate grid point (y = " + detail::format_number(ys[r]) +
                                                  ", z = " + detail::format_number(zs[r]) + "), first on line " +
                                                  std::to_string(row_lines[where[idx] - 1]));
    where[idx] = r + 1;
  }
  for (std::size_t i = 0; i < t.columns.size(); ++i) {
    if (static_cast<int>(i) == iy_col || static_cast<int>(i) == iz_col) continue;
    Field f(static_cast<Eigen::Index>(ny), static_cast<Eigen::Index>(nz));
    for (std::size_t idx = 0; idx < ny * nz; ++idx) f.data()[idx] = cols[i][where[idx] - 1];
    t.fields.emplace(t.columns[i], std::move(f));
  }
  return t;
}

/// Read a fields CSV file; throws std::runtime_error "FILE:LINE: what" when malformed and
/// "FILE: cannot open" when it cannot be read.
inline FieldsTable read_fields_csv(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open for reading");
  return parse_fields_csv(in, path);
}

}  // namespace granular::kinetic_theory

#pragma once
// A trajectory CSV as a table of numbers by column name (private to src/run: the trajectory
// reader and the replay port share it).
#include <cmath>
#include <map>
#include <string>
#include <vector>

#include "vsfc/sim/simulator.hpp"

namespace vsfc::detail {

/// Task axis names, as in the column names (f_meas_x_N, ...).
inline constexpr const char* kAxis[3] = {"x", "y", "z"};

/// The '#' lines, the column index of each name and the rows of a trajectory CSV.
struct LogTable {
  /// The arm's joint count: the columns q1_rad .. qN_rad (with qdI_rad_s and tauI_N_m for each),
  /// 1..kMaxDof.
  int joints = 0;
  std::vector<std::string> comments;
  std::map<std::string, size_t> col;
  std::vector<std::vector<double>> rows;
  double get(size_t r, const std::string& name, double dflt = std::nan("")) const {
    auto it = col.find(name);
    return it == col.end() ? dflt : rows[r][it->second];
  }
  bool has(const std::string& name) const { return col.count(name) > 0; }
};

/// Reads a trajectory CSV (simulate's or a run log). A torn last row (no end of line: the writer
/// was killed) is dropped and said in *warnings, or thrown as InputError without them; anything
/// else malformed (also joint columns missing, or more than kMaxDof joints) throws InputError
/// naming the file and line.
LogTable read_log_table(const std::string& path, std::vector<std::string>* warnings = nullptr);

/// Row r as a TrajectoryRow (NaN for a column the table lacks; flags default to 0).
TrajectoryRow row_of(const LogTable& t, size_t r);

}  // namespace vsfc::detail

#pragma once
// Trajectory CSVs read back: `simulate`'s output or a run log (LOG, or LOG.partial after a kill),
// by column name (docs/runner.md, "The log").
#include <string>
#include <vector>

#include "vsfc/sim/simulator.hpp"

namespace vsfc {

/// A trajectory CSV read back: simulate's output or a run log (LOG, or LOG.partial after a kill).
struct TrajectoryLog {
  std::vector<TrajectoryRow> rows;
  /// A run log's phase of each row (0 running, 1 unloading, 2 holding, 3 link lost); empty for
  /// simulate's CSV.
  std::vector<int> phase;
  /// A torn last row (a run killed while writing it) is dropped and said here.
  std::vector<std::string> warnings;
};
/// Reads a trajectory CSV written by `simulate` or `run` (by column name). Throws InputError
/// naming the file and line for anything but a torn last row.
TrajectoryLog read_trajectory_log(const std::string& path);
/// The rows only (a torn last row is dropped).
std::vector<TrajectoryRow> read_trajectory_csv(const std::string& path);

}  // namespace vsfc

// Reading trajectory CSVs back: simulate's output and run logs
// (include/vsfc/run/trajectory_log.hpp).
#include "vsfc/run/trajectory_log.hpp"

#include <fmt/format.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iterator>

#include "log_table.hpp"
#include "vsfc/util/errors.hpp"

namespace vsfc {
namespace detail {
namespace {

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> out;
  std::string cur;
  for (char ch : line) {
    if (ch == ',') {
      out.push_back(cur);
      cur.clear();
    } else if (ch != '\r') {
      cur += ch;
    }
  }
  out.push_back(cur);
  return out;
}

// The joint count of a header: q1_rad .. qN_rad, each with its rate and torque column.
int joint_columns(const LogTable& t, const std::string& path, long lineno) {
  int n = 0;
  while (t.has(fmt::format("q{}_rad", n + 1))) ++n;
  if (n > kMaxDof)
    throw InputError(fmt::format("{}:{}: {} joint columns (q1_rad .. q{}_rad); allowed 1..{}", path,
                                 lineno, n, n, kMaxDof));
  for (int i = 1; i <= n; ++i)
    for (const std::string& c : {fmt::format("qd{}_rad_s", i), fmt::format("tau{}_N_m", i)})
      if (!t.has(c))
        throw InputError(fmt::format("{}:{}: column {} missing (the log has q1_rad .. q{}_rad)",
                                     path, lineno, c, n));
  return n;
}

}  // namespace

// A row is complete only when its newline is there: a process killed while writing its log
// leaves a torn last row, which is dropped with a warning (everything before it is intact).
LogTable read_log_table(const std::string& path, std::vector<std::string>* warnings) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(fmt::format("{}: cannot open the log", path));
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  LogTable t;
  bool header = false;
  long lineno = 0;
  for (size_t pos = 0; pos < text.size();) {
    const size_t nl = text.find('\n', pos);
    const bool torn = nl == std::string::npos;
    const std::string line = text.substr(pos, torn ? std::string::npos : nl - pos);
    pos = torn ? text.size() : nl + 1;
    ++lineno;
    if (line.empty() || line == "\r") continue;
    if (torn && header) {
      const std::string w = fmt::format(
          "{}:{}: the last row is torn (no end of line: the run was killed while writing it); "
          "it is ignored, the {} rows before it are read",
          path, lineno, t.rows.size());
      if (!warnings) throw InputError(w);
      warnings->push_back(w);
      break;
    }
    if (line[0] == '#') {
      t.comments.push_back(line);
      continue;
    }
    const std::vector<std::string> f = split(line);
    if (!header) {
      for (size_t i = 0; i < f.size(); ++i) t.col[f[i]] = i;
      if (!t.has("t_s") || !t.has("q1_rad") || !t.has("h_z_N"))
        throw InputError(fmt::format("{}:{}: not a vsfc trajectory (needs t_s, q1_rad, ..., h_z_N)",
                                     path, lineno));
      t.joints = joint_columns(t, path, lineno);
      header = true;
      continue;
    }
    if (f.size() != t.col.size())
      throw InputError(
          fmt::format("{}:{}: {} fields, the header has {}", path, lineno, f.size(), t.col.size()));
    std::vector<double> v(f.size());
    for (size_t i = 0; i < f.size(); ++i) {
      char* end = nullptr;
      v[i] = std::strtod(f[i].c_str(), &end);
      if (end == f[i].c_str())
        throw InputError(
            fmt::format("{}:{}: field {} '{}' is not a number", path, lineno, i + 1, f[i]));
    }
    t.rows.push_back(std::move(v));
  }
  if (!header) throw InputError(fmt::format("{}: empty log", path));
  return t;
}

TrajectoryRow row_of(const LogTable& t, size_t r) {
  TrajectoryRow x{};
  x.t = t.get(r, "t_s");
  x.q = VecN(t.joints), x.qd = VecN(t.joints), x.tau = VecN(t.joints);
  for (int i = 0; i < t.joints; ++i) {
    x.q[i] = t.get(r, fmt::format("q{}_rad", i + 1));
    x.qd[i] = t.get(r, fmt::format("qd{}_rad_s", i + 1));
    x.tau[i] = t.get(r, fmt::format("tau{}_N_m", i + 1));
  }
  for (int a = 0; a < 3; ++a) {
    x.p_tool[a] = t.get(r, fmt::format("tool_{}_m", kAxis[a]));
    x.f_true[a] = t.get(r, fmt::format("f_true_{}_N", kAxis[a]));
    x.f_meas[a] = t.get(r, fmt::format("f_meas_{}_N", kAxis[a]));
    x.f_filt[a] = t.get(r, fmt::format("f_filt_{}_N", kAxis[a]));
    x.f_d[a] = t.get(r, fmt::format("f_d_{}_N", kAxis[a]));
    x.h[a] = t.get(r, fmt::format("h_{}_N", kAxis[a]));
    x.z[a] = t.get(r, fmt::format("z_{}_N", kAxis[a]));
    x.w[a] = t.get(r, fmt::format("w_{}_N", kAxis[a]));
    x.X_f[a] = t.get(r, fmt::format("X_f_{}_m", kAxis[a]));
  }
  x.V = t.get(r, "V_N2");
  x.dV = t.get(r, "dV_N2");
  x.V_dot = t.get(r, "V_dot_N2_s");
  x.contact = t.get(r, "contact", 0) != 0;
  x.saturated = t.get(r, "sensor_saturated", 0) != 0;
  x.dls = t.get(r, "dls", 0) != 0;
  x.tau_saturated = static_cast<int>(t.get(r, "tau_saturated_joints", 0));
  x.joint_limit = static_cast<int>(t.get(r, "joint_limit_joints", 0));
  x.posture_error = t.get(r, "posture_error_rad", 0);
  return x;
}

}  // namespace detail

TrajectoryLog read_trajectory_log(const std::string& path) {
  TrajectoryLog out;
  const detail::LogTable t = detail::read_log_table(path, &out.warnings);
  out.rows.reserve(t.rows.size());
  for (size_t r = 0; r < t.rows.size(); ++r) {
    out.rows.push_back(detail::row_of(t, r));
    if (t.has("phase")) out.phase.push_back(static_cast<int>(t.get(r, "phase")));
  }
  return out;
}

std::vector<TrajectoryRow> read_trajectory_csv(const std::string& path) {
  return read_trajectory_log(path).rows;
}

}  // namespace vsfc

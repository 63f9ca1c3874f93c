#include "vsfc/sim/plot.hpp"

#include <fmt/format.h>

#include <cmath>

#include "vsfc/util/output.hpp"
#include "vsfc/util/svg.hpp"

namespace vsfc {

std::vector<std::string> write_plots(const std::string& prefix, const Case& c,
                                     const SimulationResult& r) {
  const auto& rows = r.rows;
  const Summary& s = r.summary;
  const int ax = s.step_axis;
  const char* axn[3] = {"x", "y", "z"};
  auto series = [&](const char* label, auto get, const char* color, bool dashed = false,
                    double width = 1.4) {
    svg::Series se;
    se.label = label;
    se.color = color;
    se.dashed = dashed;
    se.width = width;
    for (const auto& row : rows) {
      se.x.push_back(row.t);
      se.y.push_back(get(row));
    }
    return se;
  };
  const std::string law = c.controller.law;
  std::vector<std::string> written;

  svg::Chart f;
  f.title = fmt::format("Contact force, task {} ({} law, T_F = {:.1f} ms): settling {}", axn[ax],
                        law, c.controller.force_period_s * 1e3,
                        s.settling_time_s ? fmt::format("{:.2f} s", *s.settling_time_s) : "never");
  f.x_label = "time t [s]";
  f.y_label = fmt::format("force f_{} [N]", axn[ax]);
  // A robot's log has no true force (NaN): its latest force sample is shown instead.
  const bool truth = !r.rows.empty() && std::isfinite(r.rows.front().f_true[ax]);
  if (truth)
    f.series.push_back(series(
        "true contact force", [&](const auto& q) { return q.f_true[ax]; }, "#1f77b4", false, 1.2));
  else
    f.series.push_back(series(
        "measured force (latest sample)", [&](const auto& q) { return q.f_meas[ax]; }, "#1f77b4",
        false, 1.2));
  f.series.push_back(series(
      "filtered measurement", [&](const auto& q) { return q.f_filt[ax]; }, "#ff7f0e"));
  f.series.push_back(series(
      "desired f_d", [&](const auto& q) { return q.f_d[ax]; }, "#000000", true, 1.6));
  const bool has_step = !c.reference.segment.empty();
  const double y0 = c.reference.initial_N[static_cast<size_t>(ax)];
  const double yf = has_step ? c.reference.segment[0].force_N[static_cast<size_t>(ax)] : y0;
  const double t_step = has_step ? c.reference.segment[0].start_s : 0.0;
  f.band = std::make_pair(yf - s.band_N, yf + s.band_N);
  f.band_label = fmt::format("spec band +-{:.3g} N", s.band_N);
  f.legend_bottom = yf >= y0;
  if (has_step) f.markers.push_back({t_step, "step"});
  if (s.settling_time_s && has_step)
    f.markers.push_back({t_step + c.reference.segment[0].ramp_s + *s.settling_time_s, "settled"});
  svg::Chart fxy;
  fxy.title = "Tangential contact forces";
  fxy.x_label = "time t [s]";
  fxy.y_label = "force [N]";
  for (int j = 0; j < 3; ++j) {
    if (j == ax) continue;
    fxy.series.push_back(series(
        fmt::format("{} f_{}", truth ? "true" : "measured", axn[j]).c_str(),
        [&, j](const auto& q) { return truth ? q.f_true[j] : q.f_meas[j]; },
        j == 0 ? "#d62728" : "#9467bd"));
  }
  const std::string pf = prefix + "-force.svg";
  write_file_atomic(pf, svg::render({f, fxy}));
  written.push_back(pf);

  svg::Chart h;
  h.title = c.simulate.mode == "continuous" ? "Switching function h (continuous analysis model)"
                                            : "Switching function h (at force ticks, held)";
  h.x_label = "time t [s]";
  h.y_label = "h [N]";
  const char* colors[3] = {"#d62728", "#9467bd", "#1f77b4"};
  for (int j = 0; j < 3; ++j)
    h.series.push_back(series(
        fmt::format("h_{}", axn[j]).c_str(), [&, j](const auto& q) { return q.h[j]; }, colors[j]));
  svg::Chart z;
  z.title = "Switching law output z and second filter state w";
  z.x_label = "time t [s]";
  z.y_label = "z, w [N]";
  z.series.push_back(series(
      fmt::format("z_{}", axn[ax]).c_str(), [&](const auto& q) { return q.z[ax]; }, "#ff7f0e",
      false, 1.0));
  z.series.push_back(series(
      fmt::format("w_{}", axn[ax]).c_str(), [&](const auto& q) { return q.w[ax]; }, "#1f77b4"));
  const std::string ph = prefix + "-h.svg";
  write_file_atomic(ph, svg::render({h, z}));
  written.push_back(ph);

  svg::Chart v;
  const bool cont = c.simulate.mode == "continuous";
  v.title =
      cont ? "Lyapunov function V = 1/2 h^T h" : "Lyapunov function V = 1/2 h^T h (at force ticks)";
  v.x_label = "time t [s]";
  v.y_label = "V [N^2]";
  v.series.push_back(series(
      "V", [](const auto& q) { return q.V; }, "#1f77b4"));
  svg::Chart vd;
  vd.title =
      cont ? "Its derivative V' = h^T h' from the model's right-hand side"
           : "V' = h^T h' just after each force-loop update (from the plant's right-hand side)";
  vd.x_label = "time t [s]";
  vd.y_label = "V' [N^2/s]";
  vd.series.push_back(series(
      "V'", [](const auto& q) { return q.V_dot; }, "#d62728"));
  std::vector<svg::Chart> charts = {v, vd};
  if (!cont) {
    svg::Chart dv;
    dv.title = "Discrete change over each force period, dV_k = V_k - V_(k-1)";
    dv.x_label = "time t [s]";
    dv.y_label = "dV [N^2]";
    dv.series.push_back(series(
        "dV_k", [](const auto& q) { return q.dV; }, "#9467bd"));
    charts.push_back(dv);
  }
  const std::string pv = prefix + "-lyapunov.svg";
  write_file_atomic(pv, svg::render(charts));
  written.push_back(pv);
  return written;
}

}  // namespace vsfc

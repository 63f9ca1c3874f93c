// `vsfc simulate [CASE]`: the closed loop of arm, sensor, environment and hybrid controller.
#include <fmt/format.h>

#include <filesystem>

#include "commands.hpp"
#include "default_case.hpp"
#include "vsfc/io/case.hpp"
#include "vsfc/sim/plot.hpp"
#include "vsfc/sim/simulator.hpp"
#include "vsfc/util/output.hpp"

namespace vsfc::cli {

namespace {

struct SimulateOptions {
  std::string file;
  std::string trajectory, summary, plot;
  std::vector<std::string> sets;
  bool no_plot = false;
};

std::string opt_text(const std::optional<double>& v, const char* unit) {
  return v ? fmt::format("{:.3f} {}", *v, unit) : std::string("never (null)");
}

int run_simulate(const SimulateOptions& o) {
  const Case c = o.file.empty() ? load_case_text(kDefaultCaseText, kDefaultCaseName, o.sets)
                                : load_case(o.file, o.sets);
  // Plots are written by default, named after the case (PREFIX-force.svg, ...).
  const std::string plot_prefix =
      o.no_plot ? ""
                : (!o.plot.empty()  ? o.plot
                   : c.file.empty() ? "paper-fig4-sign"
                                    : std::filesystem::path(c.file).stem().string());
  std::vector<NamedPath> outputs = {{"-o", o.trajectory}, {"--summary", o.summary}};
  for (const char* suffix : {"-force.svg", "-h.svg", "-lyapunov.svg"})
    if (!plot_prefix.empty()) outputs.push_back({"--plot", plot_prefix + suffix});
  check_distinct_paths({{"CASE", o.file}, {"robot.urdf", c.robot.urdf}}, outputs);
  const SimulationResult r = simulate(c);
  const Summary& s = r.summary;
  const char* ax = s.step_axis == 0 ? "x" : (s.step_axis == 1 ? "y" : "z");
  fmt::print("case {}: {} law, {} sensor, mode {}, {:.3f} s simulated\n",
             c.file.empty() ? kDefaultCaseName : c.file, c.controller.law, c.tool.sensor,
             c.simulate.mode, c.simulate.duration_s);
  if (!c.reference.segment.empty()) {
    const ReferenceSegment& g = c.reference.segment[0];
    fmt::print(
        "  force step on task {}: {} N -> {} N at {} s (ramp {} s); spec band +-{:.4f} N; times "
        "below are after the step\n",
        ax, c.reference.initial_N[static_cast<size_t>(s.step_axis)],
        g.force_N[static_cast<size_t>(s.step_axis)], g.start_s, g.ramp_s, s.band_N);
  }
  fmt::print("  settling time        {}\n", opt_text(s.settling_time_s, "s"));
  fmt::print("  overshoot            {:.2f} %\n", s.overshoot_pct);
  fmt::print("  steady-state error   {:.4f} N (mean f_d - f over the last {:g} s)\n",
             s.steady_state_error_N, c.spec.window_s);
  fmt::print("  steady ripple (p-p)  {:.4f} N (over the last {:g} s)\n", s.steady_ripple_pp_N,
             c.spec.window_s);
  fmt::print("  sliding band         {:.4f} N (max |h| after reaching)\n", s.sliding_band_N);
  fmt::print("  reaching time        {}\n", opt_text(s.reaching_time_s, "s"));
  fmt::print("  final force          {:.4f} N (mean of the last 10%)\n", s.final_force_N);
  fmt::print(
      "  torque saturated     {} ticks; damped least squares {} ticks; sensor saturated {} "
      "samples\n",
      s.torque_saturated_ticks, s.dls_ticks, s.sensor_saturated_samples);
  fmt::print("  joint limits         {} rows with a joint outside its range [q_min, q_max]\n",
             s.joint_limit_rows);
  if (const int n = r.rows.empty() ? 6 : static_cast<int>(r.rows.front().q.size()); n > 6)
    fmt::print(
        "  null-space posture   max |q_n - q| = {:.3g} rad over the run ({} joints, K_pn {:g} "
        "1/s^2, K_vn {:g} 1/s)\n",
        s.posture_error_max_rad, n, c.controller.posture_Kp_1_per_s2,
        c.controller.posture_Kv_1_per_s);
  const std::string method = s.cvode.method;
  const char* name = method == "bdf"      ? "CVODE BDF"
                     : method == "bs3"    ? "Bogacki-Shampine 3(2)"
                     : method == "dopri5" ? "Dormand-Prince 5(4)"
                                          : "Bogacki-Shampine 3(2), then CVODE BDF";
  fmt::print(
      "  integrator           {}: {} steps ({} rejected), {} rhs evals, {} jac evals, {} "
      "restarts, {} events{}\n",
      name, s.cvode.steps, s.cvode.rejected, s.cvode.rhs_evals, s.cvode.jac_evals, s.cvode.reinits,
      s.cvode.events,
      std::isnan(s.cvode.switched_at_s)
          ? std::string()
          : fmt::format(" (stiff plant: BDF from t = {:.4f} s)", s.cvode.switched_at_s));
  if (c.simulate.mode == "continuous")
    fmt::print("  sign-law events      {} (arrivals at h = 0 and exits from sliding)\n",
               s.switching_events);
  fmt::print("  speed                {:.3f} s wall, {:.1f} x real time\n", s.wall_s, s.rtf);
  if (!o.trajectory.empty()) write_trajectory_csv(o.trajectory, r.rows);
  if (!o.summary.empty()) write_file_atomic(o.summary, summary_json(s));
  if (!plot_prefix.empty())
    for (const auto& p : write_plots(plot_prefix, c, r)) fmt::print("  wrote {}\n", p);
  return 0;
}

}  // namespace

void setup_simulate(CLI::App& app, Runner& run) {
  auto o = std::make_shared<SimulateOptions>();
  CLI::App* s = app.add_subcommand(
      "simulate", "Simulate the closed loop (arm, wrist sensor, environment, hybrid controller)");
  s->add_option("CASE", o->file, "Case file (.toml); default: the embedded paper Fig. 4 case");
  s->add_option("-o,--trajectory", o->trajectory, "Trajectory CSV (one row per position tick)");
  s->add_option("--summary", o->summary, "Summary JSON");
  s->add_option("--plot", o->plot,
                "SVG plots PREFIX-force.svg, PREFIX-h.svg, PREFIX-lyapunov.svg (default PREFIX: "
                "the case file's name, in the current folder)");
  s->add_flag("--no-plot", o->no_plot, "Write no plots");
  add_set_option(*s, o->sets);
  s->callback([&run, o] { run = [o] { return run_simulate(*o); }; });
}

}  // namespace vsfc::cli

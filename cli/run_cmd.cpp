// `vsfc run CASE`, `vsfc plant CASE`, `vsfc analyze LOG` (docs/runner.md, docs/protocol.md).
#include <fmt/format.h>

#include <cmath>
#include <fstream>
#include <utility>
#include <vector>

#include "commands.hpp"
#include "default_case.hpp"
#include "vsfc/control/controller.hpp"
#include "vsfc/io/case.hpp"
#include "vsfc/io/schema.hpp"
#include "vsfc/run/peer.hpp"
#include "vsfc/run/runner.hpp"
#include "vsfc/sim/plot.hpp"
#include "vsfc/util/errors.hpp"
#include "vsfc/util/output.hpp"
#include "vsfc/verify/verify.hpp"

namespace vsfc::cli {

namespace {

Case load(const std::string& file, const std::vector<std::string>& sets) {
  return file.empty() ? load_case_text(kDefaultCaseText, kDefaultCaseName, sets)
                      : load_case(file, sets);
}

std::string us(int64_t ns) {
  return fmt::format("{:.1f} us", static_cast<double>(ns) * 1e-3);
}

// A flag that has no case key obeys a range of its own (docs/runner.md): NaN never does, inf
// only where allowed.
double check_flag(const char* flag, double v, const schema::Num& spec, const char* note = "") {
  const bool lo = spec.min_open ? v > spec.min : v >= spec.min;
  const bool hi = spec.max_open ? v < spec.max : v <= spec.max;
  if (!(lo && hi) || (std::isinf(v) && !spec.allow_inf)) {
    schema::Num finite = spec;
    finite.allow_inf = false;
    throw InputError(fmt::format("{} {}: allowed {} {}{}{}", flag, format_number(v),
                                 schema::range_text(finite), spec.unit,
                                 spec.allow_inf ? ", inf allowed" : "", note));
  }
  return v;
}

// A flag that overrides a case key is applied as that key (--set), so it obeys the key's range;
// the message names the flag.
Case load_with(const std::string& file, std::vector<std::string> sets, const char* flag,
               const char* key, const double* value) {
  if (value) sets.push_back(fmt::format("{}={}", key, schema::toml_number(*value)));
  try {
    return load(file, sets);
  } catch (const InputError& e) {
    const std::string m = e.what();
    if (!value || m.find(key) == std::string::npos) throw;
    throw InputError(fmt::format("{} {}: {}", flag, format_number(*value),
                                 m.rfind("--set: ", 0) == 0 ? m.substr(7) : m));
  }
}

struct RunCli {
  std::string file;
  RunOptions o;
  bool yes = false;
  std::vector<std::string> sets;
  double duration = 0;
  bool duration_given = false;
};

int run_run(RunCli& r) {
  // Every flag is checked before anything is connected or printed.
  const std::string& url = r.o.robot;
  bool on_loopback = url == "sim" || url == "sim:max";
  std::string replay_log;
  if (url.rfind("udp://", 0) == 0) {
    std::string host;
    int port = 0;
    proto::parse_udp_url(url, host, port, "--robot");
    on_loopback = host.rfind("127.", 0) == 0;
  } else if (url.rfind("replay:", 0) == 0) {
    replay_log = url.substr(7);
    if (replay_log.empty()) throw InputError("--robot replay:: the log to replay is missing");
    on_loopback = true;
  } else if (!on_loopback) {
    throw InputError(
        fmt::format("--robot {}: expected sim, sim:max, udp://HOST:PORT or replay:LOG", url));
  }
  if (r.o.rt != "enforce" && r.o.rt != "warn" && r.o.rt != "off")
    throw InputError(fmt::format("--rt {}: allowed: enforce, warn, off", r.o.rt));
  if (r.o.profile != "strict" && r.o.profile != "soft")
    throw InputError(fmt::format("--profile {}: allowed: strict, soft", r.o.profile));
  r.o.note = [](const std::string& text) { fmt::print(stderr, "vsfc run: note: {}\n", text); };
  check_flag("--replay-tolerance", r.o.replay_tolerance, schema::Num{.unit = "N m", .min = 0},
             " (a NaN, infinite or negative tolerance would disable the replay check)");
  const Case c = load_with(r.file, r.sets, "--duration", "simulate.duration_s",
                           r.duration_given ? &r.duration : nullptr);
  r.o.duration_s = -1;  // applied to the case
  check_distinct_paths({{"CASE", r.file}, {"--robot replay:", replay_log}},
                       {{"--log", r.o.log},
                        {"--log (its fault dump)", r.o.log.empty() ? "" : r.o.log + ".fault.csv"}});
  if (!on_loopback && !r.yes && !r.o.dry_run)
    throw InputError(fmt::format(
        "--robot {}: a real arm. vsfc is not a safety system; the robot's own safety layer and "
        "emergency stop come first. Check the case's [run] limits, run with --dry-run first, then "
        "confirm with --yes",
        r.o.robot));
  Case timed = c;
  apply_profile(timed, r.o.profile);
  fmt::print(
      "vsfc run: {} on {}, {} s at T_P = {:.4g} ms, force period {:.4g} ms, {} profile (state "
      "timeout {} ticks, commands valid {} ticks)\n",
      c.file.empty() ? "(embedded paper Fig. 4 case)" : c.file, r.o.robot, c.simulate.duration_s,
      1e3 * c.controller.position_period_s, 1e3 * c.controller.force_period_s, r.o.profile,
      timed.run.state_timeout_ticks, timed.run.command_valid_ticks);
  const RunReport rep = run_robot(c, r.o);
  fmt::print("  real time: {}\n  calibration: {}\n", rep.rt_obtained, rep.calibration);
  if (!rep.preflight.empty()) fmt::print("  link check: {}\n", rep.preflight);
  if (rep.completed)
    fmt::print("  completed: {} cycles, {:.3f} s{}\n", rep.cycles, rep.t_end_s,
               rep.reason.empty() ? "" : " (" + rep.reason + ")");
  else
    fmt::print("  STOPPED at t = {:.4f} s by {} ({}): {}\n", rep.t_end_s, trip_name(rep.trip),
               static_cast<int>(rep.trip), rep.reason);
  fmt::print(
      "  timing ({} cycles): wake latency p50 {}, p99 {}, max {}; compute p50 {}, p99 {}, max "
      "{}; round trip p50 {}, p99 {}, max {}\n",
      rep.cycles, us(rep.wake_p50_ns), us(rep.wake_p99_ns), us(rep.wake_max_ns),
      us(rep.compute_p50_ns), us(rep.compute_p99_ns), us(rep.compute_max_ns), us(rep.rtt_p50_ns),
      us(rep.rtt_p99_ns), us(rep.rtt_max_ns));
  if (!rep.wake_histogram.empty()) fmt::print("  wake latency histogram: {}\n", rep.wake_histogram);
  fmt::print("  deadline misses {}, missed robot ticks {}, log rows dropped {}\n",
             rep.deadline_misses, rep.missed_slots, rep.log_dropped);
  if (!rep.link.empty()) fmt::print("  link: {}\n", rep.link);
  if (r.o.robot.rfind("replay:", 0) == 0)
    fmt::print("  replay: largest |tau - tau_logged| = {:.3g} N m (tolerance {:.3g} N m)\n",
               rep.replay_max_diff, r.o.replay_tolerance);
  for (const auto& w : rep.warnings) fmt::print(stderr, "vsfc run: warning: {}\n", w);
  if (!r.o.log.empty()) fmt::print("  wrote {}\n", r.o.log);
  if (!rep.fault_dump.empty()) fmt::print("  wrote {} (the last cycles)\n", rep.fault_dump);
  if (rep.completed) return kExitOk;
  if (rep.trip == Trip::kLinkLost || rep.trip == Trip::kPeerFault) return kExitRuntime;
  return kExitCheckFailed;
}

struct PlantCli {
  std::string file;
  PeerOptions o;
  std::string pace = "realtime";
  std::vector<std::string> sets;
};

int run_plant(PlantCli& p) {
  // Every flag is checked before the port is bound and "listening" is said.
  std::string host;
  int port = 0;
  proto::parse_udp_url(p.o.listen, host, port, "--listen");
  if (p.pace != "realtime" && p.pace != "max")
    throw InputError(fmt::format("--pace {}: allowed: realtime, max", p.pace));
  p.o.realtime = p.pace == "realtime";
  if (p.o.rt != "enforce" && p.o.rt != "warn" && p.o.rt != "off")
    throw InputError(fmt::format("--rt {}: allowed: enforce, warn, off", p.o.rt));
  if (p.o.profile != "strict" && p.o.profile != "soft")
    throw InputError(fmt::format("--profile {}: allowed: strict, soft", p.o.profile));
  check_flag("--wait-hello", p.o.wait_hello_s,
             schema::Num{.unit = "s", .min = 0, .max = 3600, .min_open = true});
  check_flag("--max-time", p.o.max_s, schema::Num{.unit = "s", .min = 0, .max = 3610},
             " (0: simulate.duration_s + 10 s; at most the longest run, 3600 s, + 10 s)");
  const std::string& nf = p.o.faults.nan_in;
  if (nf != "wrench" && nf != "q" && nf != "qd" && nf != "tau_applied")
    throw InputError(fmt::format("--nan-in {}: allowed: wrench, q, qd, tau_applied", nf));
  PeerFaults& f = p.o.faults;
  for (const auto& [flag, v] :
       std::vector<std::pair<const char*, double>>{{"--loss", f.loss},
                                                   {"--duplicate", f.duplicate},
                                                   {"--corrupt", f.corrupt},
                                                   {"--wrong-session", f.wrong_session},
                                                   {"--garbage", f.garbage}})
    check_flag(flag, v, schema::Num{.unit = "(probability)", .min = 0, .max = 1});
  const schema::Num when{.unit = "s of plant time", .min = 0, .allow_inf = true};
  for (const auto& [flag, v] :
       std::vector<std::pair<const char*, double>>{{"--burst-at", f.burst_at_s},
                                                   {"--freeze-sensor-at", f.freeze_sensor_at_s},
                                                   {"--nan-at", f.nan_at_s},
                                                   {"--saturate-at", f.saturate_at_s},
                                                   {"--spike-at", f.spike_at_s},
                                                   {"--lose-contact-at", f.lose_contact_at_s},
                                                   {"--stop-at", f.stop_at_s},
                                                   {"--drop-commands-at", f.drop_commands_at_s},
                                                   {"--spoof-at", f.spoof_at_s},
                                                   {"--seq-jump-at", f.seq_jump_at_s},
                                                   {"--tick-jump-at", f.tick_jump_at_s}})
    check_flag(flag, v, when);
  check_flag("--burst-ticks", static_cast<double>(f.burst_ticks),
             schema::Num{.unit = "ticks", .min = 0, .max = 1e9});
  check_flag("--spike-N", f.spike_N, schema::Num{.unit = "N"});
  const Case c = load(p.file, p.sets);
  if (!(f.delay_us >= 0) || !(f.jitter_us >= 0) ||
      f.delay_us + f.jitter_us > 0.5e6 * c.controller.position_period_s)
    throw InputError(fmt::format(
        "--delay-us {} --jitter-us {}: both >= 0 and together at most half the position period "
        "({:.0f} us)",
        f.delay_us, f.jitter_us, 0.5e6 * c.controller.position_period_s));
  const PeerReport r = run_peer(c, p.o);
  fmt::print(
      "vsfc plant: {}; {} ticks ({} of the plant); wake latency p50 {}, p99 {}, max {}; {} "
      "late commands, {} missed slots\n  real time: {}\n  link: {}\n",
      r.end, r.ticks, r.plant_ticks, us(r.wake_p50_ns), us(r.wake_p99_ns), us(r.wake_max_ns),
      r.late_commands, r.missed_slots, r.rt_obtained, r.link);
  if (r.end.find("HELLO arrived") != std::string::npos) return kExitRuntime;
  return r.watchdog || r.fault ? kExitRuntime : kExitOk;
}

struct AnalyzeCli {
  std::string log, file, plot;
  std::vector<std::string> sets;
};

int run_analyze(const AnalyzeCli& a) {
  std::string file = a.file;
  if (!a.plot.empty()) {
    std::vector<NamedPath> outs;
    for (const char* sfx : {"-force.svg", "-h.svg", "-lyapunov.svg"})
      outs.push_back({"--plot", a.plot + sfx});
    check_distinct_paths({{"LOG", a.log}, {"--case", a.file}}, outs);
  }
  if (file.empty()) {  // the case named in a run log's header
    std::ifstream in(a.log);
    std::string first;
    std::getline(in, first);
    const size_t k = first.find("case=");
    if (first.rfind("# vsfc run:", 0) == 0 && k != std::string::npos) {
      file = first.substr(k + 5, first.find(' ', k) - k - 5);
      if (file == "(embedded)") file.clear();
    }
  }
  const Case c = load(file, a.sets);
  TrajectoryLog log = read_trajectory_log(a.log);
  for (const auto& w : log.warnings) fmt::print(stderr, "vsfc analyze: warning: {}\n", w);
  // The closed loop is the running phase; the stop sequence (unloading, holding, a link-lost
  // row) is the loop's, not the controller's, and is left out.
  SimulationResult traj;
  size_t stop_rows = 0;
  for (size_t i = 0; i < log.rows.size(); ++i)
    if (log.phase.empty() || log.phase[i] == 0)
      traj.rows.push_back(std::move(log.rows[i]));
    else
      ++stop_rows;
  // Condition 4 compares |h| at consecutive force ticks and the metrics need a time step: with
  // fewer than two force ticks nothing is evaluated, and "holds" would be vacuous.
  const ControllerParams params = controller_params(c);
  long force_ticks = 0;
  for (const auto& row : traj.rows)
    if (std::lround(row.t / params.T_P()) % params.divider == 0) ++force_ticks;
  if (force_ticks < 2)
    throw InputError(fmt::format(
        "{}: {} rows ({} force ticks){}; analyze needs at least 2 force ticks ({} rows at {} "
        "position ticks per force tick): condition 4 compares |h| at consecutive force ticks and "
        "the metrics need a time step",
        a.log, traj.rows.size(), force_ticks,
        stop_rows > 0
            ? fmt::format(" in the run's running phase, {} in its stop sequence", stop_rows)
            : "",
        params.divider + 1, params.divider));
  const SampleResult r = analyze_trajectory(c, traj.rows);
  const Summary& m = r.metrics;
  fmt::print("vsfc analyze: {} against {}\n", a.log,
             file.empty() ? "(embedded paper Fig. 4 case)" : file);
  if (stop_rows > 0)
    fmt::print("  {} rows of the run, {} of its stop sequence (not analysed)\n", traj.rows.size(),
               stop_rows);
  fmt::print("  settling time        {}\n",
             m.settling_time_s ? fmt::format("{:.3f} s", *m.settling_time_s) : "does not settle");
  fmt::print("  overshoot            {:.2f} %\n", m.overshoot_pct);
  fmt::print("  steady-state error   {:.4f} N\n", m.steady_state_error_N);
  fmt::print("  steady ripple (p-p)  {:.4f} N (over the last {:g} s)\n", m.steady_ripple_pp_N,
             c.spec.window_s);
  fmt::print("  sliding band         {:.4f} N (max |h| after reaching)\n", m.sliding_band_N);
  fmt::print("  final force          {:.4f} N\n", m.final_force_N);
  fmt::print("  joint limits         {} rows with a joint outside its range\n", m.joint_limit_rows);
  if (!traj.rows.empty() && traj.rows.front().q.size() > 6)
    fmt::print("  null-space posture   max |q_n - q| = {:.3g} rad\n", m.posture_error_max_rad);
  const auto& c4 = r.conditions[3];
  fmt::print(
      "  condition 4 (Sarpturk, sampled): {} at {} force ticks, smallest margin {:.4g} N; band "
      "measured {:.4g} N, predicted b u0 T_F = {:.4g} N\n",
      c4.holds ? "holds" : "FAILS", c4.evaluated, c4.min_margin, r.band_measured_N,
      r.band_predicted_N);
  fmt::print(
      "  conditions 1-3: not evaluable from a log (they need the plant state and the position "
      "loop's error rates); run vsfc verify on the case\n");
  if (!a.plot.empty()) {
    traj.summary = r.metrics;
    for (const auto& path : write_plots(a.plot, c, traj)) fmt::print("  wrote {}\n", path);
  }
  return c4.holds ? kExitOk : kExitCheckFailed;
}

}  // namespace

void setup_run(CLI::App& app, Runner& run) {
  auto r = std::make_shared<RunCli>();
  CLI::App* s = app.add_subcommand(
      "run", "Drive a robot with the controller simulate uses (sim, udp://HOST:PORT, replay:LOG)");
  s->add_option("CASE", r->file, "Case file (.toml); default: the embedded paper Fig. 4 case");
  s->add_option("--robot", r->o.robot,
                "sim | sim:max | udp://HOST:PORT | replay:LOG (default: sim)");
  s->add_option("--log", r->o.log, "Trajectory CSV (simulate's columns + the runner's)");
  CLI::Option* duration = s->add_option("--duration", r->duration,
                                        "s: overrides simulate.duration_s, in its range (0, 3600]");
  s->add_option("--rt", r->o.rt, "enforce | warn | off: SCHED_FIFO and locked memory (warn)");
  s->add_option("--profile", r->o.profile,
                "strict (default: the case's timeouts, for an arm) | soft (a host that is not "
                "real time: timeouts of at least 250 ms; the bridge must allow them)");
  s->add_flag("--dry-run", r->o.dry_run, "Connect and monitor; never enable");
  s->add_flag("--yes", r->yes, "Confirm driving a robot that is not on loopback");
  s->add_option("--replay-tolerance", r->o.replay_tolerance,
                "replay: largest |tau - tau_logged| in N m (1e-9)");
  add_set_option(*s, r->sets);
  s->callback([&run, r, duration] {
    r->duration_given = duration->count() > 0;
    run = [r] { return run_run(*r); };
  });

  auto p = std::make_shared<PlantCli>();
  CLI::App* pl = app.add_subcommand(
      "plant", "The simulated arm behind protocol v2, with watchdog and fault injection");
  pl->add_option("CASE", p->file, "Case file (.toml); default: the embedded paper Fig. 4 case");
  pl->add_option("--listen", p->o.listen, "udp://HOST:PORT (default udp://127.0.0.1:47000)");
  pl->add_option("--pace", p->pace, "realtime (its own clock at T_P) | max (as fast as answered)");
  pl->add_option("--wait-hello", p->o.wait_hello_s, "s to wait for a host (30)");
  pl->add_option("--rt", p->o.rt, "enforce | warn | off: SCHED_FIFO and locked memory (off)");
  pl->add_option("--max-time", p->o.max_s, "plant s before it stops (simulate.duration_s + 10)");
  pl->add_option("--profile", p->o.profile,
                 "strict (default: a host may ask for a watchdog of run.command_valid_ticks at "
                 "most) | soft (at least 250 ms)");
  PeerFaults& f = p->o.faults;
  pl->add_option("--loss", f.loss, "probability of losing each STATE and COMMAND");
  pl->add_option("--burst-at", f.burst_at_s, "s: lose everything from here ...");
  pl->add_option("--burst-ticks", f.burst_ticks, "... for this many ticks");
  pl->add_option("--delay-us", f.delay_us, "STATE sent this late, us");
  pl->add_option("--jitter-us", f.jitter_us, "plus up to this much, uniformly, us");
  pl->add_option("--duplicate", f.duplicate, "probability of sending a STATE twice");
  pl->add_option("--corrupt", f.corrupt, "probability of a STATE with a bad CRC");
  pl->add_option("--wrong-session", f.wrong_session, "probability of an extra foreign STATE");
  pl->add_option("--garbage", f.garbage, "probability of an extra packet of random bytes");
  pl->add_option("--freeze-sensor-at", f.freeze_sensor_at_s, "s: the wrench stops changing");
  pl->add_option("--nan-at", f.nan_at_s, "s: a field of the STATE becomes NaN (--nan-in)");
  pl->add_option("--nan-in", f.nan_in, "wrench (default) | q | qd | tau_applied");
  pl->add_option("--saturate-at", f.saturate_at_s, "s: the sensor reads its range");
  pl->add_option("--spike-at", f.spike_at_s, "s: one force sample gets --spike-N added");
  pl->add_option("--spike-N", f.spike_N, "N");
  pl->add_option("--lose-contact-at", f.lose_contact_at_s, "s: the surface moves 20 mm away");
  pl->add_option("--stop-at", f.stop_at_s, "s: the peer stops answering");
  pl->add_option("--drop-commands-at", f.drop_commands_at_s,
                 "s: every COMMAND is lost from here on (the peer's watchdog trips)");
  pl->add_option("--seq-jump-at", f.seq_jump_at_s,
                 "s: one extra copy of a STATE with its sequence number 1e6 ahead");
  pl->add_option("--tick-jump-at", f.tick_jump_at_s, "s: one STATE whose tick is 1e6 ahead");
  pl->add_option("--spoof-at", f.spoof_at_s,
                 "s: another local port sends the host one forged STATE of the session");
  pl->add_option("--seed", f.seed, "seed of the random faults (1)");
  pl->add_flag("-q,--quiet", p->o.quiet, "No messages on stderr");
  add_set_option(*pl, p->sets);
  pl->callback([&run, p] { run = [p] { return run_plant(*p); }; });

  auto a = std::make_shared<AnalyzeCli>();
  CLI::App* an = app.add_subcommand(
      "analyze", "Report on a trajectory CSV (vsfc run's log or vsfc simulate's output)");
  an->add_option("LOG", a->log, "Trajectory CSV")->required();
  an->add_option("--case", a->file, "Case file (default: the one named in the log, or embedded)");
  an->add_option("--plot", a->plot, "PREFIX-force.svg, PREFIX-h.svg, PREFIX-lyapunov.svg");
  add_set_option(*an, a->sets);
  an->callback([&run, a] { run = [a] { return run_analyze(*a); }; });
}

}  // namespace vsfc::cli

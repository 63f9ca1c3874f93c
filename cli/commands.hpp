#pragma once
// Subcommand registration. Each subcommand owns an options struct, adds itself to the app and
// stores a runner that returns the process exit status (vsfc::ExitCode).
#include <CLI/CLI.hpp>
#include <functional>
#include <string>
#include <vector>

namespace vsfc::cli {

using Runner = std::function<int()>;

/// `vsfc model`: kinematics and dynamics of a robot at one state.
void setup_model(CLI::App& app, Runner& run);
/// `vsfc case show` and `vsfc case keys`.
void setup_case(CLI::App& app, Runner& run);

/// `vsfc pose`: a start pose within the joint limits, optionally written into the case.
void setup_pose(CLI::App& app, Runner& run);

/// `vsfc simulate`: the closed loop.
void setup_simulate(CLI::App& app, Runner& run);

/// `vsfc verify`, `vsfc merge`, `vsfc check`.
void setup_verify(CLI::App& app, Runner& run);

/// `vsfc optimize`: robust gain tuning with NLopt.
void setup_optimize(CLI::App& app, Runner& run);

/// `vsfc run`, `vsfc plant`, `vsfc analyze`.
void setup_run(CLI::App& app, Runner& run);

/// Adds the common `--set section.key=value` option.
void add_set_option(CLI::App& sub, std::vector<std::string>& sets);

/// A numeric flag kept as text until it is checked against its range (vsfc/io/flags.hpp), so a
/// negative or malformed value is never mistaken for "not given".
struct FlagText {
  std::string text;
  bool given = false;
};
CLI::Option* add_flag_text(CLI::App& sub, const std::string& name, FlagText& f,
                           const std::string& help);
/// --jobs of verify, check and optimize: threads, 0 (all cores) to 1024; no case key has it.
int jobs_flag(const FlagText& f);

/// The command line as given (argv), for the command that finishes an interrupted run.
void set_invocation(int argc, char** argv);
/// That command line with `flag VALUE` set (replaced if present, else appended), shell-quoted.
std::string invocation_with(const std::string& flag, const std::string& value);

}  // namespace vsfc::cli

// vsfc: design, verification and deployment of a variable structure force controller.
#include <fmt/format.h>

#include <CLI/CLI.hpp>
#include <cstdio>

#include "commands.hpp"
#include "vsfc/io/errors.hpp"
#include "vsfc/io/flags.hpp"
#include "vsfc/version.hpp"

namespace vsfc::cli {
void add_set_option(CLI::App& sub, std::vector<std::string>& sets) {
  sub.add_option("--set", sets,
                 "Override a case value: section.key=value (TOML value; repeatable), "
                 "e.g. --set robot.gravity_m_s2=[0,0,-9.80665]");
}

CLI::Option* add_flag_text(CLI::App& sub, const std::string& name, FlagText& f,
                           const std::string& help) {
  return sub.add_option(name, f.text, help)->each([&f](const std::string&) { f.given = true; });
}

int jobs_flag(const FlagText& f) {
  if (!f.given) return 0;
  return static_cast<int>(vsfc::flag_integer(
      "--jobs", f.text, vsfc::schema::Num{.unit = "threads", .min = 0, .max = 1024, .help = ""}));
}
}  // namespace vsfc::cli

int main(int argc, char** argv) {
  CLI::App app{
      "vsfc: variable structure (sliding-mode) force control for robot manipulators.\n"
      "Exit status: 0 ok, 1 a check or verification failed, 2 bad usage or input,\n"
      "3 runtime failure (integrator, robot fault)."};
  app.set_version_flag("--version", std::string("vsfc ") + vsfc::kVersion);
  app.require_subcommand(1);
  vsfc::cli::Runner run;
  vsfc::cli::setup_model(app, run);
  vsfc::cli::setup_case(app, run);
  vsfc::cli::setup_simulate(app, run);
  vsfc::cli::setup_verify(app, run);
  vsfc::cli::setup_optimize(app, run);
  vsfc::cli::setup_run(app, run);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? vsfc::kExitOk : vsfc::kExitBadInput;
  }
  try {
    return run();
  } catch (const vsfc::InputError& e) {
    fmt::print(stderr, "vsfc: error: {}\n", e.what());
    return vsfc::kExitBadInput;
  } catch (const vsfc::RuntimeFailure& e) {
    fmt::print(stderr, "vsfc: runtime failure: {}\n", e.what());
    return vsfc::kExitRuntime;
  } catch (const std::exception& e) {
    fmt::print(stderr, "vsfc: runtime failure: {}\n", e.what());
    return vsfc::kExitRuntime;
  }
}

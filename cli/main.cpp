// vsfc: design, verification and deployment of a variable structure force controller.
#include <fmt/format.h>

#include <CLI/CLI.hpp>
#include <csignal>
#include <cstdio>
#include <string>

#include "commands.hpp"
#include "vsfc/io/flags.hpp"
#include "vsfc/util/errors.hpp"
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

namespace {
std::vector<std::string> g_argv;

std::string shell_quote(const std::string& s) {
  if (!s.empty() && s.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ"
                                        "0123456789_-+=/.,:%@") == std::string::npos)
    return s;
  std::string q = "'";
  for (char ch : s) q += ch == '\'' ? std::string("'\\''") : std::string(1, ch);
  return q + "'";
}
}  // namespace

void set_invocation(int argc, char** argv) {
  g_argv.assign(argv, argv + argc);
}

std::string invocation_with(const std::string& flag, const std::string& value) {
  std::vector<std::string> a = g_argv;
  bool replaced = false;
  for (size_t i = 1; i < a.size(); ++i) {
    if (a[i] == flag && i + 1 < a.size()) {
      a[i + 1] = value, replaced = true;
      break;
    }
    if (a[i].rfind(flag + "=", 0) == 0) {
      a[i] = flag + "=" + value, replaced = true;
      break;
    }
  }
  if (!replaced) a.push_back(flag), a.push_back(value);
  std::string cmd;
  for (const auto& s : a) cmd += (cmd.empty() ? "" : " ") + shell_quote(s);
  return cmd;
}
}  // namespace vsfc::cli

int main(int argc, char** argv) {
  CLI::App app{
      "vsfc: variable structure (sliding-mode) force control for robot manipulators.\n"
      "Exit status: 0 ok, 1 a check or verification failed, 2 bad usage or input,\n"
      "3 runtime failure (integrator, robot fault), 4 verify --certify: the certificate\n"
      "does not apply, 130 / 143 verify or optimize stopped by SIGINT / SIGTERM (what was\n"
      "done is kept; the message says where and how to go on)."};
  app.set_version_flag("--version", std::string("vsfc ") + vsfc::kVersion);
  app.require_subcommand(1);
  vsfc::cli::set_invocation(argc, argv);
  // A reader that goes away (a FIFO, a pipe) is a write error with a message and status 3, not
  // a silent death by SIGPIPE.
  std::signal(SIGPIPE, SIG_IGN);
  vsfc::cli::Runner run;
  vsfc::cli::setup_model(app, run);
  vsfc::cli::setup_case(app, run);
  vsfc::cli::setup_simulate(app, run);
  vsfc::cli::setup_pose(app, run);
  vsfc::cli::setup_verify(app, run);
  vsfc::cli::setup_optimize(app, run);
  vsfc::cli::setup_run(app, run);
  // No argument is empty: `-o ''` would silently mean "not given", `simulate ''` the default case.
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const bool empty_assign = a.rfind("--", 0) == 0 && a.back() == '=';
    if (a.empty() || empty_assign) {
      const std::string what = empty_assign                     ? a.substr(0, a.size() - 1)
                               : i > 1 && argv[i - 1][0] == '-' ? std::string(argv[i - 1])
                                                                : std::string("an argument");
      fmt::print(stderr, "vsfc: error: {} '': an empty value (give one, or leave it out)\n", what);
      return vsfc::kExitBadInput;
    }
  }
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

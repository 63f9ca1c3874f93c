// Runs one case's simulate() once for every line read on standard input and answers each with
// the run's wall time in seconds (one line, %.9f). scripts/mujoco/side_by_side.py drives it and
// the MuJoCo loop (loop --serve) turn by turn, so that each pair of runs sees the same state of
// the machine. Usage: serve_simulate CASE.toml
#include <chrono>
#include <cstdio>
#include <iostream>
#include <string>

#include "vsfc/io/case.hpp"
#include "vsfc/sim/simulator.hpp"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s CASE.toml\n", argv[0]);
    return 2;
  }
  try {
    const vsfc::Case c = vsfc::load_case(argv[1], {});
    std::string line;
    while (std::getline(std::cin, line)) {
      const auto t0 = std::chrono::steady_clock::now();
      const vsfc::SimulationResult r = vsfc::simulate(c);
      const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      if (r.rows.empty()) {
        std::fprintf(stderr, "%s: simulate() returned no rows\n", argv[1]);
        return 1;
      }
      std::printf("%.9f\n", s);
      std::fflush(stdout);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 1;
  }
  return 0;
}

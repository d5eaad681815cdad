// flexarm_bench: time the core's step without Python.
//
//   cmake -S . -B build-bench -DFLEXARM_PYTHON=OFF -DFLEXARM_BENCH=ON -DCMAKE_BUILD_TYPE=Release
//   cmake --build build-bench -j2 && build-bench/flexarm_bench --help
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "flexarm/errors.hpp"
#include "flexarm/simulator.hpp"

namespace {

void usage() {
  std::puts(
      "flexarm_bench [options]: ns per step and per node-step of the flexarm core\n"
      "\n"
      "  option               default        meaning\n"
      "  --case NAME          nominal        nominal (eq. 80-85) or comparison (Tables 1-2)\n"
      "  --integrator NAME    both           trapezoidal, explicit or both\n"
      "  --dx LIST            0.06,0.03,0.015,0.006   grid spacings (m), comma separated\n"
      "  --duration S         1.0            simulated seconds per repeat\n"
      "  --repeats N          5              repeats (median and spread reported)\n"
      "  --json               off            print JSON lines instead of a table\n"
      "  --help                              this text\n"
      "\n"
      "The explicit scheme runs at 0.9 x its stability limit; the trapezoidal rule at dt = 5e-4 s.");
}

std::vector<double> parse_list(const char* s) {
  std::vector<double> out;
  std::string str(s);
  size_t pos = 0;
  while (pos <= str.size()) {
    size_t next = str.find(',', pos);
    if (next == std::string::npos) next = str.size();
    out.push_back(std::atof(str.substr(pos, next - pos).c_str()));
    pos = next + 1;
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  std::string which = "nominal", integrators = "both";
  std::vector<double> dxs = {0.06, 0.03, 0.015, 0.006};
  double duration = 1.0;
  int repeats = 5;
  bool json = false;
  for (int i = 1; i < argc; ++i) {
    auto arg = [&](const char* name) { return std::strcmp(argv[i], name) == 0 && i + 1 < argc; };
    if (std::strcmp(argv[i], "--help") == 0) { usage(); return 0; }
    else if (arg("--case")) which = argv[++i];
    else if (arg("--integrator")) integrators = argv[++i];
    else if (arg("--dx")) dxs = parse_list(argv[++i]);
    else if (arg("--duration")) duration = std::atof(argv[++i]);
    else if (arg("--repeats")) repeats = std::max(1, std::atoi(argv[++i]));
    else if (std::strcmp(argv[i], "--json") == 0) json = true;
    else { std::fprintf(stderr, "unknown option %s (see --help)\n", argv[i]); return 2; }
  }
  std::vector<std::string> ints;
  if (integrators == "both") ints = {"trapezoidal", "explicit"}; else ints = {integrators};
  if (!json) std::printf("%-11s %-12s %7s %6s %10s %12s %12s %14s\n", "case", "integrator", "dx", "nodes", "dt",
                         "ns/step", "spread", "ns/node-step");
  try {
    for (const std::string& integ : ints) {
      for (double dx : dxs) {
        flexarm::Config cfg = which == "comparison" ? flexarm::Config::comparison() : flexarm::Config::paper();
        cfg.grid.dx = dx;
        cfg.time.integrator = integ;
        if (integ == "explicit") {
          flexarm::Simulator probe(cfg, false);
          cfg.time.dt = 0.9 * probe.stability_limit();
        }
        cfg.time.record_every = cfg.time.dt;
        const int nodes = cfg.N1() + cfg.N2();
        std::vector<double> ns;
        for (int r = 0; r < repeats; ++r) {
          flexarm::Simulator sim(cfg, false);
          const long n = sim.steps_for(duration);
          sim.step(1);  // set-up (sparsity probe, first Jacobian) outside the timing
          const auto t0 = std::chrono::steady_clock::now();
          sim.step(n);
          const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
          ns.push_back(1e9 * s / n);
        }
        std::sort(ns.begin(), ns.end());
        const double med = ns[ns.size() / 2], spread = ns.back() - ns.front();
        if (json)
          std::printf("{\"case\": \"%s\", \"integrator\": \"%s\", \"dx\": %g, \"nodes\": %d, \"dt\": %g, "
                      "\"ns_per_step\": %.1f, \"spread\": %.1f, \"ns_per_node_step\": %.2f}\n",
                      which.c_str(), integ.c_str(), dx, nodes, cfg.time.dt, med, spread, med / nodes);
        else
          std::printf("%-11s %-12s %7g %6d %10.3g %12.1f %12.1f %14.2f\n", which.c_str(), integ.c_str(), dx, nodes,
                      cfg.time.dt, med, spread, med / nodes);
      }
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "flexarm_bench: %s\n", e.what());
    return 1;
  }
  return 0;
}

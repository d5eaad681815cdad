// flexarm_bench: time the core's step without Python.
//
//   cmake -S . -B build-bench -DFLEXARM_PYTHON=OFF -DFLEXARM_BENCH=ON -DCMAKE_BUILD_TYPE=Release
//   cmake --build build-bench -j2 && build-bench/flexarm_bench --help
#include <algorithm>
#include <chrono>
#include <cmath>
#include <optional>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "flexarm/core/errors.hpp"
#include "flexarm/plants/registry.hpp"
#include "flexarm/plants/two_link/config.hpp"
#include "flexarm/simulator.hpp"
#include "kernel.hpp"

// Count heap allocations (malloc and calloc, which Eigen and operator new end up in) so that the
// benchmark can show that a step allocates nothing.
extern "C" void* __libc_malloc(size_t);
extern "C" void* __libc_calloc(size_t, size_t);
static volatile long g_allocations = 0;
extern "C" void* malloc(size_t n) {
  ++g_allocations;
  return __libc_malloc(n);
}
extern "C" void* calloc(size_t n, size_t m) {
  ++g_allocations;
  return __libc_calloc(n, m);
}

namespace {

void usage() {
  std::puts(
      "flexarm_bench [options]: ns per step and per node-step of the flexarm core\n"
      "\n"
      "  option               default        meaning\n"
      "  --case NAME          nominal        nominal (eq. 80-85), comparison (Tables 1-2), or single_link\n"
      "                                      (the single flexible link's defaults, docs/plants.md)\n"
      "  --integrator NAME    both           trapezoidal, explicit, adaptive, radau, dop853, both (the two\n"
      "                                      fixed-step schemes) or all\n"
      "  --solver NAME        all            trapezoidal's linear solver: bordered, sparselu, dense or all\n"
      "  --dx LIST            0.06,0.03,0.015,0.006   grid spacings (m), comma separated\n"
      "  --duration S         1.0            simulated seconds per repeat\n"
      "  --repeats N          5              repeats (median and spread reported)\n"
      "  --rtol X             (defaults)     adaptive, radau, dop853: time.rtol = X, time.atol = X / 100\n"
      "  --json               off            print JSON lines instead of a table\n"
      "  --kernels            off            time the kernels instead: one right-hand side, one Newton\n"
      "                                      solve with each solver (ns per call, median of repeats)\n"
      "  --reference-kernel   off            the explicit path against the reference kernel (kernel.hpp):\n"
      "                                      the nominal run of --duration (default here 15 s) at dt =\n"
      "                                      4e-4 s (or 0.9 x the limit of a finer grid), records every\n"
      "                                      10 steps, at each --dx (default 0.06);\n"
      "                                      prints wall times, their ratio and the records' difference\n"
      "  --help                              this text\n"
      "\n"
      "The explicit scheme runs at 0.9 x its stability limit; the trapezoidal rule at dt = 5e-4 s; the\n"
      "error-controlled integrators at their default tolerances, a 'step' being one interval of\n"
      "dt = 5e-4 s.\n"
      "Columns: ns per step (median over repeats), spread (max - min), ns per node-step, heap\n"
      "allocations per step during the timed steps, Newton iterations per step.");
}

// The configuration of a --case: the two-link arm's nominal or comparison case, or the single link's defaults.
flexarm::Config make_case(const std::string& which) {
  if (which == "comparison") return flexarm::plant_case("two_link", "comparison");
  if (which == "single_link") return flexarm::Config::of("single_link");
  return flexarm::Config::paper();
}

// Beam nodes of a simulator's plant (its grids' cells).
int nodes_of(const flexarm::Simulator& sim) {
  int nodes = 0;
  for (const auto& grid : sim.plant().grids()) nodes += static_cast<int>(grid.second.size()) - 1;
  return nodes;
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

// ns per call of f, median over repeats of batches of calls lasting about 20 ms each
template <class F>
double ns_per_call(F&& f, int repeats) {
  long calls = 1;
  for (;;) {  // calibrate the batch
    const auto t0 = std::chrono::steady_clock::now();
    for (long c = 0; c < calls; ++c) f();
    if (std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() > 0.02) break;
    calls *= 2;
  }
  std::vector<double> ns;
  for (int r = 0; r < repeats; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    for (long c = 0; c < calls; ++c) f();
    ns.push_back(1e9 * std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / calls);
  }
  std::sort(ns.begin(), ns.end());
  return ns[ns.size() / 2];
}

int time_kernels(const std::string& which, const std::vector<double>& dxs, int repeats, bool json) {
  if (!json)
    std::printf("%-11s %7s %6s %6s %12s %14s %14s %14s\n", "case", "dx", "nodes", "state", "rhs ns", "bordered ns",
                "sparselu ns", "dense ns");
  for (double dx : dxs) {
    flexarm::Config cfg = make_case(which);
    cfg.grid.dx = dx;
    cfg.time.integrator = "trapezoidal";
    cfg.time.record_every = cfg.time.duration = cfg.time.dt;  // nothing is recorded
    flexarm::Simulator sim(cfg, false);
    sim.step(100);  // a state off the initial one
    flexarm::System& sys = sim.system();
    const Eigen::VectorXd y = sim.state();
    const int n = static_cast<int>(y.size());
    Eigen::VectorXd f(n), x(n), b = Eigen::VectorXd::LinSpaced(n, -1.0, 1.0);
    const double t = sim.time();
    const double rhs = ns_per_call([&] { sys.rhs(t, y.data(), f.data()); }, repeats);
    double solve[3];
    const flexarm::NewtonSolver kinds[3] = {flexarm::NewtonSolver::Bordered, flexarm::NewtonSolver::SparseLU,
                                            flexarm::NewtonSolver::Dense};
    for (int k = 0; k < 3; ++k) {
      flexarm::TrapezoidalIntegrator integ(sys, cfg.time.newton_tol, kinds[k]);
      Eigen::VectorXd yy = y;
      integ.step(sys, yy, cfg.time.dt, t, 0);  // factorises A at y
      solve[k] = ns_per_call([&] { integ.solve(b, x); }, repeats);
    }
    const int nodes = nodes_of(sim);
    if (json)
      std::printf("{\"case\": \"%s\", \"dx\": %g, \"nodes\": %d, \"state\": %d, \"rhs_ns\": %.1f, "
                  "\"bordered_ns\": %.1f, \"sparselu_ns\": %.1f, \"dense_ns\": %.1f}\n",
                  which.c_str(), dx, nodes, n, rhs, solve[0], solve[1], solve[2]);
    else
      std::printf("%-11s %7g %6d %6d %12.1f %14.1f %14.1f %14.1f\n", which.c_str(), dx, nodes, n, rhs, solve[0],
                  solve[1], solve[2]);
  }
  return 0;
}

// The core's explicit run (Simulator::run_into, every record field every 10 steps; the kernel's own
// records, time.record = theta, tip; and without records) against the reference kernel (t, theta, tips
// every 10 steps), on the nominal case.
int time_reference_kernel(const std::vector<double>& dxs, double duration, int repeats, bool json) {
  if (!json)
    std::printf("%7s %6s %10s %8s %12s %12s %12s %12s %10s %10s %10s %12s %12s\n", "dx", "nodes", "dt", "steps",
                "core ms", "core-own ms", "core-norec ms", "kernel ms", "ratio", "ratio-own", "ns/step", "kernel ns",
                "max diff");
  for (double dx : dxs) {
    flexarm::Config cfg = flexarm::Config::paper();
    cfg.grid.dx = dx;
    cfg.time.integrator = "explicit";
    {
      flexarm::Config probe_cfg = cfg;
      probe_cfg.time.dt = 1e-6;
      flexarm::Simulator probe(probe_cfg, false);
      const double limit = probe.stability_limit();
      cfg.time.dt = 4e-4 <= limit ? 4e-4 : 0.9 * limit;  // finer grids: 0.9 x their limit
    }
    cfg.time.record_every = 10 * cfg.time.dt;
    cfg.time.duration = duration;
    flexarm::Config bare = cfg;
    bare.time.record_every = bare.time.duration = cfg.time.dt * std::ceil(duration / cfg.time.dt - 1e-9);
    flexarm::Config own = cfg;  // the kernel's records: t, theta and the tips
    own.time.record = {"theta", "tip"};
    const long stride = 10;
    std::vector<double> core_ms, own_ms, bare_ms, kernel_ms;
    double diff = 0.0;
    long steps = 0;
    for (int r = 0; r < repeats; ++r) {  // interleaved, so that a change of the machine's state hits all three
      flexarm::Simulator sim(cfg, true);
      flexarm::Recording rec;
      auto t0 = std::chrono::steady_clock::now();
      sim.run_into(std::nullopt, rec);
      core_ms.push_back(1e3 * std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
      steps = sim.steps();
      flexarm::Simulator kept(own, true);
      flexarm::Recording own_rec;
      t0 = std::chrono::steady_clock::now();
      kept.run_into(std::nullopt, own_rec);
      own_ms.push_back(1e3 * std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
      flexarm::Simulator plain(bare, true);
      t0 = std::chrono::steady_clock::now();
      plain.step(steps);
      bare_ms.push_back(1e3 * std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
      t0 = std::chrono::steady_clock::now();
      const flexarm_bench::KernelRecords k = flexarm_bench::run_reference_kernel(cfg, steps, stride);
      kernel_ms.push_back(1e3 * std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
      // the records agree: theta (rad) and the tips (m), row by row
      const auto& th = rec.field("theta")->data;
      const auto& tip = rec.field("tip")->data;
      if (static_cast<long>(k.t.size()) != rec.rows) {
        std::fprintf(stderr, "flexarm_bench: the kernel made %zu records, the core %ld\n", k.t.size(), rec.rows);
        return 1;
      }
      const auto& th_own = own_rec.field("theta")->data;
      const auto& tip_own = own_rec.field("tip")->data;
      if (own_rec.rows != rec.rows || own_rec.fields.size() != 3) {
        std::fprintf(stderr, "flexarm_bench: the run with the kernel's records made %ld records of %zu fields\n",
                     own_rec.rows, own_rec.fields.size());
        return 1;
      }
      for (long i = 0; i < rec.rows; ++i)
        diff = std::max({diff, std::abs(th[2 * i] - k.theta1[i]), std::abs(th[2 * i + 1] - k.theta2[i]),
                         std::abs(tip[2 * i] - k.u1E[i]), std::abs(tip[2 * i + 1] - k.u2E[i]),
                         std::abs(th_own[2 * i] - k.theta1[i]), std::abs(th_own[2 * i + 1] - k.theta2[i]),
                         std::abs(tip_own[2 * i] - k.u1E[i]), std::abs(tip_own[2 * i + 1] - k.u2E[i])});
    }
    auto median = [](std::vector<double> v) {
      std::sort(v.begin(), v.end());
      return v[v.size() / 2];
    };
    const double c = median(core_ms), o = median(own_ms), b = median(bare_ms), kk = median(kernel_ms);
    const int nodes = flexarm::two_link::cells1(cfg) + flexarm::two_link::cells2(cfg);
    if (json)
      std::printf("{\"dx\": %g, \"nodes\": %d, \"dt\": %g, \"steps\": %ld, \"core_ms\": %.3f, \"core_own_records_ms\": %.3f, "
                  "\"core_norecord_ms\": %.3f, \"kernel_ms\": %.3f, \"ratio\": %.3f, \"ratio_own_records\": %.3f, "
                  "\"ns_per_step\": %.1f, \"kernel_ns_per_step\": %.1f, \"max_diff\": %.3g}\n",
                  dx, nodes, cfg.time.dt, steps, c, o, b, kk, c / kk, o / kk, 1e6 * c / steps, 1e6 * kk / steps, diff);
    else
      std::printf("%7g %6d %10.3g %8ld %12.3f %12.3f %12.3f %12.3f %10.2f %10.2f %10.1f %12.1f %12.3g\n", dx, nodes, cfg.time.dt,
                  steps, c, o, b, kk, c / kk, o / kk, 1e6 * c / steps, 1e6 * kk / steps, diff);
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  double rtol = 0.0;
  std::string which = "nominal", integrators = "both", solvers = "all";
  std::vector<double> dxs = {0.06, 0.03, 0.015, 0.006};
  double duration = 1.0;  // or 15 s with --reference-kernel
  int repeats = 5;
  bool json = false, kernels = false, reference = false, dx_given = false, duration_given = false;
  for (int i = 1; i < argc; ++i) {
    auto arg = [&](const char* name) { return std::strcmp(argv[i], name) == 0 && i + 1 < argc; };
    if (std::strcmp(argv[i], "--help") == 0) { usage(); return 0; }
    else if (arg("--case")) which = argv[++i];
    else if (arg("--integrator")) integrators = argv[++i];
    else if (arg("--solver")) solvers = argv[++i];
    else if (arg("--dx")) dxs = parse_list(argv[++i]), dx_given = true;
    else if (arg("--duration")) duration = std::atof(argv[++i]), duration_given = true;
    else if (arg("--repeats")) repeats = std::max(1, std::atoi(argv[++i]));
    else if (arg("--rtol")) rtol = std::atof(argv[++i]);
    else if (std::strcmp(argv[i], "--json") == 0) json = true;
    else if (std::strcmp(argv[i], "--kernels") == 0) kernels = true;
    else if (std::strcmp(argv[i], "--reference-kernel") == 0) reference = true;
    else { std::fprintf(stderr, "unknown option %s (see --help)\n", argv[i]); return 2; }
  }
  auto one_of = [](const char* option, const std::string& value, std::initializer_list<const char*> allowed) {
    std::string list;
    for (const char* a : allowed) {
      if (value == a) return true;
      list += list.empty() ? std::string(a) : std::string(", ") + a;
    }
    std::fprintf(stderr, "flexarm_bench: %s %s is not valid: expected one of %s\n", option, value.c_str(), list.c_str());
    return false;
  };
  if (!one_of("--case", which, {"nominal", "comparison", "single_link"}) ||
      !one_of("--integrator", integrators, {"trapezoidal", "explicit", "adaptive", "radau", "dop853", "both", "all"}) ||
      !one_of("--solver", solvers, {"bordered", "sparselu", "dense", "all"}))
    return 2;
  for (double dx : dxs)
    if (!(dx > 0.0)) {
      std::fprintf(stderr, "flexarm_bench: --dx %g is not valid: expected grid spacings > 0 m\n", dx);
      return 2;
    }
  if (!(duration > 0.0)) {
    std::fprintf(stderr, "flexarm_bench: --duration %g is not valid: expected seconds > 0\n", duration);
    return 2;
  }
  if (kernels) return time_kernels(which, dxs, repeats, json);
  if (reference && which != "nominal") {
    std::fprintf(stderr, "flexarm_bench: --reference-kernel is the nominal case's (the kernel is the two-link arm's)\n");
    return 2;
  }
  if (reference) {
    try {
      return time_reference_kernel(dx_given ? dxs : std::vector<double>{0.06}, duration_given ? duration : 15.0,
                                   repeats, json);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "flexarm_bench: %s\n", e.what());
      return 1;
    }
  }
  std::vector<std::pair<std::string, std::string>> runs;  // (integrator, solver)
  for (const std::string integ : {"trapezoidal", "explicit", "adaptive", "radau", "dop853"}) {
    const bool fixed = integ == "trapezoidal" || integ == "explicit";
    const bool wanted = integrators == integ || integrators == "all" || (integrators == "both" && fixed);
    if (!wanted) continue;
    if (integ == "explicit") { runs.emplace_back(integ, "-"); continue; }
    if (!fixed) { runs.emplace_back(integ, "bordered"); continue; }
    for (const std::string sol : {"bordered", "sparselu", "dense"})
      if (solvers == "all" || solvers == sol) runs.emplace_back(integ, sol);
  }
  if (!json)
    std::printf("%-11s %-12s %-9s %7s %6s %10s %11s %9s %13s %8s %8s\n", "case", "integrator", "solver", "dx",
                "nodes", "dt", "ns/step", "spread", "ns/node-step", "allocs", "newton");
  try {
    for (const auto& [integ, sol] : runs) {
      for (double dx : dxs) {
        flexarm::Config cfg = make_case(which);
        cfg.grid.dx = dx;
        cfg.time.integrator = integ;
        if (rtol > 0) {
          cfg.time.rtol = rtol;
          cfg.time.atol = rtol / 100;
        }
        if (integ == "explicit") {
          flexarm::Simulator probe(cfg, false);
          cfg.time.dt = 0.9 * probe.stability_limit();
        }
        cfg.time.record_every = cfg.time.duration = cfg.time.dt;  // nothing is recorded: step() only
        const auto solver = sol == "sparselu" ? flexarm::NewtonSolver::SparseLU
                            : sol == "dense"  ? flexarm::NewtonSolver::Dense
                                              : flexarm::NewtonSolver::Bordered;
        const int nodes = nodes_of(flexarm::Simulator(cfg, false, solver));
        std::vector<double> ns;
        double allocs = 0, newton = 0;
        for (int r = 0; r < repeats; ++r) {
          flexarm::Simulator sim(cfg, false, solver);
          const long n = sim.steps_for(duration);
          sim.step(1);  // set-up (sparsity probe, first Jacobian) outside the timing
          const long it0 = sim.newton_stats().iterations, a0 = g_allocations;
          const auto t0 = std::chrono::steady_clock::now();
          sim.step(n);
          const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
          allocs = double(g_allocations - a0) / n;
          newton = double(sim.newton_stats().iterations - it0) / n;
          ns.push_back(1e9 * s / n);
        }
        std::sort(ns.begin(), ns.end());
        const double med = ns[ns.size() / 2], spread = ns.back() - ns.front();
        if (json)
          std::printf("{\"case\": \"%s\", \"integrator\": \"%s\", \"solver\": \"%s\", \"dx\": %g, \"nodes\": %d, "
                      "\"dt\": %g, \"ns_per_step\": %.1f, \"spread\": %.1f, \"ns_per_node_step\": %.2f, "
                      "\"allocations_per_step\": %.4f, \"newton_per_step\": %.3f}\n",
                      which.c_str(), integ.c_str(), sol.c_str(), dx, nodes, cfg.time.dt, med, spread, med / nodes,
                      allocs, newton);
        else
          std::printf("%-11s %-12s %-9s %7g %6d %10.3g %11.1f %9.1f %13.2f %8.3f %8.2f\n", which.c_str(), integ.c_str(),
                      sol.c_str(), dx, nodes, cfg.time.dt, med, spread, med / nodes, allocs, newton);
      }
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "flexarm_bench: %s\n", e.what());
    return 1;
  }
  return 0;
}

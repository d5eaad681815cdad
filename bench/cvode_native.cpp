// SUNDIALS CVODE (BDF, sparse KLU) linked natively against the core's right-hand side: the peer of
// bench/work_precision.py with no Python in its loop. Built only with -DFLEXARM_SUNDIALS=ON where
// SUNDIALS (with KLU) is installed (Debian: libsundials-dev); never part of the package or the tests.
//
//   flexarm_cvode --rtol 1e-3,1e-4 [--atol-ratio 0.01] [--duration 3] [--dx 0.06] [--every 0.01]
//                 [--outputs 0,1,11,24] [--repeats 3]
//
// One JSON line per tolerance: the best wall time of --repeats, CVODE's counters, the right-hand sides
// the Jacobians took (coloured differences, the core's own), and the --outputs components of the state
// at every record time (what work_precision.py compares with its reference).
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <sstream>
#include <string>
#include <vector>

#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sunlinsol/sunlinsol_klu.h>
#include <sunmatrix/sunmatrix_sparse.h>

#include "flexarm/integrators/jacobian.hpp"
#include "flexarm/simulator.hpp"

namespace {

std::vector<double> parse_list(const char* s) {
  std::vector<double> out;
  std::stringstream in(s);
  std::string item;
  while (std::getline(in, item, ',')) out.push_back(std::atof(item.c_str()));
  return out;
}

struct Problem {
  flexarm::System* sys = nullptr;
  flexarm::JacobianPattern pattern;
  Eigen::SparseMatrix<double> J;
  Eigen::VectorXd y, fy, ypert, fpert;
  long rhs_calls = 0, jac_rhs = 0;
};

int rhs(sunrealtype t, N_Vector y, N_Vector ydot, void* data) {
  auto* p = static_cast<Problem*>(data);
  ++p->rhs_calls;
  p->sys->rhs(t, N_VGetArrayPointer(y), N_VGetArrayPointer(ydot));
  return 0;
}

int jac(sunrealtype t, N_Vector y, N_Vector fy, SUNMatrix Jm, void* data, N_Vector, N_Vector, N_Vector) {
  auto* p = static_cast<Problem*>(data);
  const Eigen::Index n = p->y.size();
  p->y = Eigen::Map<const Eigen::VectorXd>(N_VGetArrayPointer(y), n);
  p->fy = Eigen::Map<const Eigen::VectorXd>(N_VGetArrayPointer(fy), n);
  flexarm::colored_jacobian(*p->sys, p->pattern, t, p->y, p->fy, p->J, p->ypert, p->fpert);
  p->jac_rhs += static_cast<long>(p->pattern.colors.size());
  sunindextype* colptr = SUNSparseMatrix_IndexPointers(Jm);
  sunindextype* rowval = SUNSparseMatrix_IndexValues(Jm);
  sunrealtype* val = SUNSparseMatrix_Data(Jm);
  for (Eigen::Index c = 0; c <= n; ++c) colptr[c] = p->J.outerIndexPtr()[c];
  for (Eigen::Index k = 0; k < p->J.nonZeros(); ++k) {
    rowval[k] = p->J.innerIndexPtr()[k];
    val[k] = p->J.valuePtr()[k];
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<double> rtols = {1e-3}, outputs_idx;
  double ratio = 0.01, duration = 3.0, dx = 0.06, every = 0.01;
  int repeats = 3;
  for (int i = 1; i < argc; ++i) {
    auto arg = [&](const char* name) { return std::strcmp(argv[i], name) == 0 && i + 1 < argc; };
    if (arg("--rtol")) rtols = parse_list(argv[++i]);
    else if (arg("--atol-ratio")) ratio = std::atof(argv[++i]);
    else if (arg("--duration")) duration = std::atof(argv[++i]);
    else if (arg("--dx")) dx = std::atof(argv[++i]);
    else if (arg("--every")) every = std::atof(argv[++i]);
    else if (arg("--outputs")) outputs_idx = parse_list(argv[++i]);
    else if (arg("--repeats")) repeats = std::max(1, std::atoi(argv[++i]));
    else {
      std::fprintf(stderr, "flexarm_cvode: unknown or incomplete option %s (see the file's header)\n", argv[i]);
      return 2;
    }
  }
  flexarm::Config cfg;  // the paper's nominal case
  cfg.grid.dx = dx;
  cfg.time.duration = duration;
  flexarm::Simulator sim(cfg);
  Problem p;
  p.sys = &sim.system();
  const Eigen::VectorXd y0 = sim.state();
  const sunindextype n = y0.size();
  p.sys->set_checks(false);  // the sparsity probe visits arbitrary states
  p.pattern = flexarm::JacobianPattern::probe(*p.sys);
  p.sys->set_checks(true);
  p.J = p.pattern.identity_matrix();
  p.y.setZero(n);
  p.fy.setZero(n);
  p.ypert.setZero(n);
  p.fpert.setZero(n);
  const long records = static_cast<long>(duration / every + 0.5);
  SUNContext ctx;
  if (SUNContext_Create(nullptr, &ctx) != 0) return 1;
  for (double rtol : rtols) {
    double best = 1e300;
    long nst = 0, nfe = 0, nje = 0, nsetups = 0, netf = 0, nni = 0, jac_rhs = 0;
    std::vector<double> out;
    int status = 0;
    for (int r = 0; r < repeats; ++r) {
      N_Vector y = N_VNew_Serial(n, ctx);
      std::copy(y0.data(), y0.data() + n, N_VGetArrayPointer(y));
      void* mem = CVodeCreate(CV_BDF, ctx);
      CVodeInit(mem, rhs, 0.0, y);
      CVodeSStolerances(mem, rtol, rtol * ratio);
      CVodeSetUserData(mem, &p);
      SUNMatrix A = SUNSparseMatrix(n, n, p.J.nonZeros(), CSC_MAT, ctx);
      SUNLinearSolver LS = SUNLinSol_KLU(y, A, ctx);
      CVodeSetLinearSolver(mem, LS, A);
      CVodeSetJacFn(mem, jac);
      CVodeSetMaxNumSteps(mem, 100000000L);
      p.rhs_calls = p.jac_rhs = 0;
      std::vector<double> rec;
      const double* yv = N_VGetArrayPointer(y);
      for (double idx : outputs_idx) rec.push_back(yv[static_cast<int>(idx)]);
      const auto t0 = std::chrono::steady_clock::now();
      sunrealtype t = 0.0;
      status = 0;
      for (long k = 1; k <= records && status >= 0; ++k) {
        status = CVode(mem, k * every, y, &t, CV_NORMAL);
        for (double idx : outputs_idx) rec.push_back(yv[static_cast<int>(idx)]);
      }
      const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      if (wall < best) best = wall;
      CVodeGetNumSteps(mem, &nst);
      CVodeGetNumRhsEvals(mem, &nfe);
      CVodeGetNumJacEvals(mem, &nje);
      CVodeGetNumLinSolvSetups(mem, &nsetups);
      CVodeGetNumErrTestFails(mem, &netf);
      CVodeGetNumNonlinSolvIters(mem, &nni);
      jac_rhs = p.jac_rhs;
      out = rec;
      SUNLinSolFree(LS);
      SUNMatDestroy(A);
      N_VDestroy(y);
      CVodeFree(&mem);
    }
    std::printf("{\"rtol\": %.3g, \"atol\": %.3g, \"status\": %d, \"wall_time\": %.6g, \"steps\": %ld, "
                "\"rejected\": %ld, \"rhs\": %ld, \"jacobian_rhs\": %ld, \"jacobians\": %ld, \"factorizations\": %ld, "
                "\"newton\": %ld, \"outputs\": [",
                rtol, rtol * ratio, status, best, nst, netf, nfe, jac_rhs, nje, nsetups, nni);
    for (size_t k = 0; k < out.size(); ++k) std::printf(k ? ", %.17g" : "%.17g", out[k]);
    std::printf("]}\n");
  }
  SUNContext_Free(&ctx);
  return 0;
}

// Dormand & Prince's explicit Runge-Kutta pair of order 8(5,3) with error control and dense output of
// order 7 (docs/model.md §6), after Hairer, Norsett & Wanner, Solving ODEs I, §II.10 (DOP853). The NumPy
// twin is Dop853Integrator in python/flexarm/plants/two_link/dop853.py; tests/test_dop853.py checks the
// tableau's order conditions.
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "flexarm/control/controller.hpp"
#include "flexarm/integrators/integrator.hpp"

namespace flexarm {

namespace {
constexpr int kStages = Dop853Integrator::kStages, kMain = Dop853Integrator::kMain;
// The method's coefficients (Hairer's DOP853): the nodes c, the stages' a_ij (row 12 is the weights b of
// the eighth-order solution, stage 12 the new state's F), the error weights of the fifth- and third-order
// estimates (b - b5, b - b3), and the interpolant's four highest coefficients.
constexpr double kC[kStages] = {
    0, 0.05260015195876773, 0.0789002279381516, 0.1183503419072274, 0.2816496580927726, 0.3333333333333333, 0.25,
    0.3076923076923077, 0.6512820512820513, 0.6, 0.8571428571428571, 1.0, 1.0, 0.1, 0.2, 0.7777777777777778};
constexpr double kA[kStages][kStages] = {
    {},  // stage 0: F(t, y)
    {0.05260015195876773},
    {0.0197250569845379, 0.0591751709536137},
    {0.02958758547680685, 0, 0.08876275643042054},
    {0.2413651341592667, 0, -0.8845494793282861, 0.924834003261792},
    {0.037037037037037035, 0, 0, 0.17082860872947386, 0.12546768756682242},
    {0.037109375, 0, 0, 0.17025221101954405, 0.06021653898045596, -0.017578125},
    {0.03709200011850479, 0, 0, 0.17038392571223998, 0.10726203044637328, -0.015319437748624402,
     0.008273789163814023},
    {0.6241109587160757, 0, 0, -3.3608926294469414, -0.868219346841726, 27.59209969944671, 20.154067550477894,
     -43.48988418106996},
    {0.47766253643826434, 0, 0, -2.4881146199716677, -0.590290826836843, 21.230051448181193, 15.279233632882423,
     -33.28821096898486, -0.020331201708508627},
    {-0.9371424300859873, 0, 0, 5.186372428844064, 1.0914373489967295, -8.149787010746927, -18.52006565999696,
     22.739487099350505, 2.4936055526796523, -3.0467644718982196},
    {2.273310147516538, 0, 0, -10.53449546673725, -2.0008720582248625, -17.9589318631188, 27.94888452941996,
     -2.8589982771350235, -8.87285693353063, 12.360567175794303, 0.6433927460157636},
    {0.054293734116568765, 0, 0, 0, 0, 4.450312892752409, 1.8915178993145003, -5.801203960010585,
     0.3111643669578199, -0.1521609496625161, 0.20136540080403034, 0.04471061572777259},
    {0.056167502283047954, 0, 0, 0, 0, 0, 0.25350021021662483, -0.2462390374708025, -0.12419142326381637,
     0.15329179827876568, 0.00820105229563469, 0.007567897660545699, -0.008298},
    {0.03183464816350214, 0, 0, 0, 0, 0.028300909672366776, 0.053541988307438566, -0.05492374857139099, 0, 0,
     -0.00010834732869724932, 0.0003825710908356584, -0.00034046500868740456, 0.1413124436746325},
    {-0.42889630158379194, 0, 0, 0, 0, -4.697621415361164, 7.683421196062599, 4.06898981839711, 0.3567271874552811,
     0, 0, 0, -0.0013990241651590145, 2.9475147891527724, -9.15095847217987},
};
constexpr double kE3[kMain] = {
    -0.18980075407240762, 0, 0, 0, 0, 4.450312892752409, 1.8915178993145003, -5.801203960010585,
    -0.4226823213237919, -0.1521609496625161, 0.20136540080403034, 0.02265179219836082};
constexpr double kE5[kMain] = {
    0.01312004499419488, 0, 0, 0, 0, -1.2251564463762044, -0.4957589496572502, 1.6643771824549864,
    -0.35032884874997366, 0.3341791187130175, 0.08192320648511571, -0.022355307863886294};
constexpr double kD[4][kStages] = {
    {-8.428938276109013, 0, 0, 0, 0, 0.5667149535193777, -3.0689499459498917, 2.38466765651207, 2.117034582445028,
     -0.871391583777973, 2.2404374302607883, 0.6315787787694688, -0.08899033645133331, 18.148505520854727,
     -9.194632392478356, -4.436036387594894},
    {10.427508642579134, 0, 0, 0, 0, 242.28349177525817, 165.20045171727028, -374.5467547226902,
     -22.113666853125306, 7.733432668472264, -30.674084731089398, -9.332130526430229, 15.697238121770845,
     -31.139403219565178, -9.35292435884448, 35.81684148639408},
    {19.985053242002433, 0, 0, 0, 0, -387.0373087493518, -189.17813819516758, 527.8081592054236, -11.57390253995963,
     6.8812326946963, -1.0006050966910838, 0.7777137798053443, -2.778205752353508, -60.19669523126412,
     84.32040550667716, 11.99229113618279},
    {-25.69393346270375, 0, 0, 0, 0, -154.18974869023643, -231.5293791760455, 357.6391179106141, 93.40532418362432,
     -37.45832313645163, 104.0996495089623, 29.8402934266605, -43.53345659001114, 96.32455395918828,
     -39.17726167561544, -149.72683625798564},
};
constexpr double kSafety = 0.9, kShrink = 3.0, kGrow = 1.0 / 6.0;  // h/3 <= h_new <= 6 h
// Lund's stabilisation, h_new = h (0.9 / err^(1/8 - beta/5)) err_prev^beta (DOP853's beta is 0): the steps
// of the arm are held by the method's stability on its beam modes at every rtol above 1e-4, where beta = 0
// rejects a quarter of the steps it tries and beta = 0.08 almost none (RESULTS.md, "dop853")
constexpr double kBeta = Dop853Integrator::kBeta, kExpo = 0.125 - 0.2 * kBeta;
}  // namespace

Dop853Integrator::Dop853Integrator(System& sys, const AdaptiveSettings& settings) : ErrorControlledIntegrator(settings) {
  const int n = sys.size();
  tolerances(n);
  for (int i = 0; i < kStages; ++i)
    for (int j = 0; j < i; ++j)
      if (kA[i][j] != 0.0) {
        rows_[i].j[rows_[i].m] = j;
        rows_[i].a[rows_[i].m++] = kA[i][j];
      }
  k_.setZero(n, kStages);
  cont_.setZero(n, 8);
  for (auto* v : {&ynew_, &ytmp_, &e5_, &e3_, &y0_, &dtmp_}) v->setZero(n);
  stats_.rhs = 0;
}

void Dop853Integrator::combine(int row, const Eigen::VectorXd& y, double h, Eigen::VectorXd& out) const {
  const Row& r = rows_[row];
  switch (r.m) {  // one pass over the state, its terms unrolled
    case 1: fused<1>(r, y, h, out); break;
    case 2: fused<2>(r, y, h, out); break;
    case 3: fused<3>(r, y, h, out); break;
    case 4: fused<4>(r, y, h, out); break;
    case 5: fused<5>(r, y, h, out); break;
    case 6: fused<6>(r, y, h, out); break;
    case 7: fused<7>(r, y, h, out); break;
    case 8: fused<8>(r, y, h, out); break;
    case 9: fused<9>(r, y, h, out); break;
    default:
      out = y;
      for (int p = 0; p < r.m; ++p) out.noalias() += (h * r.a[p]) * k_.col(r.j[p]);
  }
}

template <int M>
void Dop853Integrator::fused(const Row& r, const Eigen::VectorXd& y, double h, Eigen::VectorXd& out) const {
  const double* col[M];
  double ha[M];
  for (int p = 0; p < M; ++p) {
    col[p] = k_.col(r.j[p]).data();
    ha[p] = h * r.a[p];
  }
  const Eigen::Index n = y.size();
  const double* yv = y.data();
  double* o = out.data();
  for (Eigen::Index i = 0; i < n; ++i) {
    double s = yv[i];
    for (int p = 0; p < M; ++p) s += ha[p] * col[p][i];
    o[i] = s;
  }
}

double Dop853Integrator::attempt(System& sys, const Eigen::VectorXd& y, double t, double h) {
  // k_.col(0) = F(t, y)
  for (int s = 1; s < kMain; ++s) {
    combine(s, y, h, ytmp_);
    try {
      sys.rhs(t + kC[s] * h, ytmp_.data(), k_.col(s).data());
    } catch (const ControllerOutputError&) {
      // a trial step far beyond the stability limit (a first step too long for stiff gains) drives its
      // stage states past the blow-up limit, where the law's outputs overflow: the step is rejected
      // (a law failing at a reasonable stage state is its own failure, and reported as such)
      uint64_t over = 0;
      for (Eigen::Index i = 0; i < ytmp_.size(); ++i) over |= over_blow_up_limit(ytmp_[i]);
      if (!blown_up(over)) throw;
      stats_.rhs += s;
      return std::numeric_limits<double>::infinity();
    }
  }
  stats_.rhs += kMain - 1;
  combine(kMain, y, h, ynew_);
  e5_.noalias() = kE5[0] * k_.col(0);
  e3_.noalias() = kE3[0] * k_.col(0);
  for (int j = 5; j < kMain; ++j) {  // (the weights of stages 1 ... 4 are zero)
    e5_.noalias() += kE5[j] * k_.col(j);
    e3_.noalias() += kE3[j] * k_.col(j);
  }
  const Eigen::Index n = y.size();
  double s5 = 0.0, s3 = 0.0;
  for (Eigen::Index i = 0; i < n; ++i) {
    const double w = 1.0 / (atol_[i] + rtol_[i] * std::max(std::abs(y[i]), std::abs(ynew_[i])));
    s5 += (e5_[i] * w) * (e5_[i] * w);
    s3 += (e3_[i] * w) * (e3_[i] * w);
  }
  double deno = s5 + 0.01 * s3;
  if (!(deno > 0.0)) deno = 1.0;
  return h * s5 / std::sqrt(static_cast<double>(n) * deno);
}

bool Dop853Integrator::advance(System& sys, Eigen::VectorXd& y, double t, double t_end, long step,
                               StepObserver* obs) {
  t_ = t;
  if (!(t_end > t)) return true;
  sys.rhs(t, y.data(), k_.col(0).data());  // inputs may have changed since the last call: F afresh
  ++stats_.rhs;
  const double hmax = set_.max_step > 0 ? set_.max_step : std::numeric_limits<double>::infinity();
  sys_ = &sys;
  struct Leave {  // the interpolant serves only while the System is that of the step
    System*& s;
    ~Leave() { s = nullptr; }
  } leave{sys_};
  while (t_ < t_end) {
    bool last = false, shortened = false;
    const double h = next_step(t_end, hmax, last, shortened);
    const double err = attempt(sys, y, t_, h);
    const double fac11 = std::pow(err, kExpo);
    if (!(err <= 1.0)) {  // rejected (a non-finite error too): no growth, at least a third
      ++stats_.rejected;
      h_ = std::isfinite(fac11) ? h / std::min(kShrink, fac11 / kSafety) : h / kShrink;
      reject_ = true;
      check_step_size(err, false, step, obs);
      continue;
    }
    double hnew = h / std::max(kGrow, std::min(kShrink, fac11 / std::pow(facold_, kBeta) / kSafety));
    facold_ = std::max(err, 1e-4);
    if (reject_) hnew = std::min(hnew, h);
    reject_ = false;
    ++stats_.accepted;
    y0_ = y;
    y = ynew_;
    t_prev_ = t_;
    t_ = last ? t_end : t_ + h;
    remember(t_, h);
    sys.rhs(t_, y.data(), k_.col(kMain).data());  // F at the new state: the next step's first stage
    ++stats_.rhs;
    dense_ = false;
    hnew = std::min(hnew, hmax);
    h_ = shortened ? std::max(hnew, h_) : hnew;
    const bool go_on = !obs || obs->accepted(t_prev_, t_);
    k_.col(0) = k_.col(kMain);
    if (!go_on) return false;
  }
  return true;
}

void Dop853Integrator::dense() const {
  if (!sys_) throw std::logic_error("Dop853Integrator::interpolate outside the observer's accepted()");
  const double h = t_ - t_prev_;
  for (int s = kMain + 1; s < kStages; ++s) {
    combine(s, y0_, h, dtmp_);
    sys_->rhs(t_prev_ + kC[s] * h, dtmp_.data(), k_.col(s).data());
  }
  const_cast<NewtonStats&>(stats_).rhs += kStages - kMain - 1;
  const Eigen::Index n = y0_.size();
  const double* k = k_.data();
  // y(t_prev + s h) = c0 + s (c1 + s1 (c2 + s (c3 + s1 (c4 + s (c5 + s1 (c6 + s c7)))))), s1 = 1 - s
  for (Eigen::Index i = 0; i < n; ++i) {
    const double dy = ynew_[i] - y0_[i];  // (ynew_ is the accepted state until the next attempt)
    const double bspl = h * k[i] - dy;
    cont_(i, 0) = y0_[i];
    cont_(i, 1) = dy;
    cont_(i, 2) = bspl;
    cont_(i, 3) = dy - h * k[kMain * n + i] - bspl;
    for (int r = 0; r < 4; ++r) {
      double s = 0.0;
      for (int j = 0; j < kStages; ++j)
        if (kD[r][j] != 0.0) s += kD[r][j] * k[j * n + i];
      cont_(i, 4 + r) = h * s;
    }
  }
  dense_ = true;
}

void Dop853Integrator::interpolate(double tq, double* out) const {
  if (!dense_) dense();
  const double h = t_ - t_prev_;
  const double s = h > 0 ? (tq - t_prev_) / h : 1.0, s1 = 1.0 - s;
  const Eigen::Index n = y0_.size();
  for (Eigen::Index i = 0; i < n; ++i) {
    const double p = cont_(i, 4) + s * (cont_(i, 5) + s1 * (cont_(i, 6) + s * cont_(i, 7)));
    out[i] = cont_(i, 0) + s * (cont_(i, 1) + s1 * (cont_(i, 2) + s * (cont_(i, 3) + s1 * p)));
  }
}

}  // namespace flexarm

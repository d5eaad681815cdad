// The simulator: the state, the steps and runs, the records, the hooks and the busy guard.
// Longer than 600 lines because these share the simulator's private run data (the system's Data, the
// breaks of the step grid, the record rows, the held inputs); apart, each part would reach into the others.
#include "flexarm/simulator.hpp"

#include <algorithm>
#include <chrono>
#include <exception>
#include <cmath>
#include <mutex>
#include <set>
#include <sstream>

#include "flexarm/core/errors.hpp"

namespace flexarm {

Simulator::Guard::Guard(const Simulator& s) : s_(s) {
  bool expected = false;
  if (!s_.busy_.compare_exchange_strong(expected, true)) throw SimulatorBusy();
}
Simulator::Guard::~Guard() { s_.busy_.store(false); }

Simulator::Simulator(const Config& cfg, bool check_stability, NewtonSolver solver)
    : sys_(cfg), dt_(cfg.time.dt), stride_(cfg.record_stride()), y_(sys_.initial_state()), builtin_law_(true) {
  setup(check_stability, solver);
}

Simulator::Simulator(const Config& cfg, std::unique_ptr<Controller> controller, bool check_stability,
                     NewtonSolver solver)
    : sys_(cfg, std::move(controller)), dt_(cfg.time.dt), stride_(cfg.record_stride()), y_(sys_.initial_state()) {
  setup(check_stability, solver);
}

namespace {
// The explicit step test's verdicts "stable", by configuration: the text of every field except those
// that cannot change F near the initial state (the time section but dt and the integrator). Only
// built-in laws: a law given from outside is not in the configuration. Bounded; shared by all threads.
struct StepTestKey {
  std::ostringstream out;
  std::string section;
  template <class S>
  auto operator()(const char* name, S& s) -> decltype(s.visit(*this), void()) {
    section = name;
    s.visit(*this);
  }
  bool wanted(const char* name) const {
    return section != "time" || std::string(name) == "dt" || std::string(name) == "integrator";
  }
  void operator()(const char* name, double& v) {
    if (wanted(name)) out << section << '.' << name << '=' << std::hexfloat << v << ';';
  }
  void operator()(const char* name, long& v) {
    if (wanted(name)) out << section << '.' << name << '=' << v << ';';
  }
  void operator()(const char* name, std::string& v) {
    if (wanted(name)) out << section << '.' << name << "='" << v << "';";
  }
  void operator()(const char* name, std::map<std::string, double>& v) {
    if (!wanted(name)) return;
    out << section << '.' << name << "={";
    for (const auto& [k, x] : v) out << k << '=' << std::hexfloat << x << ',';
    out << "};";
  }
  void operator()(const char* name, std::vector<std::string>& v) {
    if (!wanted(name)) return;
    out << section << '.' << name << "=[";
    for (const std::string& x : v) out << '\'' << x << "',";
    out << "];";
  }
  void operator()(const char* name, std::vector<double>& v) {
    if (!wanted(name)) return;
    out << section << '.' << name << "=[";
    for (double x : v) out << std::hexfloat << x << ',';
    out << "];";
  }
  void operator()(const char* name, std::vector<std::vector<double>>& v) {
    if (!wanted(name)) return;
    out << section << '.' << name << "=[";
    for (const auto& row : v) {
      out << '[';
      for (double x : row) out << std::hexfloat << x << ',';
      out << ']';
    }
    out << "];";
  }
};

struct StepTestCache {
  std::mutex mutex;
  std::set<std::string> stable;
  long hits = 0;
};
StepTestCache& step_test_cache() {
  static StepTestCache cache;
  return cache;
}
constexpr size_t kStepTestCacheSize = 1024;
}  // namespace

std::pair<long, long> step_test_cache_info() {
  StepTestCache& c = step_test_cache();
  std::lock_guard<std::mutex> lock(c.mutex);
  return {c.hits, static_cast<long>(c.stable.size())};
}

std::vector<double> Simulator::block_tolerances(const std::string& field, const std::map<std::string, double>& table,
                                                double rest) const {
  if (table.empty()) return {};
  const std::vector<StateBlock> blocks = plant().blocks();
  std::vector<double> out(static_cast<size_t>(layout().n), rest);
  std::vector<int> size_set(out.size(), std::numeric_limits<int>::max());  // the block that set each entry
  for (const auto& [name, value] : table) {
    auto b = std::find_if(blocks.begin(), blocks.end(), [&](const StateBlock& x) { return x.name == name; });
    if (b == blocks.end()) {
      std::string names;
      for (const StateBlock& x : blocks) names += (names.empty() ? "" : ", ") + x.name;
      throw ConfigError(field + "." + name + " is not a state block of this plant: expected one of " + names +
                        " (Simulator.layout)");
    }
    for (int i = b->start; i < b->start + b->size; ++i)
      if (b->size <= size_set[i]) {  // a block inside another named one (theta in q) takes its own
        out[i] = value;
        size_set[i] = b->size;
      }
  }
  return out;
}

void Simulator::setup(bool check_stability, NewtonSolver solver) {
  const Config& cfg = config();
  if (!cfg.time.error_controlled()) {  // where a fixed step splits (the adaptive steps stop there)
    breaks_ = sys_.disturbance_breaks();
    jumps_ = breaks_;
    const std::vector<double> changes = plant().change_times();
    breaks_.insert(breaks_.end(), changes.begin(), changes.end());
    std::sort(breaks_.begin(), breaks_.end());
  }
  const std::vector<RecordFieldInfo>& records = plant().schema().records;
  const std::vector<bool> kept = recorded_fields(cfg);
  rows_.assign(records.size(), nullptr);
  slot_.assign(records.size(), -1);
  change_times_ = plant().change_times();
  for (int k = 0, slot = 0; k < static_cast<int>(records.size()); ++k) {
    if (!kept[k]) continue;
    slot_[k] = slot++;
    if (records[k].source != RecordSource::Plant) shared_fields_.emplace_back(k, records[k].source);
    row_bytes_ += 8.0 * plant().record_width(k);
  }
  if (cfg.time.integrator == "explicit") {
    std::string key;
    if (check_stability && builtin_law_) {
      StepTestKey k;
      Config copy = cfg;
      copy.visit(k);
      key = k.out.str();
      StepTestCache& c = step_test_cache();
      std::lock_guard<std::mutex> lock(c.mutex);
      if (c.stable.count(key)) {
        ++c.hits;
        check_stability = false;  // tested before, and stable
      }
    }
    if (check_stability) {
      // the step itself is tested (one eigensolve per payload the run carries); the limit is computed
      // only for the message
      bool stable = true;
      double lim = std::numeric_limits<double>::infinity(), radius = 0.0;
      for (double mt : sys_.payloads()) {
        System::PayloadScope held(sys_, mt);
        ExplicitStability st(sys_, sys_.initial_state());
        if (!st.stable(dt_)) {
          stable = false;
          lim = std::min(lim, st.limit());
          radius = std::max(radius, st.radius(dt_));
        }
      }
      if (!stable) {
        limit_ = lim;
        std::ostringstream m;
        m.precision(4);
        if (dt_ > lim)
          m << "time.dt = " << dt_ << " s is above the explicit scheme's stability limit " << lim
            << " s for this grid and these gains: use time.dt <= " << lim
            << " s, or time.integrator = 'trapezoidal' (no step-size limit)";
        else  // an unstable step below the bracketed limit: the stable set is not an interval here
          m << "time.dt = " << dt_ << " s is unstable for the explicit scheme (spectral radius "
            << radius << " of its one-step amplification matrix), although dt = " << lim
            << " s is stable: use another time.dt, or time.integrator = 'trapezoidal'";
        throw ConfigError(m.str());
      }
      if (!key.empty()) {
        StepTestCache& c = step_test_cache();
        std::lock_guard<std::mutex> lock(c.mutex);
        if (c.stable.size() >= kStepTestCacheSize) c.stable.clear();
        c.stable.insert(key);
      }
    }
    integ_ = std::make_unique<ExplicitIntegrator>(sys_);
  } else if (cfg.time.error_controlled()) {
    AdaptiveSettings a;
    a.rtol = cfg.time.rtol;
    a.atol = cfg.time.atol;
    a.first_step = cfg.time.dt;
    a.max_step = cfg.time.max_step;
    a.rtol_of = block_tolerances("time.rtol_blocks", cfg.time.rtol_blocks, cfg.time.rtol);
    a.atol_of = block_tolerances("time.atol_blocks", cfg.time.atol_blocks, cfg.time.atol);
    sys_.set_checks(false);  // the sparsity probe visits arbitrary states
    try {
      std::unique_ptr<ErrorControlledIntegrator> integ;
      if (cfg.time.integrator == "radau") integ = std::make_unique<RadauIntegrator>(sys_, a, solver);
      else if (cfg.time.integrator == "dop853") integ = std::make_unique<Dop853Integrator>(sys_, a);
      else integ = std::make_unique<AdaptiveIntegrator>(sys_, a, solver);
      adaptive_ = integ.get();
      integ_ = std::move(integ);
    } catch (...) {
      sys_.set_checks(true);
      throw;
    }
    sys_.set_checks(true);
    ybuf_.setZero(y_.size());
    onsets_ = sys_.disturbance_breaks();
  } else {
    sys_.set_checks(false);  // the sparsity probe visits arbitrary states
    try {
      integ_ = std::make_unique<TrapezoidalIntegrator>(sys_, cfg.time.newton_tol, solver, cfg.time.newton == "scaled");
    } catch (...) {
      sys_.set_checks(true);
      throw;
    }
    sys_.set_checks(true);
  }
}

namespace {
/// A time the clock t0 + steps dt can still advance from by dt in floating point (|t| <= kMaxSteps dt, as
/// the longest run): beyond it a step would leave the clock where it is. Throws std::invalid_argument.
double clock_time(double t, double dt) {
  if (std::abs(t) <= kMaxSteps * dt) return t;
  std::ostringstream m;
  m.precision(12);
  m << "time = " << t << " is out of range: expected |time| <= 1e11 time.dt = " << kMaxSteps * dt
    << " s (beyond it a step of dt = " << dt << " s no longer advances the clock in floating point)";
  throw std::invalid_argument(m.str());
}
}  // namespace

void Simulator::set_time(double t) {
  Guard g(*this);
  t0_ = clock_time(t, dt_) - steps_ * dt_;
}

double Simulator::stability_limit() {
  Guard g(*this);
  if (limit_ < 0) limit_ = limit_over_payloads(StabilityMethod::Auto);
  return limit_;
}

double Simulator::stability_limit(StabilityMethod method) {
  if (method == StabilityMethod::Auto) return stability_limit();
  Guard g(*this);
  return limit_over_payloads(method);
}

double Simulator::limit_over_payloads(StabilityMethod method) {
  double lim = std::numeric_limits<double>::infinity();
  for (double mt : sys_.payloads()) {  // the smallest over every payload the run carries
    System::PayloadScope held(sys_, mt);
    lim = std::min(lim, explicit_stability_limit(sys_, sys_.initial_state(), method));
  }
  return lim;
}

void Simulator::hold(External mode, const Inputs& u) {
  Guard g(*this);
  const std::vector<InputInfo>& names = plant().schema().inputs;
  if (mode != External::None)
    for (size_t i = 0; i < names.size(); ++i)
      if (!std::isfinite(u[static_cast<int>(i)])) {
        std::ostringstream m;
        m << "held input " << names[i].name << " = " << u[static_cast<int>(i)] << " is out of range: expected a finite number";
        throw std::invalid_argument(m.str());
      }
  sys_.set_external(mode, u);
}

void Simulator::rhs(std::optional<double> t, const double* y, double* ydot) {
  Guard g(*this);
  sys_.rhs(t.value_or(time()), y, ydot);
}

Inputs Simulator::inputs(std::optional<double> t, const double* y, Signals& s) {
  Guard g(*this);
  return sys_.inputs(t.value_or(time()), y, s);
}

double Simulator::lyapunov(std::optional<double> t, const double* y) {
  Guard g(*this);
  return sys_.lyapunov(t.value_or(time()), y);
}

void Simulator::measure(std::optional<double> t, const double* y, Signals& s) {
  Guard g(*this);
  sys_.signals(t.value_or(time()), y, s);
  sys_.stage().track(t.value_or(time()), s);
}

void Simulator::set_state(const double* y, std::optional<double> t) {
  Guard g(*this);
  if (t) clock_time(*t, dt_);  // refused before anything changes
  std::copy(y, y + y_.size(), y_.data());
  sys_.restart_control(steps_);  // a new start: the control instants and the records count from here
  if (t) t0_ = *t - steps_ * dt_;
  fresh_start_ = true;  // the next run records it
}

Eigen::MatrixXd Simulator::jacobian(std::optional<double> t, const Eigen::VectorXd& y) {
  Guard g(*this);
  return exact_jacobian(sys_, t.value_or(time()), y);
}

Simulator::LinearParts Simulator::linear_parts(std::optional<double> t, const Eigen::VectorXd& y) {
  Guard g(*this);
  const double at = t.value_or(time());
  const PlantSchema& sch = sys_.plant().schema();
  const int n = sys_.size(), ni = static_cast<int>(sch.inputs.size()), nd = static_cast<int>(sch.channels.size());
  const int nm = static_cast<int>(sch.signals.size());
  LinearParts m{Eigen::MatrixXd(n, n), Eigen::MatrixXd(n, ni), Eigen::MatrixXd(n, nd), Eigen::MatrixXd(nm, n)};
  Eigen::VectorXd e = Eigen::VectorXd::Zero(n), col(n);
  Signals ds;
  sys_.tangent_at(at, y.data());
  for (int i = 0; i < n; ++i) {
    e[i] = 1.0;
    sys_.tangent(e.data(), col.data(), nullptr, nullptr, &ds);
    e[i] = 0.0;
    m.A.col(i) = col;
    for (int r = 0; r < nm; ++r) m.C(r, i) = ds[r];
  }
  for (int j = 0; j < ni; ++j) {
    Inputs du;
    du[j] = 1.0;
    sys_.tangent(nullptr, col.data(), &du);
    m.B.col(j) = col;
  }
  for (int k = 0; k < nd; ++k) {
    Loads dd;
    dd.value[k] = 1.0;
    if (sch.channels[k].integral) dd.integral[k] = at;
    sys_.tangent(nullptr, col.data(), nullptr, &dd);
    m.Bd.col(k) = col;
  }
  return m;
}

long Simulator::steps_for(double duration) const {
  if (!(duration >= 0) || !std::isfinite(duration))
    throw ConfigError("duration = " + std::to_string(duration) + " is out of range: expected a finite number >= 0 s");
  const double n = std::ceil(duration / dt_ - 1e-9);
  if (!(n <= kMaxSteps)) {
    std::ostringstream m;
    m << "duration = " << duration << " s is out of range: expected at most " << kMaxSteps << " steps of dt = " << dt_
      << " s, i.e. duration <= " << kMaxSteps * dt_ << " s";
    throw ConfigError(m.str());
  }
  return static_cast<long>(n);
}

long Simulator::records_for(long n) const {
  // the record instants origin + k stride in (steps, steps + n] (steps >= origin), and the start if new
  return (steps_ + n - origin()) / stride_ - (steps_ - origin()) / stride_ + (fresh_start_ ? 1 : 0);
}

Recording Simulator::make_recording(long rows) const {
  const std::vector<RecordFieldInfo>& schema = plant().schema().records;
  Recording r;
  r.capacity = rows;
  for (int k = 0; k < static_cast<int>(schema.size()); ++k) {
    if (slot_[k] < 0) continue;
    const RecordFieldInfo& f = schema[k];
    const int width = plant().record_width(k);
    r.fields.push_back({f.name, width, f.scalar, std::vector<double>(static_cast<size_t>(rows) * width, 0.0)});
  }
  return r;
}

void Simulator::record(Recording& out) {
  Guard g(*this);
  try {
    record_row(out);
  } catch (const ControllerOutputError& e) {
    controller_failed(e);
  }
}

void Simulator::record_row(Recording& out, double t, const double* y) {
  if (out.rows >= out.capacity) throw std::length_error("recording is full");
  const Layout& L = layout();
  Signals fresh;
  Inputs fresh_in;
  const Signals* sp = &fresh;
  const Inputs* ip = &fresh_in;
  if (y == y_.data() && integ_->evaluate(sys_, y_, t)) {  // F at the current state: the next step uses it too
    sp = &sys_.data().signals;
    ip = &sys_.data().inputs;
  } else {
    fresh_in = sys_.inputs(t, y, fresh);
  }
  const Signals& s = *sp;
  const Inputs& in = *ip;
  const long r = out.rows;
  for (size_t k = 0; k < rows_.size(); ++k) {
    const int j = slot_[k];
    rows_[k] = j < 0 ? nullptr : out.fields[j].data.data() + r * out.fields[j].width;
  }
  plant().record(y, s, in, rows_.data());
  for (const auto& [k, source] : shared_fields_) {
    double* row = rows_[k];
    switch (source) {
      case RecordSource::Plant: break;
      case RecordSource::Time: row[0] = t; break;
      case RecordSource::Estimate: row[0] = in.estimate; break;
      case RecordSource::LawState: std::copy(y + L.ctrl, y + L.ctrl + L.nc, row); break;
      // s: the signals of the inputs above, with their tracking errors
      case RecordSource::Lyapunov: row[0] = sys_.lyapunov(y, s); break;
      case RecordSource::Dissipation: row[0] = sys_.dissipation(y, s); break;
      case RecordSource::DisturbancePower: row[0] = sys_.disturbance_power(t, y, s); break;
    }
  }
  ++out.rows;
}

void Simulator::check_state_at(double t, long step) {
  // fast path, one vectorised pass; the entry at fault is looked for only when there is one
  uint64_t over = 0;
  const double* p = y_.data();
  for (Eigen::Index i = 0; i < y_.size(); ++i) over |= over_blow_up_limit(p[i]);
  if (!blown_up(over)) return;
  for (int i = 0; i < y_.size(); ++i) {
    const double v = y_[i];
    if (!std::isfinite(v) || std::abs(v) > kBlowUpLimit) {
      std::ostringstream m;
      m << "state " << (std::isfinite(v) ? "exploded" : "became non-finite") << " at t = " << t
        << " s (step " << step << "): component " << plant().component_name(i) << " = " << v;
      if (std::isfinite(v)) m << " (|value| > " << kBlowUpLimit << ")";
      throw NumericalInstability(m.str(), t, step, plant().component_name(i), v);
    }
  }
}

namespace {
/// The plant's active disturbance channels, as "disturbance.f2 (constant, amplitude 1e+300)", comma-separated.
std::string active_disturbances(const Plant& plant) {
  std::ostringstream out;
  const std::vector<DisturbanceChannel> channels = plant.disturbance_channels();
  for (size_t k = 0; k < channels.size(); ++k)
    if (channels[k].active())
      out << (out.tellp() > 0 ? ", " : "") << "disturbance." << plant.schema().channels[k].name << " ("
          << channels[k].kind << ", amplitude " << channels[k].amplitude << ")";
  return out.str();
}
}  // namespace

void Simulator::solver_failed(const NumericalInstability& e) const {
  // a step that cannot be taken (the error test, Newton) under a disturbance: name the loads too, which a
  // message about tolerances and gains would otherwise hide
  const std::string loads = active_disturbances(plant());
  if (loads.empty() || (e.component != "step_size" && e.component != "newton")) throw e;
  throw NumericalInstability(std::string(e.what()) + "; or a disturbance too large (active disturbances: " + loads + ")",
                             e.time, e.step, e.component, e.value);
}

void Simulator::controller_failed(const ControllerOutputError& e) {
  std::ostringstream m;
  if (!e.note.empty()) {  // the measurements had diverged: the simulation failed first, not the law
    const std::string loads = active_disturbances(plant());
    m << "the simulation diverged at t = " << time() << " s (step " << steps_ << "), before the law: " << e.note
      << ", and " << e.what() << "; the cause is an input or a disturbance too large, or time.dt too long";
    if (!loads.empty()) m << " (active disturbances: " << loads << ")";
  } else {
    m << e.what() << " at t = " << time() << " s (step " << steps_ << ")";
    if (e.output != "return") m << ": the law's outputs must be finite";
  }
  throw NumericalInstability(m.str(), time(), steps_, "controller." + e.output, e.value);
}

bool Simulator::at_jump(double t) const {
  return std::any_of(jumps_.begin(), jumps_.end(), [&](double b) { return std::abs(b - t) <= 1e-9 * dt_; });
}

void Simulator::step_through_breaks() {
  const double t = time();
  const double margin = 1e-9 * dt_;  // a break this close to a grid time is on the grid
  auto part = [&](double a, double b) {  // one step from a to b; at a jump, each side's course
    const double h = (a == t && b == t + dt_) ? dt_ : b - a;  // a whole step is dt itself (not t + dt - t)
    {
      System::PayloadScope payload(sys_, a, h);  // its interval's payload (plant.mt_schedule)
      System::JumpScope sides(sys_, a, b);
      integ_->step(sys_, y_, h, a, steps_);
    }
    // F at b was the left limit of a jump there: the next step starts from the right limit
    if (at_jump(b)) integ_->invalidate();
  };
  auto inside = std::upper_bound(breaks_.begin(), breaks_.end(), t + margin);
  auto no_jump = [&] {  // none at the step's ends or in it (jumps_ is sorted)
    const auto jump = std::lower_bound(jumps_.begin(), jumps_.end(), t - margin);
    return jump == jumps_.end() || *jump > t + dt_ + margin;
  };
  if ((jumps_.empty() || no_jump()) && (inside == breaks_.end() || *inside >= t + dt_ - margin)) {
    System::PayloadScope step(sys_, t, dt_);  // this step's interval's payload (plant.mt_schedule)
    integ_->step(sys_, y_, dt_, t, steps_);
    return;
  }
  // A disturbance onset or a payload change inside the step (off the step grid: a clock set between grid
  // times, or an onset the grid does not hold): the step is split there, so that the change acts from
  // its time exactly.
  // a failure in a later part leaves the state at the step's start, as a failed whole step does
  split_start_ = y_;
  try {
    double a = t;
    for (; inside != breaks_.end() && *inside < t + dt_ - margin; ++inside) {
      if (*inside <= a + margin) continue;
      part(a, *inside);
      a = *inside;
    }
    part(a, t + dt_);
  } catch (...) {
    y_ = split_start_;
    integ_->invalidate();
    throw;
  }
}

void Simulator::advance(long n, const RunHooks& hooks, Recording* rec) {
  if (n > 0) fresh_start_ = false;  // (a run records its start before it advances)
  if (adaptive_) {
    advance_adaptive(n, hooks, rec);
    return;
  }
  using clock = std::chrono::steady_clock;
  auto last_poll = clock::now();
  const bool poll = hooks.interrupted || hooks.progress;
  if (n > 0) check_state();  // a state written from outside is reported as itself, not as a solver failure
  // Nothing cached from an earlier call is trusted: the state, the time, held inputs or a Python law's
  // outputs may have changed in between (one right-hand side per call).
  integ_->invalidate();
  for (long k = 0; k < n; ++k) {
    sys_.sample(time(), steps_, y_.data());  // due at the first step of a call (e.g. after a release)
    step_through_breaks();
    ++steps_;
    if (!integ_->state_checked()) check_state();  // (the explicit step checks as it writes)
    sys_.sample(time(), steps_, y_.data());  // at a sample instant, the new inputs are held (and recorded) from now on
    if (rec && record_due(steps_)) record_row(*rec);
    // a record's F at a jump is not the next step's start (its right limit, under the step's JumpScope)
    if (!jumps_.empty() && at_jump(time())) integ_->invalidate();
    if (poll && (k & 63) == 63) {
      const auto now = clock::now();
      if (std::chrono::duration<double>(now - last_poll).count() >= hooks.poll_seconds) {
        last_poll = now;
        if (hooks.progress) hooks.progress(double(k + 1) / double(n));
        if (hooks.interrupted && hooks.interrupted()) throw Interrupted();
        // the hooks run Python (a progress callback, signal handlers), which may write the state or
        // change what a Python law returns: F evaluated for the record above is not trusted
        integ_->invalidate();
      }
    }
  }
  if (hooks.progress) hooks.progress(1.0);
}

namespace {
/// What the adaptive integrator reports after each accepted step: the state's check, the records at
/// the grid times the step passed (dense output), progress and Ctrl-C.
struct AdaptiveObserver final : StepObserver {
  using clock = std::chrono::steady_clock;
  std::function<void(double, long)> check;               // blow-up test of the state at (t, step)
  std::function<void(double, const double*)> record;     // one record row at (t, y)
  const ErrorControlledIntegrator& integ;
  const RunHooks& hooks;
  double* ybuf;
  double t0, dt, t_begin, t_finish;
  long stride, passed, seg_end = 0, origin = 0;  // records at the steps origin + k stride
  bool want_records;
  bool poll;
  clock::time_point last_poll = clock::now();
  AdaptiveObserver(const ErrorControlledIntegrator& i, const RunHooks& h, double* buf)
      : integ(i), hooks(h), ybuf(buf) {}
  long step_at(double t) const override {
    return std::max(passed, static_cast<long>(std::floor((t - t0) / dt + 1e-9)));
  }
  bool accepted(double, double t1) override {
    // the grid times passed, short of the segment's end (recorded after its sample)
    const long k1 = std::min(seg_end - 1, static_cast<long>(std::floor((t1 - t0) / dt + 1e-9)));
    check(t1, std::max(passed, k1));
    if (want_records)
      for (long k = origin + ((passed - origin) / stride + 1) * stride; k <= k1; k += stride) {
        integ.interpolate(t0 + k * dt, ybuf);
        record(t0 + k * dt, ybuf);
      }
    passed = std::max(passed, k1);
    if (!poll) return true;
    const auto now = clock::now();
    if (std::chrono::duration<double>(now - last_poll).count() < hooks.poll_seconds) return true;
    last_poll = now;
    try {  // a hook that throws (a Python callback) stops the run like Ctrl-C: on the grid, then rethrown
      if (hooks.progress) hooks.progress(std::min(1.0, (t1 - t_begin) / (t_finish - t_begin)));
      return !(hooks.interrupted && hooks.interrupted());
    } catch (...) {
      pending = std::current_exception();
      return false;
    }
  }
  std::exception_ptr pending;  // what a hook threw
};
}  // namespace

void Simulator::advance_adaptive(long n, const RunHooks& hooks, Recording* rec) {
  ErrorControlledIntegrator& integ = *adaptive_;
  if (n > 0) check_state();
  const long end = steps_ + n;
  AdaptiveObserver obs(integ, hooks, ybuf_.data());
  obs.check = [this](double t, long step) { check_state_at(t, step); };
  obs.record = [this, rec](double t, const double* y) { record_row(*rec, t, y); };
  obs.t0 = t0_;
  obs.dt = dt_;
  obs.t_begin = time();
  obs.t_finish = t0_ + end * dt_;
  obs.stride = stride_;
  obs.origin = origin();
  obs.want_records = rec != nullptr;
  obs.poll = hooks.interrupted || hooks.progress;
  const long cstride = sys_.stage().sampled() ? config().control_stride() : 0;
  // After a failure or an interruption the state is that of the last accepted step: the time follows
  // it (the grid shifts by the fraction of a step), and the records made so far are kept.
  auto settle = [&] {
    steps_ = obs.passed;
    t0_ = integ.time() - steps_ * dt_;
  };
  integ_->invalidate();
  try {
    while (steps_ < end) {
      sys_.sample(time(), steps_, y_.data());
      // the segment: to the next sample instant, payload change or the end of the call
      long stop = end;
      if (cstride > 0) stop = std::min(stop, sys_.stage().next_instant(sys_.data().control, steps_));
      for (const double change : change_times_) {
        const long k = static_cast<long>(std::ceil((change - t0_) / dt_ - 1e-9));
        if (k > steps_ && k < stop) stop = k;
      }
      obs.passed = steps_;
      obs.seg_end = stop;
      bool done = true;
      {
        System::PayloadScope scope(sys_, time(), dt_);  // one payload over the segment (not its end's record)
        double ta = time();
        const double tb = t0_ + stop * dt_;
        for (double to : onsets_)  // a disturbance onset inside: steps stop there too
          if (done && to > ta + 1e-12 && to < tb - 1e-12) {
            done = integ.advance(sys_, y_, ta, to, steps_, &obs);
            ta = to;
          }
        if (done) done = integ.advance(sys_, y_, ta, tb, steps_, &obs);
        if (!done) {
          // interrupted: land on the next grid point first, so that the time stays on the grid and a
          // resumed run records where an uninterrupted one would
          const long k = std::min(stop, obs.passed + 1);
          integ.advance(sys_, y_, integ.time(), t0_ + k * dt_, steps_, nullptr);
          steps_ = k;
        }
      }
      if (!done) {
        check_state();
        sys_.sample(time(), steps_, y_.data());
        if (rec && record_due(steps_) && rec->rows < rec->capacity) record_row(*rec);
        if (obs.pending) std::rethrow_exception(obs.pending);
        throw Interrupted();
      }
      steps_ = stop;
      check_state();
      sys_.sample(time(), steps_, y_.data());  // at a sample instant, the new inputs are held from now on
      if (rec && record_due(steps_)) record_row(*rec);
    }
  } catch (const Interrupted&) {
    throw;
  } catch (...) {
    if (!obs.pending) settle();  // a failure: the time follows the last accepted step (a hook's: on the grid)
    throw;
  }
  if (hooks.progress) hooks.progress(1.0);
}

void Simulator::step(long n, const RunHooks& hooks) {
  Guard g(*this);
  try {
    advance(n, hooks, nullptr);
  } catch (const ControllerOutputError& e) {
    controller_failed(e);
  } catch (const NumericalInstability& e) {
    solver_failed(e);
  }
}

void Simulator::run(double duration, Recording& out, const RunHooks& hooks) {
  Guard g(*this);
  const long n = steps_for(duration);
  if (out.capacity - out.rows < records_for(n)) throw std::length_error("recording too small for this run");
  run_locked(n, out, hooks);
}

void Simulator::run_into(std::optional<double> duration, Recording& out, const RunHooks& hooks) {
  Guard g(*this);
  const long n = steps_for(duration ? *duration : std::max(0.0, config().time.duration - time()));
  const long rows = records_for(n);
  const double bytes = double(rows) * row_bytes_;
  if (bytes > config().time.memory_limit) {
    std::ostringstream m;
    m << "the records of this run would take " << bytes / 1e9 << " GB (" << rows << " records), above "
      << "time.memory_limit = " << config().time.memory_limit / 1e9 << " GB: run a shorter duration, or raise "
      << "time.record_every or time.memory_limit";
    throw ConfigError(m.str());
  }
  out = make_recording(rows);
  run_locked(n, out, hooks);
}

void Simulator::run_locked(long n, Recording& out, const RunHooks& hooks) {
  try {
    check_state();
    sys_.sample(time(), steps_, y_.data());  // the inputs recorded at the start are the held ones
    if (fresh_start_) record_row(out);  // a new start (construction, set_state): recorded once
    fresh_start_ = false;
    advance(n, hooks, &out);
  } catch (const ControllerOutputError& e) {
    controller_failed(e);
  } catch (const NumericalInstability& e) {
    solver_failed(e);
  }
}

}  // namespace flexarm

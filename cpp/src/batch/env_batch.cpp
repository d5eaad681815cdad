// EnvBatch and its WorkerPool (flexarm/batch/env_batch.hpp).
#include "flexarm/batch/env_batch.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "flexarm/core/errors.hpp"

namespace flexarm {

// ------------------------------------------------------------------------------------------ WorkerPool
WorkerPool::WorkerPool(int threads) {
  if (threads < 1) throw std::invalid_argument("threads = " + std::to_string(threads) + " is out of range: expected >= 1");
  workers_.reserve(static_cast<size_t>(threads - 1));
  try {
    for (int k = 1; k < threads; ++k) workers_.emplace_back([this] { work(); });
  } catch (const std::exception& e) {  // the system refused a thread: stop and join those started
    const size_t started = workers_.size();
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_.store(true);
    }
    start_.notify_all();
    for (std::thread& w : workers_) w.join();
    workers_.clear();
    throw std::runtime_error("could not start " + std::to_string(threads - 1) + " worker threads (" +
                             std::to_string(started) + " started: " + e.what() + "): ask for fewer threads");
  }
}

WorkerPool::~WorkerPool() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_.store(true);
  }
  start_.notify_all();
  for (std::thread& w : workers_) w.join();
}

void WorkerPool::drain() {
  for (long i = next_.fetch_add(1, std::memory_order_relaxed); i < n_; i = next_.fetch_add(1, std::memory_order_relaxed))
    fn_(ctx_, i);
}

namespace {
inline void cpu_relax() {
#if defined(__x86_64__) || defined(__i386__)
  __builtin_ia32_pause();
#endif
}
constexpr auto kSpin = std::chrono::microseconds(100);  // how long an idle worker spins before it sleeps
}  // namespace

void WorkerPool::work() {
  long seen = 0;
  for (;;) {
    // spin a little, then sleep until the next generation (or the end)
    const auto until = std::chrono::steady_clock::now() + kSpin;
    int k = 0;
    while (generation_.load(std::memory_order_acquire) == seen && !stop_.load(std::memory_order_acquire)) {
      cpu_relax();
      if (++k % 256 == 0 && std::chrono::steady_clock::now() > until) {
        std::unique_lock<std::mutex> lock(mutex_);
        start_.wait(lock, [&] { return stop_.load() || generation_.load() != seen; });
        break;
      }
    }
    if (stop_.load()) return;
    seen = generation_.load(std::memory_order_acquire);
    drain();
    if (running_.fetch_sub(1, std::memory_order_acq_rel) == 1) {
      std::lock_guard<std::mutex> lock(mutex_);  // the caller may be about to wait: notify under the lock
      done_.notify_one();
    }
  }
}

void WorkerPool::run(long n, void (*fn)(void*, long), void* ctx, void (*idle)(void*)) {
  if (workers_.empty() || n <= 1) {
    for (long i = 0; i < n; ++i) fn(ctx, i);
    return;
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    n_ = n;
    fn_ = fn;
    ctx_ = ctx;
    next_.store(0, std::memory_order_relaxed);
    running_.store(static_cast<int>(workers_.size()), std::memory_order_relaxed);
    generation_.fetch_add(1, std::memory_order_release);
  }
  start_.notify_all();
  drain();  // the calling thread works too
  // the workers finish their last tasks: spin briefly, then sleep (waking to call idle)
  const auto until = std::chrono::steady_clock::now() + kSpin;
  int k = 0;
  while (running_.load(std::memory_order_acquire) != 0) {
    cpu_relax();
    if (++k % 256 == 0 && std::chrono::steady_clock::now() > until) {
      std::unique_lock<std::mutex> lock(mutex_);
      while (!done_.wait_for(lock, std::chrono::milliseconds(50), [&] { return running_.load() == 0; })) {
        if (idle) {
          lock.unlock();
          idle(ctx);
          lock.lock();
        }
      }
      break;
    }
  }
}

// -------------------------------------------------------------------------------------------- EnvBatch
namespace {
/// Marks a batch busy for a scope (a second call throws EnvBatchBusy).
struct BusyScope {
  std::atomic<bool>& flag;
  explicit BusyScope(std::atomic<bool>& f) : flag(f) {
    if (flag.exchange(true)) throw EnvBatchBusy();
  }
  ~BusyScope() { flag.store(false); }
};
}  // namespace

EnvBatch::EnvBatch(EnvSpec spec, int n, int threads) : spec_(std::move(spec)), pool_(threads) {
  if (n < 1) throw std::invalid_argument("n = " + std::to_string(n) + " is out of range: expected at least one member");
  if (spec_.substeps < 1) throw std::invalid_argument("substeps must be >= 1");
  if (spec_.scale.empty() || spec_.scale.size() > static_cast<size_t>(kMaxInputs))
    throw std::invalid_argument("scale must have one entry per plant input");
  if (spec_.max_steps < 1) throw std::invalid_argument("max_steps must be >= 1");
  members_.resize(static_cast<size_t>(n));
  for (Member& m : members_) m.obs.assign(spec_.observed.size(), 0.0);
  hooks_.interrupted = [this] { return poll_caller(); };  // the members' steps poll for Ctrl-C
  hooks_.poll_seconds = 0.05;
}

void EnvBatch::observe(Member& m, long i, const double* action, const EnvOutputs& out) {
  Simulator& sim = *m.sim;
  const double* y = sim.state().data();
  const int ni = n_inputs(), no = n_obs();
  Signals sig;
  Inputs in;
  bool have_inputs = true;
  try {  // the inputs at the end of the step: the signals come with them
    in = sim.inputs(std::nullopt, y, sig);
  } catch (const std::exception&) {  // a law that cannot be evaluated here: the measurements alone
    have_inputs = false;
    sig = Signals{};
    sim.measure(std::nullopt, y, sig);
  }
  for (int k = 0; k < no; ++k) m.obs[static_cast<size_t>(k)] = sig[spec_.observed[static_cast<size_t>(k)]];
  if (out.obs) std::copy(m.obs.begin(), m.obs.end(), out.obs + i * no);
  if (out.inputs)
    for (int k = 0; k < ni; ++k)
      out.inputs[i * ni + k] = have_inputs ? in[k] : std::numeric_limits<double>::quiet_NaN();
  if (out.action) std::copy(action, action + ni, out.action + i * ni);
  double tracking = 0.0, vibration = 0.0, effort = 0.0;
  for (int j : spec_.errors) tracking += sig[j] * sig[j];
  for (int j : spec_.tips) vibration += sig[j] * sig[j];
  for (int k = 0; k < ni; ++k) effort += action[k] * action[k];
  if (out.cost) {
    out.cost[3 * i] = spec_.w_e * tracking;
    out.cost[3 * i + 1] = spec_.w_v * vibration;
    out.cost[3 * i + 2] = spec_.w_u * effort;
  }
  if (out.reward)
    out.reward[i] = -((spec_.w_e * tracking + spec_.w_v * vibration) + spec_.w_u * effort) * spec_.control_period;
  if (out.time) out.time[i] = sim.time();
  if (out.steps) out.steps[i] = sim.steps();
}

void EnvBatch::reset_member(int i, Simulator* sim, const EnvOutputs& out, long periods) {
  BusyScope busy(busy_);
  if (i < 0 || i >= size()) throw std::out_of_range("member " + std::to_string(i) + " is out of range: expected 0 <= i < " + std::to_string(size()));
  if (!sim) throw std::invalid_argument("no simulator");
  if (periods < 0) throw std::invalid_argument("periods must be >= 0");
  if (sim->busy()) throw std::logic_error("member " + std::to_string(i) + "'s new simulator is busy (another call into it is under way)");
  const PlantSchema& s = sim->plant().schema();
  if (s.inputs.size() != spec_.scale.size())
    throw std::invalid_argument("member " + std::to_string(i) + ": its plant has " + std::to_string(s.inputs.size()) +
                                " inputs, the batch's action " + std::to_string(spec_.scale.size()));
  const int nsig = static_cast<int>(s.signals.size());
  auto check = [&](const std::vector<int>& idx) {
    for (int j : idx)
      if (j < 0 || j >= nsig) throw std::invalid_argument("member " + std::to_string(i) + ": measurement index out of range for its plant");
  };
  check(spec_.observed);
  check(spec_.errors);
  check(spec_.tips);
  Member& m = members_[static_cast<size_t>(i)];
  m.sim = sim;
  m.periods = periods;
  m.ended = false;
  m.error.clear();
  m.raised = nullptr;
  const double zero[kMaxInputs] = {};
  observe(m, i, zero, out);
  if (out.reward) out.reward[i] = 0.0;
  if (out.terminated) out.terminated[i] = 0;
  if (out.truncated) out.truncated[i] = 0;
}

void EnvBatch::step_member(long i) {
  Member& m = members_[static_cast<size_t>(i)];
  const int ni = n_inputs(), no = n_obs();
  const double* a = actions_ + i * ni;
  double clipped[kMaxInputs];
  Inputs u;
  for (int k = 0; k < ni; ++k) {
    clipped[k] = std::min(std::max(a[k], -1.0), 1.0);  // np.clip(a, -1, 1) for finite a
    u[k] = clipped[k] * spec_.scale[static_cast<size_t>(k)];
  }
  const EnvOutputs& out = out_;
  auto failed = [&](double reward) {  // the last observation again; inputs where the law can tell them
    m.ended = true;
    if (out.obs) std::copy(m.obs.begin(), m.obs.end(), out.obs + i * no);
    if (out.reward) out.reward[i] = reward;
    if (out.terminated) out.terminated[i] = 1;
    if (out.truncated) out.truncated[i] = 0;
    if (out.action) std::copy(clipped, clipped + ni, out.action + i * ni);
    const double nan = std::numeric_limits<double>::quiet_NaN();
    if (out.cost) out.cost[3 * i] = out.cost[3 * i + 1] = out.cost[3 * i + 2] = nan;
    if (out.inputs) {
      for (int k = 0; k < ni; ++k) out.inputs[i * ni + k] = nan;
      const Eigen::VectorXd& y = m.sim->state();
      if (y.allFinite()) {
        try {
          Signals sig;
          const Inputs in = m.sim->inputs(std::nullopt, y.data(), sig);
          for (int k = 0; k < ni; ++k) out.inputs[i * ni + k] = in[k];
        } catch (const std::exception&) {
        }
      }
    }
    if (out.time) out.time[i] = m.sim->time();
    if (out.steps) out.steps[i] = m.sim->steps();
  };
  {
    struct Clock {  // the physics' time (hold and step), however the step ends
      Member& m;
      std::chrono::steady_clock::time_point t0 = std::chrono::steady_clock::now();
      ~Clock() { m.physics += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); }
    } clock{m};
    try {
      m.sim->hold(spec_.mode, u);
      m.sim->step(spec_.substeps, hooks_);
    } catch (const Interrupted&) {  // the call stops: this member's period is cut short, its episode ends
      m.ended = true;
      m.error = "interrupted";
      return;
    } catch (const NumericalInstability& e) {
      m.error = e.what();
      failed(-spec_.penalty);
      return;
    } catch (const std::exception& e) {
      m.error = e.what();
      m.raised = std::current_exception();
      failed(std::numeric_limits<double>::quiet_NaN());
      return;
    } catch (...) {
      m.error = "unknown exception";
      m.raised = std::current_exception();
      failed(std::numeric_limits<double>::quiet_NaN());
      return;
    }
  }
  ++m.periods;
  m.error.clear();
  observe(m, i, clipped, out);
  if (out.terminated) out.terminated[i] = 0;
  const bool truncated = m.periods >= spec_.max_steps;
  if (out.truncated) out.truncated[i] = truncated ? 1 : 0;
  if (truncated) m.ended = true;
}

double EnvBatch::physics_seconds() const {
  double s = 0.0;
  for (const Member& m : members_) s += m.physics;
  return s;
}

void EnvBatch::step_task(void* ctx, long i) {
  EnvBatch& b = *static_cast<EnvBatch*>(ctx);
  if (b.skip_ && b.skip_[i]) return;
  if (b.stop_.load(std::memory_order_relaxed)) {  // interrupted before this member started: it ends here
    Member& m = b.members_[static_cast<size_t>(i)];
    m.ended = true;
    m.error = "interrupted";
    return;
  }
  b.step_member(i);
}

bool EnvBatch::poll_caller() {
  if (stop_.load(std::memory_order_relaxed)) return true;
  if (std::this_thread::get_id() != caller_ || !poll_ || !*poll_) return false;  // the caller alone asks
  const auto now = std::chrono::steady_clock::now();
  if (now < next_poll_) return false;
  next_poll_ = now + std::chrono::milliseconds(50);
  if ((*poll_)()) stop_.store(true);
  return stop_.load();
}

long EnvBatch::step(const double* actions, const std::uint8_t* skip, const EnvOutputs& out,
                    const std::function<bool()>& poll) {
  BusyScope busy(busy_);
  const int ni = n_inputs();
  bool parallel = true;
  for (long i = 0; i < size(); ++i) {
    if (skip && skip[i]) continue;
    const Member& m = members_[static_cast<size_t>(i)];
    if (!m.sim) throw std::logic_error("member " + std::to_string(i) + " has no episode: reset it first");
    if (m.ended)
      throw std::logic_error("member " + std::to_string(i) + "'s episode has ended (" +
                             (m.error.empty() ? std::string("truncated at episode_length") : "terminated: " + m.error) +
                             "): reset it before stepping it again");
    for (int k = 0; k < ni; ++k)
      if (!std::isfinite(actions[i * ni + k])) return i;
    if (m.sim->busy())
      throw std::logic_error("member " + std::to_string(i) + "'s simulator is busy (another call into it is under way)");
    if (!m.sim->system().controller().thread_safe()) parallel = false;  // a Python law: one thread (its GIL)
  }
  actions_ = actions;
  skip_ = skip;
  out_ = out;
  poll_ = &poll;
  caller_ = std::this_thread::get_id();
  next_poll_ = std::chrono::steady_clock::now() + std::chrono::milliseconds(50);
  stop_.store(false);
  if (parallel) {
    pool_.run(size(), &EnvBatch::step_task, this, [](void* ctx) { static_cast<EnvBatch*>(ctx)->poll_caller(); });
  } else {
    for (long i = 0; i < size(); ++i) step_task(this, i);
  }
  poll_ = nullptr;
  if (stop_.load()) {
    for (Member& k : members_) k.raised = nullptr;
    throw Interrupted();
  }
  for (Member& m : members_)
    if (m.raised) {
      std::exception_ptr e = m.raised;
      for (Member& k : members_) k.raised = nullptr;
      std::rethrow_exception(e);
    }
  return -1;
}

}  // namespace flexarm

// EnvBatch: N closed loops stepped as environments by one call, over a pool of threads
// (docs/envs.md, "The vector environment").
//
// Each member is a Simulator (its own configuration variant, state, held inputs and law) owned by the
// caller; the batch holds a pointer to it and the member's episode bookkeeping (control periods so far,
// whether the episode has ended, the last observation). One call to step() holds every member's action
// for one control period, advances it `substeps` plant steps, and writes the observation, the reward,
// the termination flags and the info entries into caller-owned arrays, with no allocation. A member
// that fails (blow-up, Newton failure) is reported as terminated for itself alone; the others step on.
//
// The single environment (flexarm.envs.FlexArmEnv) is a batch of one: every environment step, single or
// batched, is this file's step_member(), which is why their episodes agree bit for bit.
#pragma once

#include <atomic>
#include <chrono>
#include <functional>
#include <condition_variable>
#include <cstdint>
#include <exception>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "flexarm/control/control_stage.hpp"
#include "flexarm/simulator.hpp"

namespace flexarm {

/// What an environment step is: the same for every member of a batch.
struct EnvSpec {
  long substeps = 1;            ///< plant steps per control period
  std::vector<double> scale;    ///< action -> inputs, one factor per plant input
  External mode = External::Replace;  ///< Replace: the action is the inputs; Add: a residual on the law
  std::vector<int> observed;    ///< measurement indices of the observation, in order
  std::vector<int> errors;      ///< measurement indices of the tracking term
  std::vector<int> tips;        ///< measurement indices of the vibration term
  double w_e = 1.0, w_v = 10.0, w_u = 0.01;
  double control_period = 0.005;  ///< s (the reward is the cost rate times it)
  double penalty = 1000.0;      ///< reward of the step at which the simulation fails is -penalty
  long max_steps = 1000;        ///< control periods per episode: truncated at the last
};

/// Caller-owned outputs of one call, row-major, one row per member (nullptr: not written).
struct EnvOutputs {
  double* obs = nullptr;         ///< N x observed.size()
  double* reward = nullptr;      ///< N
  std::uint8_t* terminated = nullptr;  ///< N (0/1)
  std::uint8_t* truncated = nullptr;   ///< N (0/1)
  double* inputs = nullptr;      ///< N x inputs: the inputs applied at the end of the step (NaN after a failure)
  double* action = nullptr;      ///< N x inputs: the clipped action
  double* cost = nullptr;        ///< N x 3: tracking, vibration, effort (NaN after a failure)
  double* time = nullptr;        ///< N: the member's simulated time (s)
  std::int64_t* steps = nullptr; ///< N: the member's plant steps so far
};

/// A fixed set of worker threads that run fn(ctx, i) for i in [0, n), the calling thread included.
class WorkerPool {
 public:
  explicit WorkerPool(int threads);
  ~WorkerPool();
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;
  int threads() const { return static_cast<int>(workers_.size()) + 1; }
  /// Runs fn(ctx, i) for every i in [0, n) over the pool, and returns when all are done. fn must not
  /// throw. While it waits for the workers, the calling thread calls idle(ctx) about every 50 ms.
  void run(long n, void (*fn)(void*, long), void* ctx, void (*idle)(void*) = nullptr);

 private:
  void work();
  void drain();
  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable start_, done_;
  // a worker spins on generation_ a little while before it sleeps on start_, so that the next call
  // of a stepping loop (its caller's work in between lasting less) starts without a wake-up
  std::atomic<long> generation_{0};
  std::atomic<int> running_{0};  // workers inside the current generation
  std::atomic<bool> stop_{false};
  // the current job
  long n_ = 0;
  void (*fn_)(void*, long) = nullptr;
  void* ctx_ = nullptr;
  std::atomic<long> next_{0};
};

/// Calls into an EnvBatch: a second call while one is under way (another thread, or a law calling
/// back into its environment) throws this.
class EnvBatchBusy : public std::logic_error {
 public:
  EnvBatchBusy()
      : std::logic_error(
            "this environment is busy: another call (step, reset) is under way, from another thread or from a "
            "law calling back into its own environment; use one environment per thread") {}
};

class EnvBatch {
 public:
  /// A batch of n members (set each with reset_member before stepping) over `threads` threads
  /// (>= 1; the calling thread is one of them).
  EnvBatch(EnvSpec spec, int n, int threads);

  int size() const { return static_cast<int>(members_.size()); }
  int threads() const { return pool_.threads(); }
  const EnvSpec& spec() const { return spec_; }
  int n_obs() const { return static_cast<int>(spec_.observed.size()); }
  int n_inputs() const { return static_cast<int>(spec_.scale.size()); }

  /// Starts member i's episode on sim (at its current state), `periods` control periods into it (0: a
  /// new episode), not ended. Writes row i of obs, inputs, cost (zero action), time and steps, and zero
  /// reward and flags. Throws if sim's plant does not match the spec.
  void reset_member(int i, Simulator* sim, const EnvOutputs& out, long periods = 0);
  Simulator* member(int i) const { return members_.at(static_cast<size_t>(i)).sim; }
  /// Drops member i's simulator (it must be set again by reset_member before the member steps).
  void forget_member(int i) { members_.at(static_cast<size_t>(i)).sim = nullptr; }
  bool ended(int i) const { return members_.at(static_cast<size_t>(i)).ended; }
  long episode_steps(int i) const { return members_.at(static_cast<size_t>(i)).periods; }
  /// Seconds spent in the members' plant steps (holding the action and stepping), summed over members,
  /// since construction: the physics of the batch, without the observation, reward and thread overhead.
  double physics_seconds() const;
  /// The failure of member i's last step ("" if it did not fail).
  const std::string& error(int i) const { return members_.at(static_cast<size_t>(i)).error; }

  /// One control period for every member whose skip entry is 0 (skip may be nullptr): actions is
  /// N x inputs, row-major. Rows of skipped members are left untouched. Returns -1, or (stepping none)
  /// the first member whose action is not finite. Throws std::logic_error (before stepping any) if a
  /// stepped member has no simulator or its episode has ended; an exception that is not a numerical
  /// failure (a Python law that raised, a busy simulator) ends that member's episode and is rethrown
  /// once every member has stepped (the first by index).
  /// `poll`, if given, is called on the calling thread about every 50 ms of the call: when it returns
  /// true the call stops, every member whose control period did not finish ends its episode
  /// ("interrupted") and Interrupted is thrown once the workers are back.
  long step(const double* actions, const std::uint8_t* skip, const EnvOutputs& out,
            const std::function<bool()>& poll = {});
  bool busy() const { return busy_.load(); }

 private:
  struct Member {
    Simulator* sim = nullptr;
    long periods = 0;
    bool ended = false;
    std::vector<double> obs;  // the last observation: returned again by a failing step
    std::string error;
    std::exception_ptr raised;
    double physics = 0.0;  // seconds in hold + step
  };
  void step_member(long i);
  bool poll_caller();  // on the calling thread: asks poll_ (at most every 50 ms); true once interrupted
  void observe(Member& m, long i, const double* action, const EnvOutputs& out);
  static void step_task(void* ctx, long i);

  EnvSpec spec_;
  std::vector<Member> members_;
  WorkerPool pool_;
  // the current call
  const double* actions_ = nullptr;
  const std::uint8_t* skip_ = nullptr;
  EnvOutputs out_;
  const std::function<bool()>* poll_ = nullptr;
  std::thread::id caller_;
  std::chrono::steady_clock::time_point next_poll_;
  std::atomic<bool> stop_{false};   // interrupted: the members stop at their next poll
  std::atomic<bool> busy_{false};
  RunHooks hooks_;                  // the members' steps poll stop_ (and the caller's poll); set once
};

}  // namespace flexarm

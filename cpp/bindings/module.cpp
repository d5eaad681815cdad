// Python bindings of the flexarm core: the only file that includes pybind11.
// Longer than 600 lines because every class and function the Python layer reaches is bound here, a few
// lines each, so that no other file of the core depends on Python.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <chrono>
#include <complex>
#include <cstdint>
#include <limits>
#include <optional>
#include <sstream>
#include <thread>

#include <Eigen/Eigenvalues>

#include "flexarm/batch/env_batch.hpp"
#include "flexarm/control/control_stage.hpp"
#include "flexarm/control/controller.hpp"
#include "flexarm/core/errors.hpp"
#include "flexarm/integrators/integrator.hpp"
#include "flexarm/control/rbf.hpp"
#include "flexarm/plants/registry.hpp"
#include "flexarm/simulator.hpp"

namespace py = pybind11;
using namespace flexarm;

namespace {

// ---------------------------------------------------------------- configuration from a nested dict
double number(const std::string& full, const py::handle& v) {
  if (py::isinstance<py::bool_>(v) || !(py::isinstance<py::float_>(v) || py::isinstance<py::int_>(v)))
    throw ConfigError(full + " = " + std::string(py::repr(v)) + " has the wrong type: expected a number");
  return v.cast<double>();
}

py::list sequence(const std::string& full, const py::handle& v) {
  if (!py::isinstance<py::list>(v) && !py::isinstance<py::tuple>(v))
    throw ConfigError(full + " = " + std::string(py::repr(v)) + " has the wrong type: expected a list");
  return py::reinterpret_borrow<py::sequence>(v).cast<py::list>();
}

struct FromDict {
  py::dict d;
  std::string section;
  std::vector<std::string> seen;
  template <class T> void operator()(const char* name, T& field) {
    if (!d.contains(name)) return;
    seen.emplace_back(name);
    const py::handle v = d[name];
    const std::string full = section + "." + name;
    if constexpr (std::is_same_v<T, double>) {
      field = number(full, v);
    } else if constexpr (std::is_same_v<T, long>) {
      if (py::isinstance<py::bool_>(v) || !py::isinstance<py::int_>(v))
        throw ConfigError(full + " = " + std::string(py::repr(v)) + " has the wrong type: expected an integer");
      field = v.cast<long>();
    } else if constexpr (std::is_same_v<T, std::vector<double>>) {
      field.clear();
      for (const auto& e : sequence(full, v)) field.push_back(number(full, e));
    } else if constexpr (std::is_same_v<T, std::map<std::string, double>>) {
      if (!py::isinstance<py::dict>(v))
        throw ConfigError(full + " = " + std::string(py::repr(v)) + " has the wrong type: expected a table of named numbers");
      field.clear();
      for (auto item : v.cast<py::dict>()) {
        if (!py::isinstance<py::str>(item.first))
          throw ConfigError(full + " = " + std::string(py::repr(v)) + " has the wrong type: expected names (strings) as keys");
        const std::string key = item.first.cast<std::string>();
        field[key] = number(full + "." + key, item.second);
      }
    } else if constexpr (std::is_same_v<T, std::vector<std::string>>) {
      field.clear();
      for (const auto& e : sequence(full, v)) {
        if (!py::isinstance<py::str>(e))
          throw ConfigError(full + " = " + std::string(py::repr(v)) + " has the wrong type: expected a list of names");
        field.push_back(e.cast<std::string>());
      }
    } else if constexpr (std::is_same_v<T, std::vector<std::vector<double>>>) {
      field.clear();
      for (const auto& row : sequence(full, v)) {
        field.emplace_back();
        for (const auto& e : sequence(full, row)) field.back().push_back(number(full, e));
      }
    } else {
      if (!py::isinstance<py::str>(v))
        throw ConfigError(full + " = " + std::string(py::repr(v)) + " has the wrong type: expected a string");
      field = v.cast<std::string>();
    }
  }
};

Config config_from_dict(const py::dict& d) {
  // the plant first: its kind decides which fields the plant's own sections have (Config::visit)
  std::string kind = plant_registry().front().name;  // the default plant
  if (d.contains("plant") && py::isinstance<py::dict>(d["plant"])) {
    const py::dict plant = d["plant"].cast<py::dict>();
    if (plant.contains("kind")) FromDict{plant, "plant", {}}("kind", kind);
  }
  Config cfg = Config::of(kind);
  std::vector<std::string> sections;
  cfg.visit([&](const char* name, auto& sec) {
    if (!d.contains(name)) return;
    sections.emplace_back(name);
    if (!py::isinstance<py::dict>(d[name]))
      throw ConfigError(std::string(name) + " = " + std::string(py::repr(d[name])) +
                        " has the wrong type: expected a table (dict) of fields");
    FromDict v{d[name].cast<py::dict>(), name, {}};
    sec.visit(v);
    for (auto item : v.d) {
      const auto key = item.first.cast<std::string>();
      if (std::find(v.seen.begin(), v.seen.end(), key) == v.seen.end()) {
        std::string keys;  // every field of the section, for this plant
        sec.visit([&](const char* field, auto&) { keys += (keys.empty() ? "" : ", ") + std::string(field); });
        throw ConfigError("unknown configuration key '" + std::string(name) + "." + key + "' for plant.kind = '" +
                          cfg.kind() + "': expected one of " + keys);
      }
    }
  });
  for (auto item : d) {
    const auto key = item.first.cast<std::string>();
    if (std::find(sections.begin(), sections.end(), key) == sections.end())
      throw ConfigError("unknown configuration section '" + key + "': expected one of " + [&] {
        std::string names;
        cfg.visit([&](const char* s, auto&) { names += (names.empty() ? "" : ", ") + std::string(s); });
        return names;
      }());
  }
  cfg.validate();
  return cfg;
}

py::dict config_to_dict(Config cfg) {
  py::dict out;
  cfg.visit([&](const char* name, auto& sec) {
    py::dict s;
    sec.visit([&](const char* field, auto& value) { s[field] = py::cast(value); });
    out[name] = s;
  });
  return out;
}

// ------------------------------------------------------------------------------ arrays and errors
py::array_t<double> adopt(std::vector<double>&& v, std::vector<py::ssize_t> shape) {
  auto* heap = new std::vector<double>(std::move(v));
  py::capsule owner(heap, [](void* p) { delete static_cast<std::vector<double>*>(p); });
  return py::array_t<double>(shape, heap->data(), owner);
}

py::dict recording_to_dict(Recording&& rec) {
  py::dict out;
  for (auto& f : rec.fields) {
    const bool scalar = f.scalar;
    f.data.resize(static_cast<size_t>(rec.rows) * f.width);
    if (scalar)
      out[f.name.c_str()] = adopt(std::move(f.data), {rec.rows});
    else
      out[f.name.c_str()] = adopt(std::move(f.data), {rec.rows, f.width});
  }
  return out;
}

[[noreturn]] void raise_instability(const NumericalInstability& e, py::object partial) {
  py::object cls = py::module_::import("flexarm.errors").attr("NumericalInstabilityError");
  py::object exc = cls(e.what(), py::arg("time") = e.time, py::arg("step") = e.step,
                       py::arg("component") = e.component, py::arg("value") = e.value,
                       py::arg("partial_results") = partial);
  PyErr_SetObject(cls.ptr(), exc.ptr());
  throw py::error_already_set();
}

const double* checked_state(const Simulator& sim, const py::array_t<double, py::array::c_style | py::array::forcecast>& y) {
  if (y.ndim() != 1 || y.shape(0) != sim.layout().n)
    throw py::value_error("expected a state vector of " + std::to_string(sim.layout().n) + " entries, got shape " +
                          std::string(py::str(py::tuple(py::cast(std::vector<py::ssize_t>(y.shape(), y.shape() + y.ndim()))))));
  return y.data();
}

using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

/// checked_state, and every entry finite (where the analyses linearise: a Jacobian at NaN is no answer).
const double* checked_finite_state(Simulator& sim, const Array& y) {
  const double* p = checked_state(sim, y);
  for (int i = 0; i < sim.layout().n; ++i)
    if (!std::isfinite(p[i])) {
      std::ostringstream m;
      m << "y[" << i << "] (" << sim.plant().component_name(i) << ") = " << p[i]
        << " is not finite: expected a finite state to linearise at";
      throw py::value_error(m.str());
    }
  return p;
}

std::optional<double> checked_time(std::optional<double> t) {
  if (t && !std::isfinite(*t))
    throw py::value_error("t = " + std::to_string(*t) + " is out of range: expected a finite time (s), or None");
  return t;
}

py::dict inputs_dict(const PlantSchema& sch, const Signals& s, const Inputs& in) {
  py::dict d;
  for (size_t i = 0; i < sch.inputs.size(); ++i) d[sch.inputs[i].name] = in[static_cast<int>(i)];
  d[sch.estimate] = in.estimate;
  for (size_t i = 0; i < sch.signals.size(); ++i) d[sch.signals[i].name] = s[static_cast<int>(i)];
  return d;
}

/// A plant's schema as Python data: measurements (name, unit, description, oracle), inputs (name,
/// unit, description, limit), disturbance channels, record fields and their groups, the estimate's name
/// and its laws.
py::dict schema_dict(const PlantInfo& p) {
  const PlantSchema& sch = p.schema();
  py::list signals, inputs, channels, records, laws;
  for (const SignalInfo& i : sch.signals) signals.append(py::make_tuple(i.name, i.unit, i.description, i.oracle));
  for (const InputInfo& i : sch.inputs)
    inputs.append(py::make_tuple(i.name, i.unit, i.description, i.limit == Limit::Torque ? "tau_max" : "f_max"));
  for (const ChannelInfo& c : sch.channels) channels.append(py::make_tuple(c.name, c.unit, c.integral));
  for (const RecordFieldInfo& f : sch.records) records.append(py::make_tuple(f.name, f.width, f.scalar, f.unit, f.description));
  for (const LawInfo& law : law_registry())
    if (law.supports(p.name)) laws.append(py::make_tuple(law.name, law.description, law_reads_oracle(law.name, p.name)));
  py::dict d;
  d["name"] = p.name;
  d["description"] = p.description;
  d["measurements"] = py::tuple(signals);
  d["inputs"] = py::tuple(inputs);
  d["channels"] = py::tuple(channels);
  d["records"] = py::tuple(records);
  py::dict groups;
  for (const auto& [name, members] : sch.record_groups) groups[py::str(name)] = py::tuple(py::cast(members));
  d["record_groups"] = groups;
  d["estimate"] = sch.estimate;
  d["controllers"] = py::tuple(laws);
  d["default_law"] = p.default_law;
  d["defaults"] = config_to_dict(p.defaults());
  py::dict cases;
  for (const auto& [name, make] : p.cases) cases[py::str(name)] = config_to_dict(make());
  d["cases"] = cases;
  return d;
}

// ------------------------------------------------------------------------------------------- the GIL
// At interpreter exit, a thread that tries to take the GIL is ended by pthread_exit, whose forced
// unwinding through py::gil_scoped_release's destructor (which takes the GIL again) aborts the process.
// These guards park such a thread instead (the process is exiting; it never runs Python again).
bool finalizing() {
#if PY_VERSION_HEX >= 0x030D0000
  return Py_IsFinalizing() != 0;
#else
  return _Py_IsFinalizing() != 0;
#endif
}

unsigned long main_thread_ident = 0;  // set at import: finalization runs on the main thread

/// A thread other than the main one, without the GIL, in a finalizing interpreter: it must not run
/// Python again (taking the GIL would end it by pthread_exit).
// How many ReleaseGil scopes of this thread are open and not re-entered by an AcquireGil: > 0 means
// this thread gave the GIL up and does not hold it.
thread_local int gil_released = 0;

bool must_not_take_gil() {
  return gil_released > 0 && finalizing() && PyThread_get_thread_ident() != main_thread_ident;
}

[[noreturn]] void park_forever() {
  for (;;) std::this_thread::sleep_for(std::chrono::hours(1));
}

/// Releases the GIL for its scope, like py::gil_scoped_release, but never takes it back from a
/// finalizing interpreter.
class ReleaseGil {
 public:
  ReleaseGil() : state_(PyEval_SaveThread()) { ++gil_released; }
  ~ReleaseGil() {
    if (finalizing() && PyThread_get_thread_ident() != main_thread_ident) park_forever();
    PyEval_RestoreThread(state_);
    --gil_released;
  }
  ReleaseGil(const ReleaseGil&) = delete;
  ReleaseGil& operator=(const ReleaseGil&) = delete;

 private:
  PyThreadState* state_;
};

struct NotFinalizing {
  NotFinalizing() {
    if (must_not_take_gil()) park_forever();
  }
};
/// Takes the GIL for its scope (from a thread that released it), unless the interpreter is finalizing.
struct AcquireGil : NotFinalizing {
  py::gil_scoped_acquire gil;
  struct Held {
    bool released = gil_released > 0;
    Held() { if (released) --gil_released; }
    ~Held() { if (released) ++gil_released; }
  } held;
};

/// A Python exception that ended a run keeps what was recorded (partial_results, converted to Results
/// by flexarm.Simulator) and the simulator's time at that moment.
void keep_partial(py::error_already_set& e, py::dict partial, const Simulator& s) {
  try {
    py::object exc = e.value();
    exc.attr("partial_results") = std::move(partial);
    exc.attr("partial_results_time") = s.time();
  } catch (py::error_already_set&) {  // an exception type without attributes: nothing to keep
  }
}

RunHooks python_hooks(const py::object& progress) {
  RunHooks hooks;
  hooks.interrupted = [] {
    AcquireGil gil;
    return PyErr_CheckSignals() != 0;  // Ctrl-C: KeyboardInterrupt is now pending
  };
  if (!progress.is_none())
    hooks.progress = [progress](double fraction) {
      AcquireGil gil;
      progress(fraction);
    };
  return hooks;
}

// ------------------------------------------------------------------------------- laws from Python
constexpr int kMaxLawState = 1000;  // the largest state of a law from outside (flexarm.controllers)

/// A controller that holds Python objects: the garbage collector sees them through the Simulator
/// (tp_traverse), so that a law holding its own Simulator is collected.
struct PyOwned {
  virtual ~PyOwned() = default;
  virtual int traverse(visitproc visit, void* arg) const = 0;
  virtual void clear() = 0;
};

// A controller written in Python (flexarm.controllers.Controller). It is called from the C++ loop and
// takes the GIL for every call: correct, and slower than the built-in laws.
//   adapter.state_size (int), adapter.initial_state() -> sequence, and
//   adapter._compute_raw(m, x) -> (the plant's inputs..., the estimate, dx or None), where m and x are
//   read-only numpy arrays refilled before each call (m: the plant's published measurements, in the
//   order of its schema; the two-link arm's: tau1, tau2, f1, f2, a_hat, dx).
class PyController final : public Controller, public PyOwned {
 public:
  PyController(py::object adapter, int measurements, int inputs)
      : adapter_(std::move(adapter)), nm_(measurements), ni_(inputs) {
    const py::object size = adapter_.attr("state_size");
    PyObject* index = py::isinstance<py::bool_>(size) ? nullptr : PyNumber_Index(size.ptr());  // int, numpy ints
    if (!index) {
      PyErr_Clear();
      throw py::type_error("controller.state_size = " + std::string(py::repr(size)) +
                           " has the wrong type: expected an int >= 0");
    }
    const py::int_ value = py::reinterpret_steal<py::int_>(index);
    const long long n = value > py::int_(kMaxLawState) ? kMaxLawState + 1LL : value.cast<long long>();
    if (n < 0 || n > kMaxLawState)
      throw py::value_error("controller.state_size = " + std::string(py::str(value)) + " is out of range: expected 0 to " +
                            std::to_string(kMaxLawState));
    nc_ = static_cast<int>(n);
    name_ = py::str(py::type::of(adapter_).attr("__name__")).cast<std::string>();
    m_ = py::array_t<double>(nm_);
    x_ = py::array_t<double>(nc_);
    // the law gets read-only arrays: a kept reference cannot be written into the simulator's buffers
    m_.attr("flags").attr("writeable") = false;
    x_.attr("flags").attr("writeable") = false;
    compute_ = adapter_.attr("_compute_raw");
    reads_oracle_ = py::bool_(adapter_.attr("uses_oracle"));
  }
  bool reads_oracle() const override { return reads_oracle_; }
  ~PyController() override {
    AcquireGil gil;  // the Python objects die with the GIL held
    clear();
  }
  int traverse(visitproc visit, void* arg) const override {
    Py_VISIT(adapter_.ptr());
    Py_VISIT(compute_.ptr());
    return 0;
  }
  void clear() override {  // with the GIL held; allocates nothing
    compute_.release().dec_ref();
    adapter_.release().dec_ref();
    m_.release().dec_ref();
    x_.release().dec_ref();
  }
  std::string name() const override { return name_; }
  int state_size() const override { return nc_; }
  bool thread_safe() const override { return false; }
  void initial_state(double* xc) const override {
    AcquireGil gil;
    const py::object x0obj = adapter_.attr("initial_state")();
    const auto x0 = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(x0obj);
    if (!x0 || x0.ndim() != 1)
      throw py::value_error("controller.initial_state() returned " + std::string(py::repr(x0obj)) +
                            ": expected a 1-d sequence of state_size = " + std::to_string(nc_) + " numbers");
    if (x0.shape(0) != nc_)
      throw py::value_error("controller.initial_state() returned " + std::to_string(x0.shape(0)) +
                            " values, expected state_size = " + std::to_string(nc_));
    std::copy(x0.data(), x0.data() + nc_, xc);
  }
  Inputs compute(const Signals& s, const double* xc, double* dxc) const override {
    AcquireGil gil;
    if (!compute_ || !m_ || !x_) throw std::runtime_error("the Python controller was cleared by the garbage collector");
    std::copy(s.v, s.v + nm_, static_cast<double*>(m_.request().ptr));
    std::copy(xc, xc + nc_, static_cast<double*>(x_.request().ptr));
    const py::object res = compute_(m_, x_);
    if (!py::isinstance<py::tuple>(res) || static_cast<int>(py::len(res)) != ni_ + 2)
      throw py::value_error("controller._compute_raw must return " + std::to_string(ni_ + 2) + " values");
    const py::tuple out = res;
    Inputs in;
    for (int i = 0; i < ni_; ++i) in[i] = out[i].cast<double>();
    in.estimate = out[ni_].cast<double>();
    if (nc_ > 0) {
      const auto dx = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(out[ni_ + 1]);
      if (!dx || dx.ndim() != 1)
        throw py::value_error("controller state rate dx = " + std::string(py::repr(out[ni_ + 1])) + " is not valid: expected " +
                              "a 1-d array of state_size = " + std::to_string(nc_) + " numbers");
      if (dx.shape(0) != nc_)
        throw py::value_error("controller state rate has " + std::to_string(dx.shape(0)) + " entries, expected " +
                              std::to_string(nc_));
      std::copy(dx.data(), dx.data() + nc_, dxc);
    }
    return in;
  }

 private:
  py::object adapter_, compute_;
  mutable py::array_t<double> m_, x_;
  std::string name_;
  int nm_, ni_;
  int nc_ = 0;
  bool reads_oracle_ = false;
};

// A compiled law (flexarm.controllers.CompiledController): a C function pointer called without the
// GIL; the Python object that owns the machine code is kept alive (and seen by the collector).
class PyCompiledLaw final : public CompiledLaw, public PyOwned {
 public:
  PyCompiledLaw(py::object owner, std::string name, CompiledLawFn fn, std::vector<double> x0, std::vector<double> p,
                int measurements, int inputs, bool reads_oracle)
      : CompiledLaw(std::move(name), fn, std::move(x0), std::move(p), measurements, inputs, reads_oracle),
        owner_(std::move(owner)) {}
  ~PyCompiledLaw() override {
    AcquireGil gil;
    clear();
  }
  int traverse(visitproc visit, void* arg) const override {
    Py_VISIT(owner_.ptr());
    return 0;
  }
  void clear() override { owner_.release().dec_ref(); }
  Inputs compute(const Signals& m, const double* xc, double* dxc) const override {
    if (!owner_) throw std::runtime_error("the compiled controller was cleared by the garbage collector");
    return CompiledLaw::compute(m, xc, dxc);
  }

 private:
  py::object owner_;
};

std::vector<double> double_vector(const py::handle& v, const char* what) {
  const auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(v);
  if (!a || a.ndim() != 1) throw py::value_error(std::string(what) + " must be a 1-d sequence of numbers");
  return std::vector<double>(a.data(), a.data() + a.shape(0));
}

std::unique_ptr<Controller> controller_from_python(const py::object& c, const PlantSchema& plant) {
  const int nm = static_cast<int>(plant.signals.size()), ni = static_cast<int>(plant.inputs.size());
  // a flexarm.controllers.CompiledController gives _compiled_law() -> (address, name, x0, params);
  // anything else is a Python law (an address is trusted from that class only)
  const py::object compiled = py::module_::import("flexarm.controllers").attr("CompiledController");
  if (py::isinstance(c, compiled)) {
    const py::tuple spec = c.attr("_compiled_law")();
    const auto address = spec[0].cast<std::uintptr_t>();
    auto fn = reinterpret_cast<CompiledLawFn>(address);
    return std::make_unique<PyCompiledLaw>(c, spec[1].cast<std::string>(), fn, double_vector(spec[2], "initial_state"),
                                           double_vector(spec[3], "params"), nm, ni, py::bool_(c.attr("uses_oracle")));
  }
  return std::make_unique<PyController>(c, nm, ni);
}

int simulator_traverse(PyObject* self, visitproc visit, void* arg) {
#if PY_VERSION_HEX >= 0x03090000
  Py_VISIT(Py_TYPE(self));
#endif
  if (!py::detail::is_holder_constructed(self)) return 0;
  const auto& sim = py::cast<const Simulator&>(py::handle(self));
  if (const auto* owned = dynamic_cast<const PyOwned*>(&sim.system().controller())) return owned->traverse(visit, arg);
  return 0;
}

int simulator_clear(PyObject* self) {
  if (!py::detail::is_holder_constructed(self)) return 0;
  auto& sim = py::cast<Simulator&>(py::handle(self));
  if (auto* owned = dynamic_cast<PyOwned*>(const_cast<Controller*>(&sim.system().controller()))) owned->clear();
  return 0;
}

Inputs inputs_from(const py::handle& u, const PlantSchema& plant) {
  const auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(u);
  const int ni = static_cast<int>(plant.inputs.size());
  if (!a || a.ndim() != 1 || a.shape(0) != ni) {
    std::string names;
    for (size_t i = 0; i < plant.inputs.size(); ++i) {  // "tau1, tau2 in N m, f1, f2 in N"
      const InputInfo& in = plant.inputs[i];
      names += (names.empty() ? "" : ", ") + std::string(in.name);
      if (i + 1 == plant.inputs.size() || std::string(plant.inputs[i + 1].unit) != in.unit) names += std::string(" in ") + in.unit;
    }
    throw py::value_error("inputs = " + std::string(py::repr(u)) + " is not valid: expected " + std::to_string(ni) +
                          " numbers (" + names + ")");
  }
  Inputs in;
  for (int i = 0; i < ni; ++i) in[i] = a.data()[i];
  return in;
}

/// The size of a named block of the simulator's state (a grid's cells), or an AttributeError.
int block_size(const Simulator& s, const char* name) {
  for (const StateBlock& b : s.plant().blocks())
    if (b.name == name) return b.size;
  throw py::attribute_error(std::string("the plant '") + s.plant().kind() + "' has no state block '" + name + "'");
}

std::vector<double> grid_of(const Simulator& s, const char* name) {
  for (auto& [n, x] : s.plant().grids())
    if (n == name) return x;
  throw py::attribute_error(std::string("the plant '") + s.plant().kind() + "' has no grid '" + name + "'");
}


// ------------------------------------------------------------------------------ the batch of envs
// The batch with the Python objects it points into: its members' simulators (kept alive while they are
// members) and the caller-owned output arrays it writes (bound once, written by every call).
struct PyEnvBatch {
  EnvBatch batch;
  std::vector<py::object> sims;
  std::vector<py::array> arrays;  // obs, reward, terminated, truncated, inputs, action, cost, time, steps
  EnvOutputs out;
  PyEnvBatch(EnvSpec spec, int n, int threads) : batch(std::move(spec), n, threads), sims(static_cast<size_t>(n)) {}
};

/// A class the garbage collector sees into: its objects' references (traverse) and how to drop them (clear).
py::custom_type_setup collected(traverseproc traverse, inquiry clear) {
  return py::custom_type_setup([traverse, clear](PyHeapTypeObject* heap_type) {
    auto* type = &heap_type->ht_type;
    type->tp_flags |= Py_TPFLAGS_HAVE_GC;
    type->tp_traverse = traverse;
    type->tp_clear = clear;
  });
}

/// The garbage collector sees the members' simulators and the bound arrays through the batch, so that
/// a law that refers back to its environment is collected (and the batch's threads with it).
int env_batch_traverse(PyObject* self, visitproc visit, void* arg) {
#if PY_VERSION_HEX >= 0x03090000
  Py_VISIT(Py_TYPE(self));
#endif
  if (!py::detail::is_holder_constructed(self)) return 0;
  const auto& b = py::cast<const PyEnvBatch&>(py::handle(self));
  for (const py::object& o : b.sims) Py_VISIT(o.ptr());
  for (const py::array& a : b.arrays) Py_VISIT(a.ptr());
  return 0;
}

int env_batch_clear(PyObject* self) {
  if (!py::detail::is_holder_constructed(self)) return 0;
  auto& b = py::cast<PyEnvBatch&>(py::handle(self));
  if (b.batch.busy()) return 0;  // never under a running call
  for (int i = 0; i < b.batch.size(); ++i) b.batch.forget_member(i);
  for (py::object& o : b.sims) o = py::object();
  b.arrays.clear();
  b.out = EnvOutputs{};
  return 0;
}

std::vector<int> indices(const py::dict& d, const char* key) {
  std::vector<int> v;
  for (const auto& e : d[key].cast<py::sequence>()) v.push_back(e.cast<int>());
  return v;
}

EnvSpec env_spec_from(const py::dict& d) {
  EnvSpec s;
  s.substeps = d["substeps"].cast<long>();
  s.scale = d["scale"].cast<std::vector<double>>();
  const std::string mode = d["mode"].cast<std::string>();
  if (mode == "replace") s.mode = External::Replace;
  else if (mode == "add") s.mode = External::Add;
  else throw py::value_error("mode = '" + mode + "' is not valid: expected 'replace' or 'add'");
  s.observed = indices(d, "observed");
  s.errors = indices(d, "errors");
  s.tips = indices(d, "tips");
  s.w_e = d["w_e"].cast<double>();
  s.w_v = d["w_v"].cast<double>();
  s.w_u = d["w_u"].cast<double>();
  s.control_period = d["control_period"].cast<double>();
  s.penalty = d["penalty"].cast<double>();
  s.max_steps = d["max_steps"].cast<long>();
  return s;
}

/// An output array of the batch: C-contiguous, writeable, of the given dtype and shape.
template <class T>
T* output(const py::array& a, const char* name, std::vector<py::ssize_t> shape) {
  if (!a.dtype().is(py::dtype::of<T>()))
    throw py::type_error(std::string("output ") + name + " has dtype " + std::string(py::str(a.dtype())) + ", expected " +
                         std::string(py::str(py::dtype::of<T>())));
  if (!(a.flags() & py::array::c_style) || !a.writeable())
    throw py::value_error(std::string("output ") + name + " must be a writeable C-contiguous array");
  bool ok = a.ndim() == static_cast<py::ssize_t>(shape.size());
  for (size_t k = 0; ok && k < shape.size(); ++k) ok = a.shape(static_cast<py::ssize_t>(k)) == shape[k];
  if (!ok) throw py::value_error(std::string("output ") + name + " has the wrong shape");
  return static_cast<T*>(const_cast<void*>(a.data()));
}

}  // namespace

PYBIND11_MODULE(_core, m) {
  m.doc() = "flexarm compiled core: finite-difference model, controllers and integrators (no Python inside)";
  m.attr("BLOWUP_LIMIT") = kBlowUpLimit;
  m.attr("SCALED_NEWTON") = TrapezoidalIntegrator::kScaledNewton;
  main_thread_ident = py::module_::import("threading").attr("main_thread")().attr("ident").cast<unsigned long>();
  m.def("default_config", [] { return config_to_dict(Config::paper()); }, "The core's defaults (nominal case) as a dict.");
  // the schema, owned by the core's plants: measurements, inputs, record fields, laws (the module's
  // MEASUREMENTS, RECORD_FIELDS and CONTROLLERS are the default plant's, the paper's two-link arm)
  {
    py::dict plants;
    for (const PlantInfo& p : plant_registry()) plants[p.name.c_str()] = schema_dict(p);
    m.attr("PLANTS") = plants;
    const py::dict first = plants[plant_registry().front().name.c_str()];
    py::list names;
    for (const auto& mi : first["measurements"].cast<py::tuple>()) names.append(mi.cast<py::tuple>()[0]);
    m.attr("MEASUREMENTS") = py::tuple(names);
    m.attr("MEASUREMENT_INFO") = first["measurements"];
    m.attr("RECORD_FIELDS") = first["records"];
    m.attr("CONTROLLERS") = first["controllers"];
  }
  m.attr("MAX_LAW_STATE") = kMaxLawState;
  m.def("step_test_cache", [] {
          const auto [hits, entries] = step_test_cache_info();
          py::dict d;
          d["hits"] = hits;
          d["entries"] = entries;
          return d;
        },
        "The explicit step test's cache: constructions that reused a verdict 'stable' (hits) and the\n"
        "configurations held (entries). The key is every field but the time section's other than dt and\n"
        "the integrator; simulators of a law given from outside always test.");
  m.def("record_row_bytes", [](const py::dict& d) { return record_row_bytes(config_from_dict(d)); },
        py::arg("config"), "Bytes of one record row of a configuration's plant, grid, built-in law and time.record.");
  m.def("recorded_fields", [](const py::dict& d) {
          const Config c = config_from_dict(d);
          const std::vector<bool> kept = recorded_fields(c);
          const std::vector<RecordFieldInfo>& fields = plant_of(c).schema().records;
          py::list names;
          for (size_t k = 0; k < fields.size(); ++k)
            if (kept[k]) names.append(fields[k].name);
          return py::tuple(names);
        }, py::arg("config"),
        "The record fields a configuration's time.record keeps, in the plant's order (t always first).");
  m.def("controller_state_size", [](const py::dict& d) {
          const Config c = config_from_dict(d);
          return law_state_size(c);
        }, "State size of the built-in law that a configuration names.");
  m.def("comparison_config", [] { return config_to_dict(plant_case("two_link", "comparison")); });
  m.def("plant_schema", [](const std::string& kind) {
          const PlantInfo* p = find_plant(kind);
          if (!p) throw py::value_error("plant.kind = '" + kind + "' is not valid: expected one of " + plant_names_quoted());
          return schema_dict(*p);
        }, py::arg("kind"), "A plant's schema: measurements, inputs, disturbance channels, record fields, laws.");
  m.def("rbf_basis", [](const std::vector<std::vector<double>>& centers, const std::vector<double>& sigma,
                        const std::vector<double>& p) {
          const RbfNetwork net(centers, sigma);
          if (static_cast<int>(p.size()) != net.inputs())
            throw py::value_error("expected an input of " + std::to_string(net.inputs()) + " entries");
          std::vector<double> phi(net.neurons());
          net.basis(p.data(), phi.data());
          return phi;
        }, py::arg("centers"), py::arg("sigma"), py::arg("p"), "Gaussian basis Phi(p) of (35)-(36).");
  m.def("validate_config", [](const py::dict& d) { return config_to_dict(config_from_dict(d)); },
        "Validate a nested config dict in the core; returns the full dict (defaults filled in).");

  py::class_<Simulator>(m, "Simulator", collected(simulator_traverse, simulator_clear),
                        "C++ simulator of one configuration (see flexarm.Simulator).")
      .def(py::init([](const py::dict& cfg, bool check_stability, const std::string& solver, py::object controller) {
             NewtonSolver ns = NewtonSolver::Bordered;
             if (solver == "sparselu") ns = NewtonSolver::SparseLU;
             else if (solver == "dense") ns = NewtonSolver::Dense;
             else if (solver != "bordered")
               throw py::value_error("solver = '" + solver +
                                     "' is not valid: expected 'bordered', 'sparselu' or 'dense'");
             const Config c = config_from_dict(cfg);
             std::unique_ptr<Controller> law;
             if (!controller.is_none()) law = controller_from_python(controller, plant_of(c).schema());
             ReleaseGil nogil;  // the set-up (sparsity probe, explicit stability test) runs without the GIL
             if (!law) return std::make_unique<Simulator>(c, check_stability, ns);
             return std::make_unique<Simulator>(c, std::move(law), check_stability, ns);
           }),
           py::arg("config"), py::arg("check_stability") = true, py::arg("solver") = "bordered",
           py::arg("controller") = py::none())
      .def_property_readonly("config", [](const Simulator& s) { return config_to_dict(s.config()); })
      .def_property("time", &Simulator::time, [](Simulator& s, double t) {
             if (!std::isfinite(t)) throw py::value_error("time = " + std::to_string(t) + " is out of range: expected a finite number (s)");
             s.set_time(t);
           }, "simulated time (s)")
      .def_property_readonly("steps", &Simulator::steps)
      .def_property_readonly("n_state", [](const Simulator& s) { return s.layout().n; })
      .def_property_readonly("plant_kind", [](const Simulator& s) { return std::string(s.plant().kind()); })
      .def_property_readonly("N1", [](const Simulator& s) { return block_size(s, "u1"); })
      .def_property_readonly("N2", [](const Simulator& s) { return block_size(s, "u2"); })
      .def_property_readonly("controller_name", [](const Simulator& s) { return s.system().controller().name(); })
      .def_property_readonly("thread_safe", [](const Simulator& s) { return s.system().controller().thread_safe(); },
                             "whether the law runs without the GIL (built-in and compiled laws)")
      .def_property_readonly("busy", &Simulator::busy)
      .def_property_readonly("layout", [](const Simulator& s) {
        py::dict d;
        for (const StateBlock& b : s.plant().blocks()) d[b.name.c_str()] = py::slice(b.start, b.start + b.size, 1);
        return d;
      })
      .def_property_readonly("state", [](py::object self) {
        Simulator& s = self.cast<Simulator&>();
        return py::array_t<double>({static_cast<py::ssize_t>(s.state().size())}, {static_cast<py::ssize_t>(sizeof(double))},
                                   s.state().data(), self);
      }, "the state vector: a view into the simulator's memory (writes change the simulation)")
      .def("set_state", [](Simulator& s, const Array& y, std::optional<double> t) {
             s.set_state(checked_state(s, y), checked_time(t));
           }, py::arg("y"), py::arg("time") = py::none(), "Overwrite the state (and the time), unless busy.")
      .def("component_name", [](const Simulator& s, int i) { return s.plant().component_name(i); })
      .def("hold", [](Simulator& s, const py::object& u, const std::string& mode) {
             if (u.is_none()) {
               s.hold(External::None, Inputs{});
               return;
             }
             External e;
             if (mode == "replace") e = External::Replace;
             else if (mode == "add") e = External::Add;
             else throw py::value_error("mode = '" + mode + "' is not valid: expected 'replace' or 'add'");
             s.hold(e, inputs_from(u, s.plant().schema()));
           }, py::arg("inputs"), py::arg("mode") = "replace",
           "Hold inputs (tau1, tau2, f1, f2) from now on (None releases them): 'replace' the law's, or 'add' to them.")
      .def_property_readonly("held", [](const Simulator& s) -> py::object {
        const ControlData& d = s.system().data().control;
        if (d.external == External::None) return py::none();
        py::list u;
        for (size_t i = 0; i < s.plant().schema().inputs.size(); ++i) u.append(d.ext[static_cast<int>(i)]);
        return py::make_tuple(py::tuple(u), d.external == External::Replace ? "replace" : "add");
      })
      // step and run hold a reference to the Python object for the whole call (an argument of type
      // py::object), so that a simulator still running in a daemon thread is never freed under it
      // when the interpreter clears that thread's frames at exit
      .def("step", [](py::object self, long n) {
             Simulator& s = self.cast<Simulator&>();
             if (n < 0) throw py::value_error("n = " + std::to_string(n) + " is out of range: expected n >= 0");
             const RunHooks hooks = python_hooks(py::none());
             try {
               ReleaseGil release;
               s.step(n, hooks);
             } catch (const Interrupted&) {
               throw py::error_already_set();
             } catch (const NumericalInstability& e) {
               raise_instability(e, py::none());
             }
           }, py::arg("n") = 1)
      .def("run", [](py::object self, std::optional<double> duration, py::object progress) {
             Simulator& s = self.cast<Simulator&>();
             if (duration) s.steps_for(*duration);  // a bad duration is refused before anything else
             Recording rec;
             const RunHooks hooks = python_hooks(progress);
             const auto t0 = std::chrono::steady_clock::now();
             try {
               ReleaseGil release;
               // default: run to the configured duration (what is left of it when the run starts)
               s.run_into(duration, rec, hooks);
             } catch (const Interrupted&) {
               py::error_already_set e;  // the pending KeyboardInterrupt
               keep_partial(e, recording_to_dict(std::move(rec)), s);
               throw e;
             } catch (py::error_already_set& e) {  // raised by a Python law or the progress callback
               keep_partial(e, recording_to_dict(std::move(rec)), s);
               throw;
             } catch (const NumericalInstability& e) {
               raise_instability(e, recording_to_dict(std::move(rec)));
             }
             const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
             py::dict out = recording_to_dict(std::move(rec));
             out["wall_time"] = wall;
             return out;
           }, py::arg("duration") = py::none(), py::arg("progress") = py::none(),
           "Run `duration` more seconds (default: up to the configured time.duration) with the GIL released;\n"
           "returns the recorded arrays.")
      .def("rhs", [](Simulator& s, const Array& y, std::optional<double> t) {
        const double* p = checked_state(s, y);
        std::vector<double> out(s.layout().n);
        s.rhs(checked_time(t), p, out.data());
        return adopt(std::move(out), {s.layout().n});
      }, py::arg("y"), py::arg("t") = py::none())
      .def("inputs", [](Simulator& s, const Array& y, std::optional<double> t) {
        Signals sig;
        const Inputs in = s.inputs(checked_time(t), checked_state(s, y), sig);
        return inputs_dict(s.plant().schema(), sig, in);
      }, py::arg("y"), py::arg("t") = py::none())
      .def("measurements", [](Simulator& s, const Array& y, std::optional<double> t) {
        Signals sig;
        s.measure(checked_time(t), checked_state(s, y), sig);
        const int nm = static_cast<int>(s.plant().schema().signals.size());
        std::vector<double> out(sig.v, sig.v + nm);
        return adopt(std::move(out), {nm});
      }, py::arg("y"), py::arg("t") = py::none(), "The measurement vector (order of MEASUREMENTS) at state y.")
      .def("lyapunov", [](Simulator& s, const Array& y, std::optional<double> t) {
        return s.lyapunov(checked_time(t), checked_state(s, y));
      }, py::arg("y"), py::arg("t") = py::none())
      .def("jacobian", [](Simulator& s, const Array& y, std::optional<double> t) {
        const Eigen::Map<const Eigen::VectorXd> v(checked_finite_state(s, y), s.layout().n);
        const Eigen::MatrixXd J = s.jacobian(checked_time(t), v);
        std::vector<double> out(J.size());
        Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(out.data(), J.rows(), J.cols()) = J;
        return adopt(std::move(out), {J.rows(), J.cols()});
      }, py::arg("y"), py::arg("t") = py::none())
      .def("eigenvalues", [](Simulator& s, const Array& y, std::optional<double> t) {
        const Eigen::Map<const Eigen::VectorXd> v(checked_finite_state(s, y), s.layout().n);
        const std::optional<double> at = checked_time(t);
        const int n = s.layout().n;
        Eigen::VectorXcd lam = Eigen::VectorXcd::Constant(n, std::numeric_limits<double>::quiet_NaN());
        {
          std::optional<ReleaseGil> nogil;  // a Python law takes the GIL for its own calls
          if (s.system().controller().thread_safe()) nogil.emplace();
          try {
            const Eigen::MatrixXd J = s.jacobian(at, v);
            if (J.allFinite()) {
              const Eigen::EigenSolver<Eigen::MatrixXd> es(J, false);
              if (es.info() == Eigen::Success) lam = es.eigenvalues();
            }
          } catch (const ControllerOutputError&) {  // a law that fails there: no eigenvalues (NaN)
          } catch (const NumericalInstability&) {
          }
        }
        py::array_t<std::complex<double>> out(n);
        for (int i = 0; i < n; ++i) out.mutable_at(i) = lam[i];
        return out;
      }, py::arg("y"), py::arg("t") = py::none(),
      "The eigenvalues of the exact Jacobian dF/dy at (t, y) (Eigen's real Schur form; NaN where F is not\n"
      "finite, the law's outputs are not, or the eigen-solver does not converge).")
      .def("linear_parts", [](Simulator& s, const Array& y, std::optional<double> t) {
        const Eigen::Map<const Eigen::VectorXd> v(checked_finite_state(s, y), s.layout().n);
        const Simulator::LinearParts m = s.linear_parts(checked_time(t), v);
        auto array = [](const Eigen::MatrixXd& M) {
          std::vector<double> out(M.size());
          Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(out.data(), M.rows(), M.cols()) = M;
          return adopt(std::move(out), {M.rows(), M.cols()});
        };
        py::dict d;
        d["A"] = array(m.A);
        d["B"] = array(m.B);
        d["Bd"] = array(m.Bd);
        d["C"] = array(m.C);
        return d;
      }, py::arg("y"), py::arg("t") = py::none(),
      "The exact linear model at (t, y) with the inputs as held now: A = dF/dy, B = dF/du, Bd = dF/dd\n"
      "(unit constant loads since t = 0), C = d(measurements)/dy; from the core's analytic tangents.")
      .def("stability_limit", [](Simulator& s, const std::string& method) {
             StabilityMethod m = StabilityMethod::Auto;
             if (method == "dense") m = StabilityMethod::Dense;
             else if (method == "structured") m = StabilityMethod::Structured;
             else if (method != "auto")
               throw py::value_error("method = '" + method + "' is not valid: expected 'auto', 'dense' or 'structured'");
             ReleaseGil nogil;  // a law from Python takes the GIL for its own calls
             return s.stability_limit(m);
           }, py::arg("method") = "auto",
           "Explicit scheme's stability limit (s), linearised at the configured initial state. method:\n"
           "'auto' (dense up to 400 states, else the border block and the stencil bound), 'dense' or\n"
           "'structured' (docs/model.md §6).")
      .def("newton_stats", [](const Simulator& s) {
        const NewtonStats& st = s.newton_stats();
        py::dict d;
        d["newton_iterations"] = st.iterations; d["jacobian_updates"] = st.jacobian_updates;
        d["max_newton_iterations"] = st.max_iterations; d["newton_retries"] = st.retries;
        d["factorizations"] = st.factorizations;
        d["accepted_steps"] = st.accepted; d["rejected_steps"] = st.rejected;
        if (st.rhs >= 0) d["rhs_evaluations"] = st.rhs;
        if (const ErrorControlledIntegrator* a = s.adaptive()) {
          d["smallest_step"] = a->smallest_step();
          d["largest_step"] = a->largest_step();
        }
        return d;
      }, "Counters of the integrator: Newton iterations, Jacobian updates and factorisations, the most\n"
         "iterations in one step (adaptive: one stage), restarts with a fresh Jacobian, accepted and\n"
         "rejected steps (fixed-step schemes: every step is accepted).")
      .def("step_history", [](const Simulator& s) {
        const ErrorControlledIntegrator* a = s.adaptive();
        const size_t m = a ? static_cast<size_t>(a->history_size()) : 0;
        py::array_t<double> out({static_cast<py::ssize_t>(m), static_cast<py::ssize_t>(2)});
        auto v = out.mutable_unchecked<2>();
        for (size_t i = 0; i < m; ++i) {
          v(i, 0) = a->step_ends()[i];
          v(i, 1) = a->step_sizes()[i];
        }
        return out;
      }, "Accepted steps of the adaptive integrator, shape (entries, 2): the end time of each step (s) and\n"
         "its size (s), every history_stride()-th step (1 until 16384 entries fill the history, then\n"
         "doubling); empty for the fixed-step schemes.")
      .def("history_stride", [](const Simulator& s) { return s.adaptive() ? s.adaptive()->history_stride() : 1L; },
           "Every how many accepted steps step_history() keeps one.")
      .def("grid", [](const Simulator& s, const std::string& name) { return grid_of(s, name.c_str()); }, py::arg("name"),
           "The node positions of the plant's grid `name` (m): 'x1', 'x2' (two_link), 'x' (single_link).")
      .def_property_readonly("grid_names", [](const Simulator& s) {
             py::list names;
             for (auto& [n, x] : s.plant().grids()) names.append(n);
             return names;
           }, "The names of the plant's grids.")
      .def_property_readonly("x1", [](const Simulator& s) { return grid_of(s, "x1"); })
      .def_property_readonly("x2", [](const Simulator& s) { return grid_of(s, "x2"); });

  py::class_<PyEnvBatch>(m, "EnvBatch", collected(env_batch_traverse, env_batch_clear),
                         "N closed loops stepped as environments by one call over a pool of threads (flexarm.envs).")
      .def(py::init([](const py::dict& spec, int n, int threads) {
             return std::make_unique<PyEnvBatch>(env_spec_from(spec), n, threads);
           }),
           py::arg("spec"), py::arg("n"), py::arg("threads") = 1)
      .def_property_readonly("size", [](const PyEnvBatch& b) { return b.batch.size(); })
      .def_property_readonly("threads", [](const PyEnvBatch& b) { return b.batch.threads(); })
      .def_property_readonly("busy", [](const PyEnvBatch& b) { return b.batch.busy(); },
                             "whether a call (step, reset_member) is under way")
      .def("set_outputs", [](PyEnvBatch& b, py::array obs, py::array reward, py::array terminated, py::array truncated,
                             py::array inputs, py::array action, py::array cost, py::array time, py::array steps) {
             if (b.batch.busy()) throw EnvBatchBusy();
             const py::ssize_t n = b.batch.size(), no = b.batch.n_obs(), ni = b.batch.n_inputs();
             EnvOutputs o;
             o.obs = output<double>(obs, "obs", {n, no});
             o.reward = output<double>(reward, "reward", {n});
             o.terminated = reinterpret_cast<std::uint8_t*>(output<bool>(terminated, "terminated", {n}));
             o.truncated = reinterpret_cast<std::uint8_t*>(output<bool>(truncated, "truncated", {n}));
             o.inputs = output<double>(inputs, "inputs", {n, ni});
             o.action = output<double>(action, "action", {n, ni});
             o.cost = output<double>(cost, "cost", {n, 3});
             o.time = output<double>(time, "time", {n});
             o.steps = output<std::int64_t>(steps, "steps", {n});
             b.arrays = {obs, reward, terminated, truncated, inputs, action, cost, time, steps};
             b.out = o;
           },
           py::arg("obs"), py::arg("reward"), py::arg("terminated"), py::arg("truncated"), py::arg("inputs"),
           py::arg("action"), py::arg("cost"), py::arg("time"), py::arg("steps"),
           "Bind the arrays every call writes, one row per member.")
      .def("reset_member", [](PyEnvBatch& b, int i, py::object sim, long periods) {
             if (b.arrays.empty()) throw py::value_error("set_outputs() first");
             Simulator* s = sim.cast<Simulator*>();
             b.batch.reset_member(i, s, b.out, periods);
             b.sims[static_cast<size_t>(i)] = std::move(sim);
           }, py::arg("i"), py::arg("simulator"), py::arg("periods") = 0,
           "Start member i's episode on a core Simulator at its current state; writes row i of the outputs.")
      .def("step", [](PyEnvBatch& b, const py::object& action_arg, const py::object& skip) {
             if (b.arrays.empty()) throw py::value_error("set_outputs() first");
             const py::ssize_t n = b.batch.size(), ni = b.batch.n_inputs();
             // Arrays already of the right dtype and layout are borrowed (no allocation per call); others are
             // converted once here.
             using Actions = py::array_t<double, py::array::c_style>;
             using Mask = py::array_t<bool, py::array::c_style>;
             const Actions actions = py::isinstance<Actions>(action_arg) ? py::reinterpret_borrow<Actions>(action_arg)
                                                                         : action_arg.cast<Actions>();
             if (actions.ndim() != 2 || actions.shape(0) != n || actions.shape(1) != ni)
               throw py::value_error("actions must have shape (" + std::to_string(n) + ", " + std::to_string(ni) + ")");
             const std::uint8_t* mask = nullptr;
             py::object m;  // holds the mask's array while the step reads it
             if (!skip.is_none()) {
               // (no default-constructed array_t: that allocates an empty array; the messages only on a refusal)
               auto expected = [n] { return "skip must be an array of bools of shape (" + std::to_string(n) + ",)"; };
               const Mask mk = [&]() -> Mask {
                 if (py::isinstance<Mask>(skip)) return py::reinterpret_borrow<Mask>(skip);
                 try {
                   return skip.cast<Mask>();
                 } catch (const py::error_already_set& err) {  // numpy refuses the cast (uint8, float, text, ...)
                   throw py::value_error(expected() + ", got " + std::string(py::str(py::type::of(skip))) + ": " + err.what());
                 } catch (const py::cast_error&) {
                   throw py::value_error(expected() + ", got " + std::string(py::str(py::type::of(skip))));
                 }
               }();
               if (mk.ndim() != 1 || mk.shape(0) != n) throw py::value_error(expected());
               mask = reinterpret_cast<const std::uint8_t*>(mk.data());
               m = mk;
             }
             const std::function<bool()> poll = [] {  // Ctrl-C, on the calling thread
               AcquireGil gil;
               return PyErr_CheckSignals() != 0;  // KeyboardInterrupt is now pending
             };
             try {
               ReleaseGil nogil;
               return b.batch.step(actions.data(), mask, b.out, poll);
             } catch (const Interrupted&) {
               throw py::error_already_set();
             }
           }, py::arg("actions"), py::arg("skip") = py::none(),
           "One control period for every member not skipped (GIL released); writes the bound outputs.\n"
           "Returns -1, or (having stepped none) the first member whose action is not finite.")
      .def("ended", [](const PyEnvBatch& b, int i) { return b.batch.ended(i); }, py::arg("i"))
      .def("physics_seconds", [](const PyEnvBatch& b) { return b.batch.physics_seconds(); },
           "Seconds spent in the members' plant steps since construction, summed over members.")
      .def("episode_steps", [](const PyEnvBatch& b, int i) { return b.batch.episode_steps(i); }, py::arg("i"))
      .def("error", [](const PyEnvBatch& b, int i) { return b.batch.error(i); }, py::arg("i"),
           "The failure of member i's last step ('' if none).");
}

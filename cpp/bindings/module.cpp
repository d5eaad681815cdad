// Python bindings of the flexarm core: the only file that includes pybind11.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <chrono>
#include <optional>

#include "flexarm/controller.hpp"
#include "flexarm/errors.hpp"
#include "flexarm/integrator.hpp"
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
  Config cfg;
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
      if (std::find(v.seen.begin(), v.seen.end(), key) == v.seen.end())
        throw ConfigError("unknown configuration key '" + std::string(name) + "." + key + "'");
    }
  });
  for (auto item : d) {
    const auto key = item.first.cast<std::string>();
    if (std::find(sections.begin(), sections.end(), key) == sections.end())
      throw ConfigError("unknown configuration section '" + key + "'");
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
    const bool scalar = f.name == "t" || f.name == "a" || f.name == "a_hat" || f.name == "V";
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

RunHooks python_hooks(const py::object& progress) {
  RunHooks hooks;
  hooks.interrupted = [] {
    py::gil_scoped_acquire gil;
    return PyErr_CheckSignals() != 0;  // Ctrl-C: KeyboardInterrupt is now pending
  };
  if (!progress.is_none())
    hooks.progress = [progress](double fraction) {
      py::gil_scoped_acquire gil;
      progress(fraction);
    };
  return hooks;
}

const double* checked_state(const Simulator& sim, const py::array_t<double, py::array::c_style | py::array::forcecast>& y) {
  if (y.ndim() != 1 || y.shape(0) != sim.layout().n)
    throw py::value_error("expected a state vector of " + std::to_string(sim.layout().n) + " entries, got shape " +
                          std::string(py::str(py::tuple(py::cast(std::vector<py::ssize_t>(y.shape(), y.shape() + y.ndim()))))));
  return y.data();
}

using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

py::dict inputs_dict(const Signals& s, const Inputs& in) {
  py::dict d;
  d["tau1"] = in.tau1; d["tau2"] = in.tau2; d["f1"] = in.f1; d["f2"] = in.f2; d["a_hat"] = in.a_hat;
  d["a"] = s.a; d["a_dot"] = s.a_dot; d["z1E_dot"] = s.z1E_dot; d["z2E_dot"] = s.z2E_dot;
  d["u1pp0"] = s.u1pp0; d["u1ppL"] = s.u1ppL; d["u1pppL"] = s.u1pppL; d["u2pp0"] = s.u2pp0;
  d["u2ppL"] = s.u2ppL; d["u2pppL"] = s.u2pppL; d["u2ppp0"] = s.u2ppp0; d["b1"] = s.b1; d["b2"] = s.b2;
  d["theta1"] = s.theta1; d["theta2"] = s.theta2; d["dtheta1"] = s.dtheta1; d["dtheta2"] = s.dtheta2;
  d["e1"] = s.e1; d["e2"] = s.e2; d["de1"] = s.de1; d["de2"] = s.de2; d["u1E"] = s.u1E; d["u2E"] = s.u2E;
  d["I1"] = s.I1; d["I2"] = s.I2;
  return d;
}

// A controller written in Python (flexarm.controllers.Controller). It is called from the C++ loop and
// takes the GIL for every call: correct, and slower than the built-in laws.
//   adapter.state_size (int), adapter.initial_state() -> sequence, and
//   adapter._compute_raw(m, x) -> (tau1, tau2, f1, f2, a_hat, dx or None), where m and x are numpy arrays
//   refilled in place before each call (m in the order of MEASUREMENTS below).
constexpr const char* kMeasurements[] = {"theta1", "theta2", "dtheta1", "dtheta2", "e1", "e2", "de1", "de2", "u1E", "u2E",
                                         "z1E_dot", "z2E_dot", "u1pp0", "u1ppL", "u1pppL", "u2pp0", "u2ppL",
                                         "u2pppL", "u2ppp0", "I1", "I2", "b1", "b2", "a", "a_dot"};
constexpr int kNumMeasurements = sizeof(kMeasurements) / sizeof(kMeasurements[0]);

class PyController final : public Controller {
 public:
  explicit PyController(py::object adapter) : adapter_(std::move(adapter)) {
    nc_ = adapter_.attr("state_size").cast<int>();
    if (nc_ < 0) throw py::value_error("controller.state_size must be >= 0");
    m_ = py::array_t<double>(kNumMeasurements);
    x_ = py::array_t<double>(nc_);
    compute_ = adapter_.attr("_compute_raw");
  }
  ~PyController() override {
    py::gil_scoped_acquire gil;  // the Python objects die with the GIL held
    compute_ = py::object();
    m_ = py::array_t<double>();
    x_ = py::array_t<double>();
    adapter_ = py::object();
  }
  std::string name() const override { return "python"; }
  int state_size() const override { return nc_; }
  void initial_state(double* xc) const override {
    py::gil_scoped_acquire gil;
    const auto x0 = adapter_.attr("initial_state")().cast<std::vector<double>>();
    if (static_cast<int>(x0.size()) != nc_)
      throw py::value_error("controller.initial_state() returned " + std::to_string(x0.size()) +
                            " values, expected state_size = " + std::to_string(nc_));
    std::copy(x0.begin(), x0.end(), xc);
  }
  Inputs compute(const Signals& s, const double* xc, double* dxc) const override {
    py::gil_scoped_acquire gil;
    double* m = m_.mutable_data();
    const double vals[kNumMeasurements] = {s.theta1, s.theta2, s.dtheta1, s.dtheta2, s.e1, s.e2, s.de1, s.de2, s.u1E, s.u2E,
                                           s.z1E_dot, s.z2E_dot, s.u1pp0, s.u1ppL, s.u1pppL, s.u2pp0, s.u2ppL,
                                           s.u2pppL, s.u2ppp0, s.I1, s.I2, s.b1, s.b2, s.a, s.a_dot};
    std::copy(vals, vals + kNumMeasurements, m);
    std::copy(xc, xc + nc_, x_.mutable_data());
    const py::tuple out = compute_(m_, x_);
    if (out.size() != 6) throw py::value_error("controller._compute_raw must return 6 values");
    Inputs in;
    in.tau1 = out[0].cast<double>();
    in.tau2 = out[1].cast<double>();
    in.f1 = out[2].cast<double>();
    in.f2 = out[3].cast<double>();
    in.a_hat = out[4].cast<double>();
    if (nc_ > 0) {
      const auto dx = out[5].cast<py::array_t<double, py::array::c_style | py::array::forcecast>>();
      if (dx.size() != nc_)
        throw py::value_error("controller state rate has " + std::to_string(dx.size()) + " entries, expected " +
                              std::to_string(nc_));
      std::copy(dx.data(), dx.data() + nc_, dxc);
    }
    return in;
  }

 private:
  py::object adapter_, compute_;
  mutable py::array_t<double> m_, x_;
  int nc_ = 0;
};

}  // namespace

PYBIND11_MODULE(_core, m) {
  m.doc() = "flexarm compiled core: finite-difference model, controllers and integrators (no Python inside)";
  m.attr("BLOWUP_LIMIT") = kBlowUpLimit;
  m.def("default_config", [] { return config_to_dict(Config::paper()); }, "The core's defaults (nominal case) as a dict.");
  m.attr("MEASUREMENTS") = py::cast(std::vector<std::string>(kMeasurements, kMeasurements + kNumMeasurements));
  m.def("comparison_config", [] { return config_to_dict(Config::comparison()); });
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

  py::class_<Simulator>(m, "Simulator", "C++ simulator of one configuration (see flexarm.Simulator).")
      .def(py::init([](const py::dict& cfg, bool check_stability, const std::string& solver, py::object controller) {
             NewtonSolver ns = NewtonSolver::Bordered;
             if (solver == "sparselu") ns = NewtonSolver::SparseLU;
             else if (solver == "dense") ns = NewtonSolver::Dense;
             else if (solver != "bordered")
               throw py::value_error("solver = '" + solver +
                                     "' is not valid: expected 'bordered', 'sparselu' or 'dense'");
             const Config c = config_from_dict(cfg);
             if (controller.is_none()) return std::make_unique<Simulator>(c, check_stability, ns);
             return std::make_unique<Simulator>(c, std::make_unique<PyController>(controller), check_stability, ns);
           }),
           py::arg("config"), py::arg("check_stability") = true, py::arg("solver") = "bordered",
           py::arg("controller") = py::none())
      .def_property_readonly("config", [](const Simulator& s) { return config_to_dict(s.config()); })
      .def_property("time", &Simulator::time, &Simulator::set_time, "simulated time (s)")
      .def_property_readonly("steps", &Simulator::steps)
      .def_property_readonly("n_state", [](const Simulator& s) { return s.layout().n; })
      .def_property_readonly("N1", [](const Simulator& s) { return s.layout().N1; })
      .def_property_readonly("N2", [](const Simulator& s) { return s.layout().N2; })
      .def_property_readonly("layout", [](const Simulator& s) {
        const Layout& L = s.layout();
        py::dict d;
        auto seg = [&](const char* name, int start, int len) { d[name] = py::slice(start, start + len, 1); };
        seg("theta", L.theta, 2); seg("u1", L.u1, L.N1); seg("u2", L.u2, L.N2);
        if (L.rotary) { seg("psi", L.psi, 2); seg("dpsi", L.rate + L.psi, 2); }
        seg("q", 0, L.npos); seg("rates", L.rate, L.npos);
        seg("dtheta", L.rate + L.theta, 2); seg("v1", L.rate + L.u1, L.N1); seg("v2", L.rate + L.u2, L.N2);
        seg("I", L.integ, 2); seg("W", L.ctrl, L.nc);
        return d;
      })
      .def_property_readonly("state", [](py::object self) {
        Simulator& s = self.cast<Simulator&>();
        return py::array_t<double>({static_cast<py::ssize_t>(s.state().size())}, {static_cast<py::ssize_t>(sizeof(double))},
                                   s.state().data(), self);
      }, "the state vector: a view into the simulator's memory (writes change the simulation)")
      .def("component_name", [](const Simulator& s, int i) { return s.layout().component_name(i); })
      .def("step", [](Simulator& s, long n) {
             if (n < 0) throw py::value_error("n = " + std::to_string(n) + " is out of range: expected n >= 0");
             const RunHooks hooks = python_hooks(py::none());
             try {
               py::gil_scoped_release release;
               s.step(n, hooks);
             } catch (const Interrupted&) {
               throw py::error_already_set();
             } catch (const NumericalInstability& e) {
               raise_instability(e, py::none());
             }
           }, py::arg("n") = 1)
      .def("run", [](Simulator& s, std::optional<double> duration, py::object progress) {
             // default: run to the configured duration (what is left of it)
             const double d = duration ? *duration : std::max(0.0, s.config().time.duration - s.time());
             const long n = s.steps_for(d);
             Recording rec = s.make_recording(s.records_for(n));
             const RunHooks hooks = python_hooks(progress);
             const auto t0 = std::chrono::steady_clock::now();
             try {
               py::gil_scoped_release release;
               s.run(d, rec, hooks);
             } catch (const Interrupted&) {
               throw py::error_already_set();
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
        s.system().rhs(t ? *t : s.time(), p, out.data());
        return adopt(std::move(out), {s.layout().n});
      }, py::arg("y"), py::arg("t") = py::none())
      .def("inputs", [](Simulator& s, const Array& y, std::optional<double> t) {
        Signals sig;
        const Inputs in = s.system().inputs(t ? *t : s.time(), checked_state(s, y), sig);
        return inputs_dict(sig, in);
      }, py::arg("y"), py::arg("t") = py::none())
      .def("lyapunov", [](Simulator& s, const Array& y, std::optional<double> t) {
        return s.system().lyapunov(t ? *t : s.time(), checked_state(s, y));
      }, py::arg("y"), py::arg("t") = py::none())
      .def("jacobian", [](Simulator& s, const Array& y, std::optional<double> t) {
        const Eigen::Map<const Eigen::VectorXd> v(checked_state(s, y), s.layout().n);
        const Eigen::MatrixXd J = fd_jacobian(s.system(), t ? *t : s.time(), v);
        std::vector<double> out(J.size());
        Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(out.data(), J.rows(), J.cols()) = J;
        return adopt(std::move(out), {J.rows(), J.cols()});
      }, py::arg("y"), py::arg("t") = py::none())
      .def("stability_limit", &Simulator::stability_limit,
           "Explicit scheme's stability limit (s), linearised at the configured initial state.")
      .def("newton_stats", [](const Simulator& s) {
        const NewtonStats& st = s.newton_stats();
        py::dict d;
        d["newton_iterations"] = st.iterations; d["jacobian_updates"] = st.jacobian_updates;
        d["max_newton_iterations"] = st.max_iterations; d["newton_retries"] = st.retries;
        return d;
      })
      .def_property_readonly("x1", [](const Simulator& s) { const auto& x = s.system().model().x1(); return std::vector<double>(x.data(), x.data() + x.size()); })
      .def_property_readonly("x2", [](const Simulator& s) { const auto& x = s.system().model().x2(); return std::vector<double>(x.data(), x.data() + x.size()); });
}

#pragma once
// Shared by the translation units of the `gpis` Python module (docs/python.md): the model
// holder, numpy <-> Eigen conversions, JSON <-> Python, GIL handling and Ctrl-C.
//
// Layout. A numpy array of n points in d dimensions has shape (n, d); the library stores points
// as the columns of a d x n column-major matrix. The two have the same memory layout, so a
// C-contiguous float64 (n, d) array is read in place as d x n (Eigen::Map) and results come back
// the same way, as arrays that own the Eigen result (no copy). Other dtypes and layouts are
// converted once (py::array::forcecast).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <Eigen/Core>
#include <atomic>
#include <chrono>
#include <functional>
#include <future>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>

#include "gpis/error.h"
#include "gpis/gp/gaussian_process.h"
#include "gpis/gp/hyperparameter_optimizer.h"
#include "gpis/pipeline/object_fit.h"

namespace gpis::python {

namespace py = pybind11;
using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

// A GaussianProcess in Python: the library's FittedObject (the GP and what the grasp report
// needs: a name, the workspace, a centre), the last optimiser report, and a mutex. Every call
// releases the GIL first and then takes the mutex, so two Python threads never touch one model
// at once (and never wait for the mutex while they hold the GIL).
struct Model {
  pipeline::FittedObject fo;
  std::optional<gp::OptimizationReport> report;
  std::mutex mutex;
  gp::GaussianProcess& gp() { return *fo.gp; }
};

// ---- inputs (the GIL must be held)
// A numeric array (C order, float64), or a UsageError naming the argument.
Array as_array(const py::handle& obj, const std::string& name);
// (n, d) points -> d x n. dim > 0 requires d == dim; dim == 0 accepts d in 1..3. Rejects other
// shapes (UsageError) and non-finite values (InputError), naming the argument.
Eigen::MatrixXd points_in(const py::handle& obj, const std::string& name, int dim = 0);
// A 1-D array (size >= 0 checks the length; -1 any). finite = true rejects NaN and inf.
Eigen::VectorXd vector_in(const py::handle& obj, const std::string& name, Eigen::Index size = -1, bool finite = true);
// A float or a 1-D array of length n (a scalar applies to every entry).
Eigen::VectorXd scalar_or_vector_in(const py::handle& obj, const std::string& name, Eigen::Index n);

// ---- outputs (the GIL must be held)
py::array vector_out(Eigen::VectorXd v);
py::array points_out(Eigen::MatrixXd m);   // d x n -> (n, d)
py::array matrix_out(Eigen::MatrixXd m);   // rows x cols, Fortran order
py::object json_to_python(const nlohmann::json& j);  // numeric arrays become numpy arrays
nlohmann::json python_to_json(const py::handle& obj, const std::string& name);
py::dict summary_dict(const solvers::Summary& s);

// ---- calls
// Runs f() without the GIL, holding the model's mutex (if given).
template <class F>
auto without_gil(Model* m, F&& f) {
  py::gil_scoped_release release;
  std::unique_lock<std::mutex> lock;
  if (m) lock = std::unique_lock<std::mutex>(m->mutex);
  return f();
}

// A long call with a cancel hook: work(cancelled) runs on a helper thread without the GIL (and
// with the model's mutex), while the calling thread wakes every 50 ms to run Python's signal
// handlers (in the main thread; elsewhere Python runs none). When one raises (Ctrl-C:
// KeyboardInterrupt), `cancelled` turns true, the library stops at its next poll (it throws
// gpis::Cancelled and leaves the model as it was) and the Python exception is raised here.
template <class R>
R interruptible(Model* m, const std::function<R(const std::function<bool()>&)>& work) {
  auto stop = std::make_shared<std::atomic<bool>>(false);
  const std::function<bool()> cancelled = [stop] { return stop->load(std::memory_order_relaxed); };
  std::packaged_task<R()> task([&] {
    std::unique_lock<std::mutex> lock;
    if (m) lock = std::unique_lock<std::mutex>(m->mutex);
    return work(cancelled);
  });
  std::future<R> result = task.get_future();
  PyObject *type = nullptr, *value = nullptr, *trace = nullptr;
  {
    py::gil_scoped_release release;
    std::thread worker(std::move(task));
    while (result.wait_for(std::chrono::milliseconds(50)) != std::future_status::ready) {
      if (type) continue;
      py::gil_scoped_acquire acquire;
      if (PyErr_CheckSignals() != 0) {
        PyErr_Fetch(&type, &value, &trace);
        stop->store(true);
      }
    }
    worker.join();
  }
  if (type) {
    PyErr_Restore(type, value, trace);
    throw py::error_already_set();
  }
  return result.get();
}

}  // namespace gpis::python

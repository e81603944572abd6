// forcesense._core._fast: the momentum observer's per-sample step and batch replay over
// Pinocchio's C++ API (pybind11). The Python classes stay the API and the reference: this
// module only fuses their arithmetic (forcesense/sensorless/estimation/observer.py documents
// the maths; forcesense/_core/numpy_core.py is the same in NumPy, the fallback).
//
// Models cross the boundary as Pinocchio's text serialization (Model::saveToString), so no
// Boost.Python interoperability is needed; the extension must be built against the Pinocchio
// that runs it (forcesense._core checks the version it was compiled with).
#include <pinocchio/multibody.hpp>

#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/serialization.hpp>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>
#ifdef _OPENMP
#include <omp.h>
#endif

#include "common.hpp"
#include "detector.hpp"
#include "wrench.hpp"

namespace py = pybind11;
using pinocchio::Data;
using pinocchio::Model;
using Vec = Eigen::VectorXd;
using CArr = py::array_t<double, py::array::c_style>;

#include "observer.hpp"
#include "monitor.hpp"

namespace {

using fs_observer::Observer;

// y_k = a_k·y_{k−1} + (1 − a_k)·x_k with a_k = exp(−h_k / max(tc, h_k)): the estimator's
// low-pass of the friction std (estimation/estimator.py, _noise_std), over a whole batch.
py::array_t<double> lowpass_series(CArr h, double tc, CArr X, CArr y0) {
  const py::ssize_t n = h.size(), nv = y0.size();
  if (X.size() != n * nv) throw std::invalid_argument("lowpass_series: wrong sizes");
  py::array_t<double> out({n, nv});
  double *o = out.mutable_data();
  const double *x = X.data(), *hp = h.data();
  std::vector<double> y(y0.data(), y0.data() + nv);
  for (py::ssize_t k = 0; k < n; ++k) {
    const double a = std::exp(-hp[k] / std::max(tc, hp[k]));
    for (py::ssize_t j = 0; j < nv; ++j) {
      y[j] = a * y[j] + (1.0 - a) * x[k * nv + j];
      o[k * nv + j] = y[j];
    }
  }
  return out;
}

int max_threads() {
#ifdef _OPENMP
  return omp_get_max_threads();
#else
  return 1;
#endif
}

}  // namespace

PYBIND11_MODULE(_fast, mod) {
  mod.doc() = "forcesense's compiled momentum observer core (see forcesense._core).";
  mod.attr("PINOCCHIO_VERSION") = PINOCCHIO_VERSION;
  mod.attr("INTERFACE") = 5;  // forcesense._core.INTERFACE: raised with every change of it
#ifdef _OPENMP
  mod.attr("OPENMP") = true;
#else
  mod.attr("OPENMP") = false;
#endif
  mod.def("max_threads", &max_threads);
  mod.def("lowpass_series", &lowpass_series);
  fs_detector::bind(mod);
  fs_wrench::bind(mod);
  fs_monitor::bind(mod);
  py::class_<Observer>(mod, "Observer")
      .def(py::init<const std::string &, const std::string &, CArr>())
      .def("reset", &Observer::reset)
      .def("advance", &Observer::advance)
      .def("set_drive", &Observer::set_drive)
      .def("torque", &Observer::torque)
      .def("arm", &Observer::arm)
      .def("disarm", &Observer::disarm)
      .def("fast", &Observer::fast)
      .def("update", &Observer::update)
      .def("run", &Observer::run)
      .def("floor", &Observer::floor)
      .def("state", &Observer::state)
      .def_readonly("armed", &Observer::armed)
      .def_readonly("drive", &Observer::drive)
      .def_readonly("refresh", &Observer::refresh)
      .def_readonly("steps", &Observer::steps)
      .def_readonly("t_prev", &Observer::t_prev)
      .def_readonly("last_r", &Observer::last_r);
}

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

// The velocity filter over a batch (estimation/filters.py, LowPass.propose then accept per
// sample): y_k = y_{k−1} + b·(u_k − y_{k−1}), b = −expm1(−ω·h_k) recomputed where h_k differs
// from the last h. Returns (Y (N, n), the last h, its b).
py::tuple lowpass_exact(CArr h, double omega, CArr U, CArr y0, double h0, double b0) {
  const py::ssize_t n = h.size(), m = y0.size();
  if (U.size() != n * m) throw std::invalid_argument("lowpass_exact: wrong sizes");
  py::array_t<double> out({n, m});
  double *o = out.mutable_data();
  const double *u = U.data(), *hp = h.data();
  std::vector<double> y(y0.data(), y0.data() + m);
  double hl = h0, b = b0;
  for (py::ssize_t k = 0; k < n; ++k) {
    if (hp[k] != hl) {
      hl = hp[k];
      b = -std::expm1(-omega * hl);
    }
    for (py::ssize_t j = 0; j < m; ++j) {
      y[j] = y[j] + b * (u[k * m + j] - y[j]);
      o[k * m + j] = y[j];
    }
  }
  return py::make_tuple(out, hl, b);
}

// The play (backlash) operator of the "stick" friction model over a batch
// (estimation/friction_state.py): y_k = min(max(y_{k−1}, q_k − d), q_k + d), from y0.
py::array_t<double> play_series(CArr Q, double d, CArr y0) {
  const py::ssize_t m = y0.size(), n = m ? Q.size() / m : 0;
  if (Q.size() != n * m) throw std::invalid_argument("play_series: wrong sizes");
  py::array_t<double> out({n, m});
  double *o = out.mutable_data();
  const double *q = Q.data();
  std::vector<double> y(y0.data(), y0.data() + m);
  for (py::ssize_t k = 0; k < n; ++k)
    for (py::ssize_t j = 0; j < m; ++j) {
      const double x = q[k * m + j];
      y[j] = std::min(std::max(y[j], x - d), x + d);
      o[k * m + j] = y[j];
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
  mod.attr("INTERFACE") = 7;  // forcesense._core.INTERFACE: raised with every change of it
#ifdef _OPENMP
  mod.attr("OPENMP") = true;
#else
  mod.attr("OPENMP") = false;
#endif
  mod.def("max_threads", &max_threads);
  mod.def("lowpass_series", &lowpass_series);
  mod.def("lowpass_exact", &lowpass_exact);
  mod.def("play_series", &play_series);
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

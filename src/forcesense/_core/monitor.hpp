// ContactMonitor.update's fused fast path: the observer's fast step, the point force at the
// monitored point and the detector's steady step on one sample, and the MonitorState, in one
// call (forcesense/sensorless/events/monitor.py is the reference). A sample any part cannot
// take goes back to Python: nothing done (None), or the estimate (and the wrench) done and the
// rest left to the Python parts (a tuple).
#pragma once

#include "detector.hpp"
#include "observer.hpp"
#include "wrench.hpp"

namespace fs_monitor {

namespace py = pybind11;
using fs_observer::keys;
using fs_observer::make;
using CArr = py::array_t<double, py::array::c_style>;

inline void read_only(py::array &a) {
  py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
}

struct Monitor {
  py::object obs_obj, det_obj, pf_obj, state_cls, wrench_cls;
  fs_observer::Observer *obs;
  fs_detector::Detector *det = nullptr;
  fs_wrench::PointForce *pf = nullptr;
  int nv;
  bool armed = false;
  int steps = 0;
  double floor2 = 0.0;
  Eigen::VectorXd weights;
  py::object base = py::none(), last_state = py::none();
  pinocchio::Data data;
  pinocchio::Data::Matrix6x J;
  fs_wrench::RowsMat L;
  Eigen::VectorXd tw;

  Monitor(py::object observer, py::object detector, py::object point, py::object state,
          py::object wrench)
      : obs_obj(std::move(observer)), det_obj(std::move(detector)), pf_obj(std::move(point)),
        state_cls(std::move(state)), wrench_cls(std::move(wrench)) {
    obs = obs_obj.cast<fs_observer::Observer *>();
    nv = obs->nv;
    if (!det_obj.is_none()) det = det_obj.cast<fs_detector::Detector *>();
    if (!pf_obj.is_none()) {
      pf = pf_obj.cast<fs_wrench::PointForce *>();
      data = pinocchio::Data(pf->model);
      J = pinocchio::Data::Matrix6x::Zero(6, nv);
      L.resize(pf->k, nv);
      tw.resize(nv);
    }
  }

  // The point force's constants while the estimate's std stays the same: floor², the weights
  // of a weighted solve (empty: none) and the estimate's static fields.
  void arm(double floor_sq, CArr w, py::dict fields) {
    if (w.size() != 0 && w.size() != nv) throw std::invalid_argument("monitor arm: weights");
    floor2 = floor_sq;
    weights = Eigen::Map<const Eigen::VectorXd>(w.data(), w.size());
    base = std::move(fields);
    armed = true;
    steps = 0;
  }
  void disarm() {
    armed = false;
    steps = 0;
  }

  py::object update(py::handle sample) {
    if (!armed || !obs->armed || obs->refresh == 0 || (det != nullptr && det->active))
      return py::none();
    const auto &k = keys();
    py::object ddq = fs_observer::Observer::attr(sample, k.ddq);
    const double *ddqp = nullptr;
    if (!ddq.is_none()) {  // ContactMonitor.update's check of q̈ (the Python path explains)
      ddqp = fs_observer::plain_vector(ddq, nv);
      if (ddqp == nullptr) return py::none();
      for (int j = 0; j < nv; ++j)
        if (!(std::abs(ddqp[j]) <= 1e150)) return py::none();
    }
    py::object t = fs_observer::Observer::attr(sample, k.t);
    py::object q = fs_observer::Observer::attr(sample, k.q);
    py::object dq = fs_observer::Observer::attr(sample, k.dq);
    py::object raw = fs_observer::Observer::attr(sample, obs->sig_tau ? k.tau : k.current);
    double tk = 0.0, h = 0.0;
    if (!obs->take(t, q, dq, raw, tk, h)) return py::none();
    py::object est = obs->estimate(t, tk, h);
    const bool valid = tk >= obs->t_valid;
    const double *qp = fs_observer::plain_vector(q, nv), *vp = fs_observer::plain_vector(dq, nv);
    const double *rp = obs->r.data();
    py::object wrench = py::none();
    if (pf != nullptr) {
      double W[6];
      const int kk = pf->k;
      const double *wp = weights.size() ? weights.data() : nullptr;
      if (!pf->solve_one(data, J, qp, rp, floor2, wp, L, tw, W))
        return py::make_tuple(est, py::none());
      py::array vec(py::dtype::of<double>(), std::vector<py::ssize_t>{6});
      double *v = static_cast<double *>(vec.mutable_data());
      std::fill(v, v + 6, 0.0);  // 0 where the model fixes a component
      for (int r = 0; r < kk; ++r) v[pf->rows[r]] = W[r];
      read_only(vec);
      py::array jac(py::dtype::of<double>(), std::vector<py::ssize_t>{kk, nv});
      double *jp = static_cast<double *>(jac.mutable_data());
      for (int r = 0; r < kk; ++r)
        for (int c = 0; c < nv; ++c) jp[r * nv + c] = L(r, c);
      read_only(jac);
      py::object tau_field = obs->last_r;
      if (wp != nullptr) {
        py::array tws(py::dtype::of<double>(), std::vector<py::ssize_t>{nv});
        std::copy(tw.data(), tw.data() + nv, static_cast<double *>(tws.mutable_data()));
        read_only(tws);
        tau_field = tws;
      }
      wrench = make(wrench_cls,
                    {{k.vector, vec.ptr()},
                     {k.min_norm_vector, vec.ptr()},
                     {k.jacobian, jac.ptr()},
                     {k.tau_ext, tau_field.ptr()},
                     {k.t, t.ptr()},
                     {k.valid, valid ? Py_True : Py_False}},
                    base.ptr());
    }
    py::object coll = py::none();
    if (det != nullptr) {
      if (!det->advance(tk, qp, vp, ddqp, rp, nullptr, valid))
        return py::make_tuple(est, wrench);
      coll = det->state(tk);
    }
    last_state = make(state_cls, {{k.estimate, est.ptr()},
                                  {k.wrench, wrench.ptr()},
                                  {k.collision, coll.ptr()}});
    ++steps;
    return last_state;
  }
};

inline void bind(py::module_ &mod) {
  py::class_<Monitor>(mod, "Monitor")
      .def(py::init<py::object, py::object, py::object, py::object, py::object>())
      .def("arm", &Monitor::arm)
      .def("disarm", &Monitor::disarm)
      .def("update", &Monitor::update)
      .def_readonly("armed", &Monitor::armed)
      .def_readonly("steps", &Monitor::steps)
      .def_readonly("last_state", &Monitor::last_state);
}

}  // namespace fs_monitor

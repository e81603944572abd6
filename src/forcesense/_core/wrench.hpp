// The point-force fast path of ContactWrenchEstimator over many samples: J_c from Pinocchio's
// computeFrameJacobian (LOCAL_WORLD_ALIGNED, the linear rows), then the closed-form damped 3×3
// solve with the trace bound that proves observability (forcesense/sensorless/contact/solve.py,
// _fast). A sample the bound does not clear is marked, and the Python path (the SVD) solves it.
#pragma once

#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>

#include "common.hpp"

#include <stdexcept>
#include <string>

namespace fs_wrench {

namespace py = pybind11;
using pinocchio::Data;
using pinocchio::Model;
using CArr = py::array_t<double, py::array::c_style>;

struct PointForce {
  Model model;
  int nv;
  pinocchio::FrameIndex fid;
  double lam, rtol2;

  PointForce(const std::string &text, int frame, double damping, double rtol_sq)
      : lam(damping), rtol2(rtol_sq) {
    model.loadFromString(text);
    nv = model.nv;
    if (frame < 0 || frame >= static_cast<int>(model.nframes))
      throw std::invalid_argument("point force: no such frame");
    fid = static_cast<pinocchio::FrameIndex>(frame);
  }

  // One sample: J_c's linear rows (weighted by w when given) into L (3, nv), w∘τ into tw,
  // the force into W (3,); false where the trace bound does not clear (the SVD path decides).
  template <class Mat3, class VecT>
  bool solve_one(Data &data, pinocchio::Data::Matrix6x &J, const double *qp, const double *tp,
                 double floor2, const double *wp, Mat3 &L, VecT &tw, double *W) const {
    Eigen::Map<const Eigen::VectorXd> q(qp, nv), t0(tp, nv);
    J.setZero();
    pinocchio::computeFrameJacobian(model, data, q, fid, pinocchio::LOCAL_WORLD_ALIGNED, J);
    L = J.topRows<3>();
    tw = t0;
    if (wp != nullptr) {
      Eigen::Map<const Eigen::RowVectorXd> w(wp, nv);
      for (int r = 0; r < 3; ++r) L.row(r) = L.row(r).cwiseProduct(w);
      tw = t0.cwiseProduct(w.transpose());
    }
    double a00 = L.row(0).dot(L.row(0)), a01 = L.row(0).dot(L.row(1)),
           a02 = L.row(0).dot(L.row(2)), a11 = L.row(1).dot(L.row(1)),
           a12 = L.row(1).dot(L.row(2)), a22 = L.row(2).dot(L.row(2));
    const double b0 = L.row(0).dot(tw), b1 = L.row(1).dot(tw), b2 = L.row(2).dot(tw);
    const double tr = a00 + a11 + a22;
    a00 += lam, a11 += lam, a22 += lam;
    const double c00 = a11 * a22 - a12 * a12, c01 = a02 * a12 - a01 * a22,
                 c02 = a01 * a12 - a02 * a11, c11 = a00 * a22 - a02 * a02,
                 c12 = a01 * a02 - a00 * a12, c22 = a00 * a11 - a01 * a01;
    const double det = a00 * c00 + a01 * c01 + a02 * c02;
    if (!(det > 0.0)) return false;
    const double s2 = det / (c00 + c11 + c22) - lam;
    if (!(s2 > rtol2 * tr && s2 > floor2)) return false;
    const double inv = 1.0 / det;
    W[0] = (c00 * b0 + c01 * b1 + c02 * b2) * inv;
    W[1] = (c01 * b0 + c11 * b1 + c12 * b2) * inv;
    W[2] = (c02 * b0 + c12 * b1 + c22 * b2) * inv;
    return true;
  }

  // (W (N, 3) [N] world axes, ok (N,)): ok false where the Python path must solve. WEIGHT:
  // (N, nv) per-joint weights w of the weighted solve (J·diag(w), w∘τ), or empty: none.
  py::tuple run(CArr Q, CArr TAU, CArr floor2, CArr WEIGHT, int threads) const {
    const py::ssize_t n = floor2.size();
    if (Q.size() != n * nv || TAU.size() != n * nv ||
        (WEIGHT.size() != 0 && WEIGHT.size() != n * nv))
      throw std::invalid_argument("point force run: wrong sizes");
    const double *wp = WEIGHT.size() ? WEIGHT.data() : nullptr;
    py::array_t<double> out({n, static_cast<py::ssize_t>(3)});
    py::array_t<bool> ok(n);
    double *o = out.mutable_data();
    bool *okp = ok.mutable_data();
    const double *qp = Q.data(), *tp = TAU.data(), *fp = floor2.data();
    {
      py::gil_scoped_release release;
#pragma omp parallel num_threads(team(threads, n))
      {
        Data data(model);
        pinocchio::Data::Matrix6x J(6, nv);
        Eigen::Matrix<double, 3, Eigen::Dynamic> L(3, nv);
        Eigen::VectorXd tw(nv);
#pragma omp for schedule(static)
        for (py::ssize_t k = 0; k < n; ++k) {
          double *w = o + 3 * k;
          okp[k] = solve_one(data, J, qp + k * nv, tp + k * nv, fp[k],
                             wp == nullptr ? nullptr : wp + k * nv, L, tw, w);
          if (!okp[k]) w[0] = w[1] = w[2] = 0.0;
        }
      }
    }
    return py::make_tuple(out, ok);
  }
};

inline void bind(py::module_ &mod) {
  py::class_<PointForce>(mod, "PointForce")
      .def(py::init<const std::string &, int, double, double>())
      .def("run", &PointForce::run);
}

}  // namespace fs_wrench

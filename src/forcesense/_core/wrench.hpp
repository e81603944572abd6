// The fast path of ContactWrenchEstimator over many samples: J_c from Pinocchio's
// computeFrameJacobian (LOCAL_WORLD_ALIGNED, the rows of the estimated components), then the
// damped solve (J·Jᵀ + λI)⁻¹·J·τ with the trace bounds that prove observability without an SVD
// (forcesense/sensorless/contact/solve.py, _fast): closed form for a point force, an inverse of
// the k×k matrix else. A sample the bounds do not clear is marked; the Python path (the SVD)
// solves it.
#pragma once

#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pybind11/stl.h>

#include "common.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace fs_wrench {

namespace py = pybind11;
using pinocchio::Data;
using pinocchio::Model;
using CArr = py::array_t<double, py::array::c_style>;

using RowsMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 6, Eigen::Dynamic>;

struct PointForce {
  Model model;
  int nv, k;
  pinocchio::FrameIndex fid;
  std::vector<int> rows;  // the estimated components (rows of the 6×nv J_c)
  bool point;             // rows 0, 1, 2: the closed-form 3×3 solve
  double lam, rtol2;

  PointForce(const std::string &text, int frame, std::vector<int> components, double damping,
             double rtol_sq)
      : rows(std::move(components)), lam(damping), rtol2(rtol_sq) {
    model.loadFromString(text);
    nv = model.nv;
    k = static_cast<int>(rows.size());
    if (frame < 0 || frame >= static_cast<int>(model.nframes))
      throw std::invalid_argument("point force: no such frame");
    if (k < 1 || k > 6) throw std::invalid_argument("point force: 1 to 6 components");
    for (int r : rows)
      if (r < 0 || r > 5) throw std::invalid_argument("point force: components 0 to 5");
    fid = static_cast<pinocchio::FrameIndex>(frame);
    point = k == 3 && rows[0] == 0 && rows[1] == 1 && rows[2] == 2;
  }

  // One sample: J_c's selected rows (weighted by w when given) into L (k, nv), w∘τ into tw,
  // the k components into W; false where the bounds do not clear (the SVD path decides).
  bool solve_one(Data &data, pinocchio::Data::Matrix6x &J, const double *qp, const double *tp,
                 double floor2, const double *wp, RowsMat &L, Eigen::VectorXd &tw,
                 double *W) const {
    Eigen::Map<const Eigen::VectorXd> q(qp, nv), t0(tp, nv);
    J.setZero();
    pinocchio::computeFrameJacobian(model, data, q, fid, pinocchio::LOCAL_WORLD_ALIGNED, J);
    for (int r = 0; r < k; ++r) L.row(r) = J.row(rows[r]);
    tw = t0;
    if (wp != nullptr) {
      Eigen::Map<const Eigen::RowVectorXd> w(wp, nv);
      for (int r = 0; r < k; ++r) L.row(r) = L.row(r).cwiseProduct(w);
      tw = t0.cwiseProduct(w.transpose());
    }
    if (!point) {  // (J·Jᵀ + λI)⁻¹: σ_min² ≥ 1/tr(A⁻¹) − λ, σ_max² ≤ tr(J·Jᵀ)
      using Small = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 6, 6>;
      using SmallVec = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 6, 1>;  // (no heap)
      Small A = L * L.transpose();
      const double tr = A.trace();
      A.diagonal().array() += lam;
      const Small Ai = A.inverse();
      const double tri = Ai.trace();
      const double s2 = tri > 0 ? 1.0 / tri - lam : -1.0;
      if (!(s2 > rtol2 * tr && s2 > floor2) || !Ai.allFinite()) return false;
      const SmallVec b = L * tw;
      const SmallVec w = Ai * b;
      std::copy(w.data(), w.data() + k, W);
      return true;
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

  // (W (N, k) world axes [N, N·m], ok (N,)): ok false where the Python path must solve. WEIGHT:
  // (N, nv) per-joint weights w of the weighted solve (J·diag(w), w∘τ), or empty: none.
  py::tuple run(CArr Q, CArr TAU, CArr floor2, CArr WEIGHT, int threads) const {
    const py::ssize_t n = floor2.size();
    if (Q.size() != n * nv || TAU.size() != n * nv ||
        (WEIGHT.size() != 0 && WEIGHT.size() != n * nv))
      throw std::invalid_argument("point force run: wrong sizes");
    const double *wp = WEIGHT.size() ? WEIGHT.data() : nullptr;
    py::array_t<double> out({n, static_cast<py::ssize_t>(k)});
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
        RowsMat L(k, nv);
        Eigen::VectorXd tw(nv);
#pragma omp for schedule(static)
        for (py::ssize_t j = 0; j < n; ++j) {
          double *w = o + this->k * j;
          okp[j] = solve_one(data, J, qp + j * nv, tp + j * nv, fp[j],
                             wp == nullptr ? nullptr : wp + j * nv, L, tw, w);
          if (!okp[j]) std::fill(w, w + this->k, 0.0);
        }
      }
    }
    return py::make_tuple(out, ok);
  }
};

inline void bind(py::module_ &mod) {
  py::class_<PointForce>(mod, "PointForce")
      .def(py::init<const std::string &, int, std::vector<int>, double, double>())
      .def("run", &PointForce::run);
}

}  // namespace fs_wrench

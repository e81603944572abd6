// The fast path of ContactWrenchEstimator over many samples: J_c from Pinocchio's
// computeFrameJacobian (LOCAL_WORLD_ALIGNED, the rows of the estimated components), then the
// damped solve (J·Jᵀ + λI)⁻¹·J·τ with the trace bounds that prove observability without an SVD
// (forcesense/sensorless/contact/solve.py, _fast): closed form for a point force, an inverse of
// the k×k matrix else. A sample the bounds do not clear goes to the SVD (solve.py's slow path
// and observability.py's criteria, svd_one) in run(); a sample whose stated std holds NaN is
// marked, and the Python path solves it.
#pragma once

#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <Eigen/SVD>
#include <pybind11/stl.h>

#include "common.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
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
  double rtol, max_std;   // observability's thresholds (max_std NaN: none)
  bool adaptive;          // λ from the singular values (damping_value), so always the SVD
  Eigen::MatrixXd cov;    // the configured torque covariance Σ_τ (nv×nv), or empty
  Eigen::VectorXd conf_std;  // the configured torque noise's std per joint (nv), or empty
  double big_conf;           // its largest std along any direction [N·m] (NaN: none)
  bool weigh;                // a weighted solve (ContactWrenchEstimator(weighted=True))

  PointForce(const std::string &text, int frame, std::vector<int> components, double damping,
             double rtol_sq, double rtol_, double max_std_, bool adaptive_, CArr COV, CArr STD,
             double big, bool weighted)
      : rows(std::move(components)), lam(damping), rtol2(rtol_sq), rtol(rtol_),
        max_std(max_std_), adaptive(adaptive_), big_conf(big), weigh(weighted) {
    model = parsed_model(text);
    nv = model.nv;
    k = static_cast<int>(rows.size());
    if (frame < 0 || frame >= static_cast<int>(model.nframes))
      throw std::invalid_argument("point force: no such frame");
    if (k < 1 || k > 6) throw std::invalid_argument("point force: 1 to 6 components");
    for (int r : rows)
      if (r < 0 || r > 5) throw std::invalid_argument("point force: components 0 to 5");
    if (COV.size() != 0 && COV.size() != static_cast<py::ssize_t>(nv) * nv)
      throw std::invalid_argument("point force: the covariance is nv×nv");
    if (STD.size() != 0 && STD.size() != nv)
      throw std::invalid_argument("point force: the std has nv values");
    if (STD.size() != 0) conf_std = Eigen::Map<const Eigen::VectorXd>(STD.data(), nv);
    if (COV.size() != 0)
      cov = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic,
                                          Eigen::RowMajor>>(COV.data(), nv, nv);
    fid = static_cast<pinocchio::FrameIndex>(frame);
    point = k == 3 && rows[0] == 0 && rows[1] == 1 && rows[2] == 2;
  }

  // One sample: J_c's selected rows (weighted by w when given) into L (k, nv), w∘τ into tw,
  // the k components into W; false where the bounds do not clear (the SVD path decides).
  bool solve_one(Data &data, pinocchio::Data::Matrix6x &J, const double *qp, const double *tp,
                 double floor2, const double *wp, RowsMat &L, Eigen::VectorXd &tw,
                 double *W) const {
    problem(data, J, qp, tp, wp, L, tw);
    return !adaptive && bounded(L, tw, floor2, W);
  }

  // The solved problem: J_c's selected rows (weighted by w when given) into L, w∘τ into tw.
  void problem(Data &data, pinocchio::Data::Matrix6x &J, const double *qp, const double *tp,
               const double *wp, RowsMat &L, Eigen::VectorXd &tw) const {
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
  }

  // (J·Jᵀ + λI)⁻¹·J·τ for k components (K: k at compile time, or -1): σ_min² ≥ 1/tr(A⁻¹) − λ,
  // σ_max² ≤ tr(J·Jᵀ). Coefficient-wise products (lazyProduct): no GEMM set-up for 6×7.
  template <int K>
  bool bounded_k(const RowsMat &L, const Eigen::VectorXd &tw, double floor2, double *W) const {
    constexpr int D = K < 0 ? Eigen::Dynamic : K;
    using Small = Eigen::Matrix<double, D, D, 0, 6, 6>;  // (no heap)
    using SmallVec = Eigen::Matrix<double, D, 1, 0, 6, 1>;
    Small A = L.lazyProduct(L.transpose());
    const double tr = A.trace();
    A.diagonal().array() += lam;
    const Small Ai = A.inverse();
    const double tri = Ai.trace();
    const double s2 = tri > 0 ? 1.0 / tri - lam : -1.0;
    if (!(s2 > rtol2 * tr && s2 > floor2) || !Ai.allFinite()) return false;
    const SmallVec b = L.lazyProduct(tw);
    const SmallVec w = Ai.lazyProduct(b);
    std::copy(w.data(), w.data() + k, W);
    return true;
  }

  // The trace bounds' solve (solve.py, _fast): false where they do not prove observability.
  bool bounded(const RowsMat &L, const Eigen::VectorXd &tw, double floor2, double *W) const {
    if (!point) return k == 6 ? bounded_k<6>(L, tw, floor2, W) : bounded_k<-1>(L, tw, floor2, W);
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

  // The SVD's solve (solve.py's slow path, analyze_observability's criteria) of the problem in
  // L, tw: W the components, NaN where unobservable. NOISE: the problem's torque std (nv) for
  // the noise criterion (mode 1), the configured covariance (mode 2) or none (mode 0).
  void svd_one(const RowsMat &L, const Eigen::VectorXd &tw, int mode, const double *noise,
               double *W) const {
    using Eigen::MatrixXd;
    using Eigen::VectorXd;
    const int m = std::min(k, nv);
    Eigen::JacobiSVD<MatrixXd> svd(MatrixXd(L), Eigen::ComputeFullU | Eigen::ComputeThinV);
    const MatrixXd &U = svd.matrixU();  // k×k; the columns past nv span what σ = 0 pads
    const MatrixXd &V = svd.matrixV();  // nv×m
    VectorXd s = VectorXd::Zero(k);
    s.head(m) = svd.singularValues();
    const double smax = k ? s(0) : 0.0;
    const bool by_noise = mode != 0 && std::isfinite(max_std);
    bool bad[6];
    for (int i = 0; i < k; ++i) {
      bad[i] = smax > 0 ? s(i) <= rtol * smax : true;
      if (by_noise && !bad[i]) {
        double var = 0.0;
        if (i < m) {
          if (mode == 1)
            for (int j = 0; j < nv; ++j) var += V(j, i) * V(j, i) * noise[j] * noise[j];
          else
            var = V.col(i).dot(cov * V.col(i));
        }
        const double sd = s(i) > 0 ? std::sqrt(std::max(var, 0.0)) / s(i)
                                   : std::numeric_limits<double>::infinity();
        bad[i] = sd > max_std;
      }
    }
    double l = lam;
    if (adaptive) {  // damping_value("adaptive", s)
      const double eps = 0.1 * smax, smin = k ? s(k - 1) : 0.0;
      l = 1e-6 + std::max(eps * eps - smin * smin, 0.0);
    }
    VectorXd proj = VectorXd::Zero(k);  // c ∘ (Vᵀ·τ)
    for (int i = 0; i < m; ++i) {
      const double den = s(i) * s(i) + l;
      if (!bad[i] && den > 0) proj(i) = s(i) / den * V.col(i).dot(tw);
    }
    const VectorXd mn = U * proj;
    for (int r = 0; r < k; ++r) {  // blind where the blind subspace weighs > NULL_TOL on r
      double w2 = 0.0;
      for (int i = 0; i < k; ++i)
        if (bad[i]) w2 += U(r, i) * U(r, i);
      W[r] = std::sqrt(w2) <= 1e-6 ? mn(r) : std::numeric_limits<double>::quiet_NaN();
    }
  }

  // The per-sample inputs of a solve, as ContactWrenchEstimator.update sets them from the
  // estimate's std row s (nv values, all NaN: none stated, then the configured noise): the
  // weights w (weighted solve: w = 1/(c·σ), c = min 1/σ, all ≥ 1; nullptr: none), floor² =
  // (largest σ / max_std)² (0 without max_std or noise; ∞ for a NaN σ), and for the SVD's
  // noise criterion the mode (0 none, 1 the std in `noise`, 2 the configured covariance, 255
  // the Python path: a stated σ holding NaN) with that std.
  struct Inputs {
    bool weighted;
    double floor2;
    int mode;
  };
  Inputs inputs(const double *s, double *sig, double *w, double *noise) const {
    const bool stated = s != nullptr && !std::all_of(s, s + nv, [](double x) { return x != x; });
    const bool has = stated || conf_std.size() != 0;
    constexpr double nan = std::numeric_limits<double>::quiet_NaN();
    for (int i = 0; i < nv; ++i) sig[i] = stated ? s[i] : (conf_std.size() ? conf_std[i] : nan);
    double top = sig[0], sum = 0.0;
    for (int i = 0; i < nv; ++i) {  // np.max: NaN if any is NaN
      top = (top != top || sig[i] != sig[i]) ? nan : std::max(top, sig[i]);
      sum += sig[i];
    }
    double big = stated ? top : big_conf;
    bool usable = false;
    if (weigh) {
      usable = has && std::isfinite(top) && top > 0.0 && std::isfinite(sum);
      if (usable) {
        double c = std::numeric_limits<double>::infinity();
        for (int i = 0; i < nv; ++i) {
          w[i] = 1.0 / std::max(sig[i], 1e-9 * top);
          c = std::min(c, w[i]);
        }
        for (int i = 0; i < nv; ++i) w[i] /= c;
        big = 1.0 / c;
      }
    }
    Inputs in{usable, 0.0, 0};
    if (max_std == max_std) {  // (NaN: no max_std, the noise judges nothing)
      if (has) {
        const double r = big / max_std;
        in.floor2 = r != r ? std::numeric_limits<double>::infinity() : r * r;
      }
      in.mode = has ? 1 : 0;
      if (!stated && !usable && has && cov.size() != 0) in.mode = 2;
      for (int i = 0; i < nv; ++i) noise[i] = usable ? big : sig[i];
      if (in.mode == 1 && !std::all_of(noise, noise + nv, [](double x) { return std::isfinite(x); }))
        in.mode = 255;
    }
    return in;
  }

  // (W (N, k) world axes [N, N·m], NaN where unobservable; ok (N,)): ok false where the Python
  // path must solve (a stated std holding NaN). S: (N, nv) the estimates' std [N·m] (a row of
  // NaN: none stated), or empty: none.
  py::tuple run(CArr Q, CArr TAU, CArr S, int threads) const {
    const py::ssize_t n = nv ? Q.size() / nv : 0;
    if (Q.size() != n * nv || TAU.size() != n * nv || (S.size() != 0 && S.size() != n * nv))
      throw std::invalid_argument("point force run: wrong sizes");
    const double *sp = S.size() ? S.data() : nullptr;
    py::array_t<double> out({n, static_cast<py::ssize_t>(k)});
    py::array_t<bool> ok(n);
    double *o = out.mutable_data();
    bool *okp = ok.mutable_data();
    const double *qp = Q.data(), *tp = TAU.data();
    {
      py::gil_scoped_release release;
#pragma omp parallel num_threads(team(threads, n))
      {
        Data data(model);
        pinocchio::Data::Matrix6x J(6, nv);
        RowsMat L(k, nv);
        Eigen::VectorXd tw(nv), sig(nv), wt(nv), noise(nv);
#pragma omp for schedule(static)
        for (py::ssize_t j = 0; j < n; ++j) {
          double *w = o + this->k * j;
          const Inputs in = inputs(sp == nullptr ? nullptr : sp + j * nv, sig.data(), wt.data(),
                                   noise.data());
          problem(data, J, qp + j * nv, tp + j * nv, in.weighted ? wt.data() : nullptr, L, tw);
          okp[j] = !adaptive && bounded(L, tw, in.floor2, w);
          if (!okp[j] && in.mode != 255) {
            svd_one(L, tw, in.mode, noise.data(), w);
            okp[j] = true;
          }
          if (!okp[j]) std::fill(w, w + this->k, 0.0);
        }
      }
    }
    return py::make_tuple(out, ok);
  }
};

inline void bind(py::module_ &mod) {
  py::class_<PointForce>(mod, "PointForce")
      .def(py::init<const std::string &, int, std::vector<int>, double, double, double, double,
                    bool, CArr, CArr, double, bool>())
      .def("run", &PointForce::run);
}

}  // namespace fs_wrench

// The momentum observer's per-sample step, its fast path and its batch replay over Pinocchio
// (forcesense/sensorless/estimation/observer.py documents the maths; numpy_core.py is the
// same in NumPy).
#pragma once

#include <pinocchio/multibody.hpp>

#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/serialization.hpp>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <initializer_list>
#include <utility>
#include <vector>

#include "common.hpp"

namespace fs_observer {

namespace py = pybind11;
using pinocchio::Data;
using pinocchio::Model;
using Vec = Eigen::VectorXd;
using CArr = py::array_t<double, py::array::c_style>;

constexpr double kInf = std::numeric_limits<double>::infinity();

// A float64, C-contiguous, 1-D array of n values (no conversion, no copy), else nullptr.
inline const double *plain_vector(py::handle obj, py::ssize_t n) {
  if (!py::isinstance<py::array>(obj)) return nullptr;
  auto arr = py::reinterpret_borrow<py::array>(obj);
  if (arr.ndim() != 1 || arr.shape(0) != n) return nullptr;
  if (!arr.dtype().is(py::dtype::of<double>())) return nullptr;
  if (!(arr.flags() & py::array::c_style)) return nullptr;
  return static_cast<const double *>(arr.data());
}

// |x_i| <= bound_i for every i (false for NaN: comparisons with NaN are false).
inline bool within(const double *x, int n, const Vec &bound) {
  for (int i = 0; i < n; ++i)
    if (!(std::abs(x[i]) <= bound[i])) return false;
  return true;
}

inline Model load_model(const std::string &text) { return parsed_model(text); }

inline py::array_t<double> to_array(const Vec &v) {
  py::array_t<double> out(v.size());
  std::copy(v.data(), v.data() + v.size(), out.mutable_data());
  return out;
}

struct Keys {  // interned once: the attribute and field names
  PyObject *t = intern("t"), *q = intern("q"), *dq = intern("dq"), *tau = intern("tau"),
           *current = intern("current"), *ddq = intern("ddq"), *tau_ext = intern("tau_ext"),
           *std = intern("std"), *gap = intern("gap"), *valid = intern("valid"),
           *ood = intern("ood"), *restarted = intern("restarted"), *dict = intern("__dict__"),
           *estimate = intern("estimate"), *wrench = intern("wrench"),
           *collision = intern("collision"), *vector = intern("vector"),
           *min_norm_vector = intern("min_norm_vector"), *jacobian = intern("jacobian"),
           *empty = PyTuple_New(0);
  static PyObject *intern(const char *name) { return PyUnicode_InternFromString(name); }
};

inline const Keys &keys() {
  static const Keys k;
  return k;
}

// An instance of a frozen dataclass filled without __init__: object.__new__(cls), then its
// __dict__ (the items, and `base` first when given).
inline py::object make(const py::object &cls, std::initializer_list<std::pair<PyObject *, PyObject *>> items,
                       PyObject *base = nullptr) {
  const Keys &k = keys();
  PyTypeObject *tp = reinterpret_cast<PyTypeObject *>(cls.ptr());
  py::object obj = py::reinterpret_steal<py::object>(PyBaseObject_Type.tp_new(tp, k.empty, nullptr));
  if (!obj) throw py::error_already_set();
  py::object d = py::reinterpret_steal<py::object>(base ? PyDict_Copy(base) : PyDict_New());
  if (!d) throw py::error_already_set();
  for (const auto &kv : items)
    if (PyDict_SetItem(d.ptr(), kv.first, kv.second) != 0) throw py::error_already_set();
  if (PyObject_GenericSetAttr(obj.ptr(), k.dict, d.ptr()) != 0) throw py::error_already_set();
  return obj;
}

// The buffers of Observer::sweep (one per thread).
struct Sweep {
  pinocchio::container::aligned_vector<pinocchio::Motion> ov;  // world velocities
  pinocchio::container::aligned_vector<pinocchio::Force> H, G;  // subtree momentum, gravity
  explicit Sweep(std::size_t njoints = 0) : ov(njoints), H(njoints), G(njoints) {}
};

struct Observer {
  Model model, model0, gmodel;  // the robot, without gravity (M·v), with the payload (g)
  Data data, data0, gdata;
  // every joint 1-DOF (nq = nv = 1): p, Cᵀ·v (and g, where the payload model has the same
  // kinematics) in one O(n) sweep instead of the Coriolis matrix (Observer::sweep)
  bool sweepable = false, sweep_g = false;
  Sweep sw;
  Vec p_buf, tau_g;
  int nq, nv;
  Vec gain, zero, r, p_prev, u_prev, decay, c_p, c_u, u, r_new;
  double h_last = -1.0;
  bool first = true;
  // the armed per-stream fast path (Observer::fast): constants of the input checks
  bool armed = false;
  double t_prev = -kInf, jump_at = 0.0;
  Vec q_bound, dq_bound, max_signal, inv_limit, tau_buf;
  int refresh = -1;  // samples left before the Python side must refresh its std (-1: never)
  int steps = 0;     // samples the fast path took since it was armed
  double gap_limit = kInf, t_valid = kInf;
  bool sig_tau = true;
  py::object est_cls, std_obj, last_r;
  // the drive's friction law (currents → joint torques), bound by set_drive
  bool drive = false, stribeck = false;
  double inv_eps = 0.0;
  Vec gains, coulomb, viscous, strib_delta, strib_k;

  Observer(const std::string &robot, const std::string &gravity, CArr k)
      : model(load_model(robot)), model0(model), gmodel(load_model(gravity)) {
    model0.gravity.setZero();
    data = Data(model);
    data0 = Data(model0);
    gdata = Data(gmodel);
    nq = model.nq;
    nv = model.nv;
    if (gmodel.nv != nv || gmodel.nq != nq) throw std::invalid_argument("gravity model size");
    if (k.ndim() != 1 || k.shape(0) != nv) throw std::invalid_argument("gain needs nv values");
    gain = Eigen::Map<const Vec>(k.data(), nv);
    zero = Vec::Zero(nv);
    inv_limit = Vec::Zero(nv);
    tau_buf = Vec::Zero(nv);
    p_buf = tau_g = Vec::Zero(nv);
    sweepable = true;
    for (pinocchio::JointIndex j = 1; j < model.joints.size(); ++j)
      sweepable = sweepable && model.joints[j].nq() == 1 && model.joints[j].nv() == 1;
    sweep_g = sweepable && gmodel.njoints == model.njoints;
    for (pinocchio::JointIndex j = 1; sweep_g && j < model.joints.size(); ++j)
      sweep_g = gmodel.parents[j] == model.parents[j] &&
                gmodel.joints[j].shortname() == model.joints[j].shortname() &&
                gmodel.jointPlacements[j] == model.jointPlacements[j];
    sw = Sweep(model.joints.size());
    reset();
  }

  // p = M(q)·v, Cᵀ(q, v)·v and, with sweep_g, g(q), without the Coriolis matrix: with H_j the
  // momentum of the subtree of joint j and G_j its weight's wrench (world frame, about the
  // origin), S_j its axis and v_λ(j) its parent's velocity (world),
  //   p_j = S_j·H_j,   (Cᵀ·v)_j = ∂T/∂q_j = −(S_j × v_λ(j))·H_j,   g_j = −S_j·G_j,
  // Cᵀ·v being the gradient of the kinetic energy T = ½·vᵀ·M·v for any C with Ṁ = C + Cᵀ
  // (Pinocchio's). Two passes over the joints (world-frame Jacobian columns from
  // computeJointJacobians), not the O(n²) Coriolis matrix.
  template <class Q, class V>
  void sweep(Data &d, Data &gd, Sweep &b, const Q &q, const V &v, double *p, double *ctv,
             double *g) const {
    using pinocchio::Force;
    using pinocchio::Motion;
    pinocchio::computeJointJacobians(model, d, q);
    const auto grav = gmodel.gravity.linear();
    const std::size_t nj = model.joints.size();
    b.ov[0].setZero();
    for (std::size_t j = 1; j < nj; ++j) {
      const int iv = model.idx_vs[j];
      const Motion S(d.J.col(iv));
      b.ov[j] = b.ov[model.parents[j]] + S * v[iv];
      b.H[j] = d.oMi[j].act(model.inertias[j]) * b.ov[j];
      if (sweep_g) {
        const auto &I = gmodel.inertias[j];
        const Eigen::Vector3d c = d.oMi[j].act(I.lever());
        const Eigen::Vector3d f = I.mass() * grav;
        b.G[j] = Force(f, c.cross(f));
      }
    }
    for (std::size_t j = nj - 1; j >= 1; --j) {
      const int iv = model.idx_vs[j];
      const Motion S(d.J.col(iv));
      const std::size_t up = model.parents[j];
      p[iv] = S.dot(b.H[j]);
      ctv[iv] = -S.cross(b.ov[up]).dot(b.H[j]);
      if (sweep_g) g[iv] = -S.dot(b.G[j]);
      if (up > 0) {
        b.H[up] += b.H[j];
        if (sweep_g) b.G[up] += b.G[j];
      }
    }
    if (!sweep_g) {
      pinocchio::computeGeneralizedGravity(gmodel, gd, q);
      std::copy(gd.g.data(), gd.g.data() + nv, g);
    }
  }

  void reset() {
    r = p_prev = u_prev = decay = c_p = c_u = u = r_new = Vec::Zero(nv);
    h_last = -1.0;
    first = true;
    disarm();
  }

  // u = τ + C(q,v)ᵀ·v − g(q) and p = M(q)·v (in p_buf), for one sample.
  template <class Q, class V, class T>
  void terms(const Q &q, const V &v, const T &tau) {
    if (sweepable) {
      sweep(data, gdata, sw, q, v, p_buf.data(), u.data(), tau_g.data());
      u += tau;
      u -= tau_g;
      return;
    }
    pinocchio::computeCoriolisMatrix(model, data, q, v);
    pinocchio::computeGeneralizedGravity(gmodel, gdata, q);
    pinocchio::rnea(model0, data0, q, zero, v);
    u.noalias() = data.C.transpose() * v;
    u += tau;
    u -= gdata.g;
    p_buf = data0.tau;
  }

  void coefficients(double h) {
    if (std::abs(h - h_last) > 1e-9 * h) {  // time-stamp jitter below 1e-9 reuses them
      h_last = h;
      decay = (-gain * h).array().exp();
      c_p = (1.0 - decay.array()) / h;
      c_u = 1.0 - decay.array();
    }
  }

  // One sample at interval h (0 for the first); false (state unchanged) if not finite.
  template <class Q, class V, class T>
  bool advance_impl(double h, const Q &q, const V &v, const T &tau) {
    terms(q, v, tau);
    const Vec &p = p_buf;
    if (h > 0.0) {
      coefficients(h);
      r_new = decay.cwiseProduct(r) + c_p.cwiseProduct(p - p_prev) - c_u.cwiseProduct(u_prev);
    } else {
      r_new = r;
    }
    if (!r_new.allFinite() || !u.allFinite()) return false;
    r.swap(r_new);
    p_prev = p;
    u_prev = u;
    first = false;
    return true;
  }

  py::object advance(double h, CArr q, CArr v, CArr tau) {
    if (q.ndim() != 1 || q.shape(0) != nq || v.ndim() != 1 || v.shape(0) != nv ||
        tau.ndim() != 1 || tau.shape(0) != nv)
      throw std::invalid_argument("q, v, tau: wrong sizes");
    Eigen::Map<const Vec> Q(q.data(), nq), V(v.data(), nv), T(tau.data(), nv);
    if (!advance_impl(h, Q, V, T)) return py::none();
    return to_array(r);
  }

  void set_drive(CArr g, CArr fc, CArr fv, double eps_inv, CArr sd, CArr sk) {
    drive = true;
    gains = Eigen::Map<const Vec>(g.data(), nv);
    coulomb = Eigen::Map<const Vec>(fc.data(), nv);
    viscous = Eigen::Map<const Vec>(fv.data(), nv);
    inv_eps = eps_inv;
    stribeck = sd.size() == nv;
    if (stribeck) {
      strib_delta = Eigen::Map<const Vec>(sd.data(), nv);
      strib_k = Eigen::Map<const Vec>(sk.data(), nv);
    }
  }

  // k·i − τ_f(q̇), DriveModel's law (inputs.JointTorqueInput.torque), for one sample.
  void law(const double *raw, const double *v, double *tau) const {
    for (int i = 0; i < nv; ++i) {
      const double s = std::tanh(v[i] * inv_eps);
      double level = coulomb[i];
      if (stribeck) level = strib_delta[i] * std::exp(v[i] * v[i] * strib_k[i]) + coulomb[i];
      tau[i] = gains[i] * raw[i] - (level * s + viscous[i] * v[i]);
    }
  }

  // The drive's law over (nv,) or (N, nv) arrays (the Python path and the batch use it, so
  // every path computes the torques alike).
  py::array_t<double> torque(CArr raw, CArr v) const {
    if (!drive) throw std::invalid_argument("no drive law was set");
    if (raw.size() != v.size() || raw.size() % nv != 0 || raw.ndim() != v.ndim())
      throw std::invalid_argument("torque: raw and v need the same (…, nv) shape");
    std::vector<py::ssize_t> shape(raw.shape(), raw.shape() + raw.ndim());
    py::array_t<double> out(shape);
    const py::ssize_t n = raw.size() / nv;
    const double *rp = raw.data(), *vp = v.data();
    double *o = out.mutable_data();
    for (py::ssize_t k = 0; k < n; ++k) law(rp + k * nv, vp + k * nv, o + k * nv);
    return out;
  }

  // Arm the fast path: the stream's clock, the input checks' constants (inputs.py), the
  // estimate's std and class (samples.ExternalTorqueEstimate).
  void arm(double t, double jump, CArr qb, CArr dqb, double maxs, CArr inv_lim, int refr,
           double gap_lim, double valid_from, py::object std_value, py::object cls, bool tau) {
    for (const CArr *a : {&qb, &dqb, &inv_lim})
      if (a->ndim() != 1 || a->shape(0) != nv) throw std::invalid_argument("arm: nv values");
    armed = true;
    steps = 0;
    t_prev = t;
    jump_at = jump;
    q_bound = Eigen::Map<const Vec>(qb.data(), nv);  // per joint (inputs.plausible_bounds)
    dq_bound = Eigen::Map<const Vec>(dqb.data(), nv);
    max_signal = Vec::Constant(nv, maxs);
    inv_limit = Eigen::Map<const Vec>(inv_lim.data(), nv);
    refresh = refr;
    gap_limit = gap_lim;
    t_valid = valid_from;
    std_obj = std::move(std_value);
    est_cls = std::move(cls);
    sig_tau = tau;
  }
  void disarm() {
    armed = false;
    steps = 0;
  }

  // The whole steady-state sample; false when the Python path must take it (a malformed,
  // implausible or out-of-range sample, a stamp out of order or far ahead, the std refresh):
  // then nothing was changed, and the Python path decides and says why.
  bool take(py::handle t_obj, py::handle q, py::handle dq, py::handle raw, double &t,
            double &h) {
    if (!armed || refresh == 0 || !PyFloat_CheckExact(t_obj.ptr())) return false;
    t = PyFloat_AS_DOUBLE(t_obj.ptr());
    h = t - t_prev;
    if (!(h > 0.0 && h <= jump_at)) return false;
    const double *qp = plain_vector(q, nq), *vp = plain_vector(dq, nv),
                 *rp = plain_vector(raw, nv);
    if (qp == nullptr || vp == nullptr || rp == nullptr) return false;
    if (!within(qp, nq, q_bound) || !within(vp, nv, dq_bound) || !within(rp, nv, max_signal))
      return false;
    Eigen::Map<const Vec> Q(qp, nq), V(vp, nv), RAW(rp, nv);
    if (drive) {
      law(rp, vp, tau_buf.data());
    } else {
      tau_buf = RAW;
    }
    if (!(tau_buf.cwiseProduct(inv_limit).squaredNorm() < 1.0)) return false;
    if (!advance_impl(h, Q, V, tau_buf)) return false;
    t_prev = t;
    if (refresh > 0) --refresh;
    ++steps;
    last_r = to_array(r);
    return true;
  }

  // MomentumObserver.step's fast path: (r, std, gap, valid) or None.
  py::object fast(py::handle t, py::handle q, py::handle dq, py::handle raw) {
    double tk = 0.0, h = 0.0;
    if (!take(t, q, dq, raw, tk, h)) return py::none();
    return py::make_tuple(last_r, std_obj, h > gap_limit, tk >= t_valid);
  }

  // MomentumObserver.update's fast path: the ExternalTorqueEstimate of a JointSample, or None.
  py::object update(py::handle sample) {
    if (!armed || refresh == 0) return py::none();
    const Keys &k = keys();
    py::object t = attr(sample, k.t), q = attr(sample, k.q), dq = attr(sample, k.dq);
    py::object raw = attr(sample, sig_tau ? k.tau : k.current);
    double tk = 0.0, h = 0.0;
    if (!take(t, q, dq, raw, tk, h)) return py::none();
    return estimate(t, tk, h);
  }

  // The ExternalTorqueEstimate of the sample take() just took (object.__new__(cls) and its
  // __dict__ set directly: the class is a frozen dataclass).
  py::object estimate(py::handle t, double tk, double h) const {
    const Keys &k = keys();
    return make(est_cls, {{k.t, t.ptr()},
                          {k.tau_ext, last_r.ptr()},
                          {k.std, std_obj.ptr()},
                          {k.gap, h > gap_limit ? Py_True : Py_False},
                          {k.valid, tk >= t_valid ? Py_True : Py_False},
                          {k.ood, Py_False},
                          {k.restarted, Py_False}});
  }

  static py::object attr(py::handle obj, PyObject *name) {
    PyObject *value = PyObject_GetAttr(obj.ptr(), name);
    if (value == nullptr) throw py::error_already_set();
    return py::reinterpret_steal<py::object>(value);
  }

  // Batch: samples k = 0..N-1 continuing the stream (t_prev: the previous sample's stamp,
  // ignored before the first sample): every sample's terms (OpenMP, one Data per thread),
  // then the recurrence with the per-sample rule for the coefficients. The caller checked
  // the stamps (increasing, no clock jump). Returns the (N, nv) estimates, or None with the
  // state unchanged if a value is not finite (the caller replays per sample and reports it).
  py::object run(double t_before, CArr t, CArr Qa, CArr Va, CArr Ta, int threads) {
    const py::ssize_t n = Qa.shape(0);
    if (Qa.ndim() != 2 || Qa.shape(1) != nq || Va.ndim() != 2 || Va.shape(0) != n ||
        Va.shape(1) != nv || Ta.ndim() != 2 || Ta.shape(0) != n || Ta.shape(1) != nv ||
        t.ndim() != 1 || t.shape(0) != n)
      throw std::invalid_argument("run: wrong sizes");
    py::array_t<double> out({n, static_cast<py::ssize_t>(nv)});
    if (n == 0) return out;
    const double *Qp = Qa.data(), *Vp = Va.data(), *Tp = Ta.data(), *tp = t.data();
    Eigen::MatrixXd U(nv, n), P(nv, n);
    bool ok = true;
    {
      py::gil_scoped_release release;
#pragma omp parallel num_threads(team(threads, n)) reduction(&& : ok)
      {
        Data dl(model), d0l(model0), gdl(gmodel);
        Sweep bl(model.joints.size());
        Vec gl(nv);
#pragma omp for schedule(static)
        for (py::ssize_t k = 0; k < n; ++k) {
          Eigen::Map<const Vec> Q(Qp + k * nq, nq), V(Vp + k * nv, nv), T(Tp + k * nv, nv);
          if (sweepable) {
            sweep(dl, gdl, bl, Q, V, P.col(k).data(), U.col(k).data(), gl.data());
            U.col(k) += T;
            U.col(k) -= gl;
            ok = ok && U.col(k).allFinite() && P.col(k).allFinite();
            continue;
          }
          pinocchio::computeCoriolisMatrix(model, dl, Q, V);
          pinocchio::computeGeneralizedGravity(gmodel, gdl, Q);
          pinocchio::rnea(model0, d0l, Q, zero, V);
          U.col(k).noalias() = dl.C.transpose() * V;
          U.col(k) += T;
          U.col(k) -= gdl.g;
          P.col(k) = d0l.tau;
          ok = ok && U.col(k).allFinite() && P.col(k).allFinite();
        }
      }
    }
    if (!ok) return py::none();
    const Vec r0 = r, pp0 = p_prev, up0 = u_prev, dec0 = decay, cp0 = c_p, cu0 = c_u;
    const double h0 = h_last;
    const bool first0 = first;
    double *o = out.mutable_data();
    double before = t_before;
    for (py::ssize_t k = 0; k < n; ++k) {
      if (!first) {
        const double h = tp[k] - before;
        coefficients(h);
        if (k == 0) {
          r_new = decay.cwiseProduct(r) + c_p.cwiseProduct(P.col(0) - p_prev) -
                  c_u.cwiseProduct(u_prev);
        } else {
          r_new = decay.cwiseProduct(r) + c_p.cwiseProduct(P.col(k) - P.col(k - 1)) -
                  c_u.cwiseProduct(U.col(k - 1));
        }
        r.swap(r_new);
      }
      first = false;
      before = tp[k];
      std::copy(r.data(), r.data() + nv, o + k * nv);
    }
    if (!r.allFinite()) {  // put everything back
      r = r0, p_prev = pp0, u_prev = up0, decay = dec0, c_p = cp0, c_u = cu0;
      h_last = h0, first = first0;
      return py::none();
    }
    p_prev = P.col(n - 1);
    u_prev = U.col(n - 1);
    disarm();
    return out;
  }

  // The floor of a benchmark: the three Pinocchio calls alone, from C++.
  void floor(CArr q, CArr v) {
    Eigen::Map<const Vec> Q(q.data(), nq), V(v.data(), nv);
    pinocchio::computeCoriolisMatrix(model, data, Q, V);
    pinocchio::computeGeneralizedGravity(gmodel, gdata, Q);
    pinocchio::rnea(model0, data0, Q, zero, V);
  }

  py::array_t<double> state() const {  // r, p_prev, u_prev (for tests)
    py::array_t<double> out({3, nv});
    double *o = out.mutable_data();
    std::copy(r.data(), r.data() + nv, o);
    std::copy(p_prev.data(), p_prev.data() + nv, o + nv);
    std::copy(u_prev.data(), u_prev.data() + nv, o + 2 * nv);
    return out;
  }
};

}  // namespace fs_observer

// The collision detector's steady per-sample step (no collision active, a valid estimate):
// threshold features and their envelope (forcesense/sensorless/events/thresholds.py,
// ThresholdFeatures), θ, the standstill channel, the level, the 5 ms average, the onset, the
// debounce count and the baseline (CollisionDetector._step in events/collision.py). A sample
// that would declare a collision, or any other case, is declined with the state unchanged and
// the Python path takes it; that path reads and writes this state through get/set_state.
#pragma once

#include <pinocchio/algorithm/regressor.hpp>

#include "common.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace fs_detector {

namespace py = pybind11;
using pinocchio::Data;
using pinocchio::Model;
using Vec = Eigen::VectorXd;
using Mat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using CArr = py::array_t<double, py::array::c_style>;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

struct State {  // NaN for a time that is None; size 0 for an array that is None
  double t = kNaN;  // the detector's last time
  // ThresholdFeatures
  double f_t = kNaN, f_dt = -1.0, f_decay = -1.0, f_a = -1.0;
  Mat env, now;  // (rows, nv), or 0 rows before the first sample
  Vec dq_prev, fddq;
  // CollisionDetector
  double count = 0, n_base = 0, still = 0.0, moved = 0.0, onset_t = kNaN;
  Vec thr_rest, base, smooth, base_q, acc;
};

inline Vec vec_of(const CArr &a, py::ssize_t n, const char *what) {
  if (a.size() != n) throw std::invalid_argument(std::string(what) + ": wrong size");
  return Eigen::Map<const Vec>(a.data(), n);
}

inline py::array_t<double> arr_of(const Vec &v) {
  py::array_t<double> out(v.size());
  std::copy(v.data(), v.data() + v.size(), out.mutable_data());
  return out;
}

struct Detector {
  bool has_model;
  Model model;
  Data data;
  int nv, rows;
  Mat c_rows;  // (rows, nv)
  Vec abs_pi, mass_on_com, still_thr, zero;
  double release, still_velocity, baseline_time, still_grace, onset_fraction;
  int debounce;
  bool localizer;
  bool active = false;  // a collision is active: the Python path takes every sample
  State s, saved;
  // the fields of the CollisionState the Python side keeps (from its last event)
  py::object onset = py::none(), detected_at = py::none(), latency = py::none(), cls;
  py::object events = py::int_(0);
  Vec ratio, thr, dev_thr, dev, tmp, tmp2;
  double level = 0.0;
  std::vector<int> alarm;

  Detector(const std::string &robot, int nv_, CArr c, double release_time, CArr pi_abs,
           CArr pi_mass, double still_v, double baseline, double grace, CArr thr_still,
           double onset_frac, int debounce_, bool with_localizer, py::object state_cls)
      : has_model(!robot.empty()), nv(nv_), cls(std::move(state_cls)) {
    if (has_model) {
      model = parsed_model(robot);
      data = Data(model);
      if (model.nv != nv) throw std::invalid_argument("detector: model size");
      abs_pi = vec_of(pi_abs, 10 * nv, "abs_pi");
      mass_on_com = vec_of(pi_mass, 10 * nv, "mass_on_com");
    }
    rows = has_model ? 5 : 3;
    if (c.ndim() != 2 || c.shape(0) != rows || c.shape(1) != nv)
      throw std::invalid_argument("detector: c_rows must be (rows, nv)");
    c_rows = Eigen::Map<const Mat>(c.data(), rows, nv);
    release = release_time;
    still_velocity = still_v;  // NaN: no standstill channel
    baseline_time = baseline;
    still_grace = grace;
    still_thr = vec_of(thr_still, nv, "still_thr");
    onset_fraction = onset_frac;
    debounce = debounce_;
    localizer = with_localizer;
    zero = Vec::Zero(nv);
    reset();
  }

  void reset() {
    s = State();
    s.thr_rest = s.base = s.smooth = s.base_q = s.acc = zero;
    onset = detected_at = latency = py::none();
    events = py::int_(0);
    active = false;
  }

  // The model rows of φ: |Y(q, q̇, q̈)|·|π| and |Y|·(m on m·c).
  template <class V, class A>
  void model_rows(Data &d, const V &q, const V &dq, const A &ddq, Vec &row3, Vec &row4) const {
    const auto &Y = pinocchio::computeJointTorqueRegressor(model, d, q, dq, ddq);
    row3.noalias() = Y.cwiseAbs() * abs_pi;
    row4.noalias() = Y.cwiseAbs() * mass_on_com;
  }

  // The q̈ the features will use for samples k0..k1 (the filter of features() replayed on
  // copies of its state), then their model rows in parallel, into pre (k1 − k0, 2, nv).
  void precompute(const double *tp, const double *qp, const double *vp, const double *ddq,
                  py::ssize_t k0, py::ssize_t k1, int threads, std::vector<double> &pre,
                  std::vector<double> &acc) const {
    const py::ssize_t m = k1 - k0;
    pre.resize(static_cast<size_t>(m * 2 * nv));
    acc.resize(static_cast<size_t>(m * nv));
    double f_t = s.f_t, f_dt = s.f_dt, f_a = s.f_a;
    Vec fddq = s.fddq, dq_prev = s.dq_prev;
    for (py::ssize_t k = k0; k < k1; ++k) {
      Eigen::Map<const Vec> DQ(vp + k * nv, nv);
      double dt = std::isnan(f_t) ? 0.0 : tp[k] - f_t;
      if (dt < 0) {
        dq_prev.resize(0), fddq.resize(0), f_dt = -1.0, dt = 0.0;
      }
      if (dt != f_dt) f_dt = dt, f_a = std::exp(-dt / 0.01);
      double *out = acc.data() + (k - k0) * nv;
      if (ddq == nullptr) {
        if (dq_prev.size() == 0 || dt <= 0 || fddq.size() != nv) {
          fddq = zero;
        } else {
          fddq = f_a * fddq + ((1 - f_a) / dt) * (DQ - dq_prev);
        }
        std::copy(fddq.data(), fddq.data() + nv, out);
      } else {
        std::copy(ddq + k * nv, ddq + (k + 1) * nv, out);
      }
      dq_prev = DQ;
      f_t = tp[k];
    }
#pragma omp parallel num_threads(team(threads, m))
    {
      Data d(model);
      Vec r3(nv), r4(nv);
#pragma omp for schedule(static)
      for (py::ssize_t k = k0; k < k1; ++k) {
        Eigen::Map<const Vec> Q(qp + k * nv, nv), DQ(vp + k * nv, nv);
        Eigen::Map<const Vec> A(acc.data() + (k - k0) * nv, nv);
        model_rows(d, Q, DQ, A, r3, r4);
        double *o = pre.data() + (k - k0) * 2 * nv;
        std::copy(r3.data(), r3.data() + nv, o);
        std::copy(r4.data(), r4.data() + nv, o + nv);
      }
    }
  }

  // φ (rows, nv), exactly as ThresholdFeatures.__call__ (its envelope is s.env).
  template <class V>
  void features(double t, const V &q, const V &dq, const double *ddq_in,
                const double *pre = nullptr) {
    double dt = std::isnan(s.f_t) ? 0.0 : t - s.f_t;
    if (dt < 0) {  // a new segment: start afresh
      s.f_t = kNaN;
      s.env.resize(0, nv);
      s.dq_prev.resize(0);
      s.fddq.resize(0);
      s.f_dt = s.f_decay = s.f_a = -1.0;
      dt = 0.0;
    }
    if (dt != s.f_dt) {
      s.f_dt = dt;
      s.f_a = std::exp(-dt / 0.01);
      s.f_decay = release > 0 ? std::exp(-dt / release) : 0.0;
    }
    const double *ddq = ddq_in;
    if (ddq == nullptr) {
      if (s.dq_prev.size() == 0 || dt <= 0 || s.fddq.size() != nv) {
        s.fddq = zero;
      } else {
        const double a = s.f_a;
        s.fddq = a * s.fddq + ((1 - a) / dt) * (dq - s.dq_prev);
      }
      ddq = s.fddq.data();
    }
    s.dq_prev = dq;
    Mat *now = &s.now;
    double decay = s.f_decay;
    const bool first = s.env.rows() == 0;
    if (first) {
      s.env = Mat::Ones(rows, nv);
      s.now = Mat::Ones(rows, nv);
      now = &s.env;
      decay = 0.0;
    }
    Eigen::Map<const Vec> DDQ(ddq, nv);
    now->row(1) = dq.cwiseAbs().transpose();
    now->row(2) = DDQ.cwiseAbs().transpose();
    if (has_model && pre != nullptr) {  // computed ahead, in parallel (run)
      now->row(3) = Eigen::Map<const Eigen::RowVectorXd>(pre, nv);
      now->row(4) = Eigen::Map<const Eigen::RowVectorXd>(pre + nv, nv);
    } else if (has_model) {
      model_rows(data, q, dq, DDQ, tmp, tmp2);
      now->row(3) = tmp.transpose();
      now->row(4) = tmp2.transpose();
    }
    if (!first) {
      if (decay > 0.0) {
        s.env.bottomRows(rows - 1) *= decay;
        s.env = s.env.cwiseMax(s.now);
      } else {
        s.env = s.now;
      }
    }
    s.f_t = t;
  }

  // The steady step on raw pointers; false (state unchanged) when the Python path must take
  // the sample. Leaves level, alarm and thr for the caller. ok: the estimate is valid (an
  // invalid one moves only the features and the standstill clock, as in the Python step).
  bool advance(double t, const double *qp, const double *dqp, const double *ddq,
               const double *taup, const double *pre = nullptr, bool ok = true) {
    if (active || (!std::isnan(s.t) && !(t > s.t))) return false;
    Eigen::Map<const Vec> Q(qp, nv), DQ(dqp, nv), T(taup, nv);
    saved = s;
    const double dt = std::isnan(s.t) ? 0.0 : t - s.t;
    s.t = t;
    features(t, Q, DQ, ddq, pre);
    const Mat &phi = s.env;
    thr = (phi.row(0).cwiseProduct(c_rows.row(0))).transpose();
    for (int r = 1; r < rows; ++r) thr += (phi.row(r).cwiseProduct(c_rows.row(r))).transpose();
    if (ok) {
      ratio = T.cwiseAbs().cwiseQuotient(thr);
    } else {
      ratio = zero;
    }
    dev_thr = thr;
    bool have_dev = false;
    bool armed = s.still >= baseline_time;
    if (!std::isnan(still_velocity)) {
      if (phi.row(1).maxCoeff() < still_velocity) {
        if (s.still == 0.0) s.n_base = 0;
        s.still = s.still + std::max(dt, 1e-9);
        s.moved = 0.0;
        if (s.still >= baseline_time) s.thr_rest = thr;
      } else if (armed && s.moved < still_grace) {
        s.moved += dt;
      } else {
        s.still = 0.0;
      }
      armed = s.still >= baseline_time;
      if (armed && ok) {
        dev_thr = thr.cwiseMin(still_thr + (thr - s.thr_rest).cwiseMax(0.0));
        dev = (T - s.base).cwiseAbs().cwiseQuotient(dev_thr);
        have_dev = true;
        ratio = ratio.cwiseMax(dev);
      }
    } else if (armed) {
      dev_thr = thr.cwiseMin(still_thr + (thr - s.thr_rest).cwiseMax(0.0));
    }
    level = ratio[0];
    for (int j = 1; j < nv; ++j) level = std::max(level, ratio[j]);
    alarm.clear();
    if (level > 1.0)
      for (int j = 0; j < nv; ++j)
        if (ratio[j] > 1.0) alarm.push_back(j);
    if (!ok) return true;  // no average, onset, count or baseline on an invalid estimate
    const double a = std::exp(-dt / 0.005);
    s.smooth = a * s.smooth + (1 - a) * T;
    if (localizer) {
      Eigen::Map<const Vec> ACC(ddq == nullptr ? s.fddq.data() : ddq, nv);
      s.acc = a * s.acc + (1 - a) * ACC;
    }
    if (!have_dev) dev = (T - s.base).cwiseAbs().cwiseQuotient(dev_thr);
    if (dev.maxCoeff() < onset_fraction) {
      s.onset_t = kNaN;
    } else if (std::isnan(s.onset_t)) {
      s.onset_t = t;
    }
    s.count = alarm.empty() ? 0 : s.count + 1;
    if (s.count == 0) {
      s.n_base += 1;
      const double rate = std::max(1.0 / s.n_base, dt / baseline_time);
      s.base = s.base + (T - s.base) * rate;
      if (localizer) s.base_q = s.base_q + (Q - s.base_q) * rate;
    }
    if (s.count >= debounce) {  // a collision: the Python path declares it
      s = saved;
      return false;
    }
    return true;
  }

  // The steady step; None (state unchanged) when the Python path must take the sample.
  py::object step(double t, CArr q, CArr dq, py::object ddq_obj, CArr tau, bool ok) {
    if (q.size() != nv || dq.size() != nv || tau.size() != nv) return py::none();
    const double *ddq = nullptr;
    CArr ddq_arr;
    if (!ddq_obj.is_none()) {
      ddq_arr = ddq_obj.cast<CArr>();
      if (ddq_arr.size() != nv) return py::none();
      ddq = ddq_arr.data();
    }
    if (!advance(t, q.data(), dq.data(), ddq, tau.data(), nullptr, ok)) return py::none();
    return state(t);
  }

  // The CollisionState of the sample advance() just took (a frozen dataclass filled without
  // __init__, as the Python path does).
  py::object state(double t) const {
    py::tuple joints(alarm.size());
    for (size_t i = 0; i < alarm.size(); ++i) joints[i] = py::int_(alarm[i]);
    py::object state = cls.attr("__new__")(cls);
    py::dict d = state.attr("__dict__");
    d["t"] = t;
    d["detected"] = false;
    d["onset"] = onset;
    d["detected_at"] = detected_at;
    d["latency"] = latency;
    d["joints"] = joints;
    d["level"] = level;
    d["threshold"] = arr_of(thr);
    d["isolation"] = py::none();
    d["event"] = events;
    d["identification"] = py::none();
    return state;
  }

  // Steady steps over samples start..stop−1 of whole arrays (the monitor's batch): the levels
  // into `level_out`; returns the first sample the Python path must take (stop: none).
  static constexpr py::ssize_t kChunk = 4096, kMinAhead = 64;
  py::ssize_t run(CArr t, CArr Q, CArr DQ, py::object DDQ, CArr TAU,
                  py::array_t<bool, py::array::c_style> ok, py::array_t<double> level_out,
                  py::ssize_t start, py::ssize_t stop, int threads) {
    const py::ssize_t n = t.size();
    if (Q.size() != n * nv || DQ.size() != n * nv || TAU.size() != n * nv || ok.size() != n ||
        level_out.size() != n)
      throw std::invalid_argument("detector run: wrong sizes");
    const double *ddq = nullptr;
    CArr ddq_arr;
    if (!DDQ.is_none()) {
      ddq_arr = DDQ.cast<CArr>();
      if (ddq_arr.size() != n * nv) throw std::invalid_argument("detector run: ddq size");
      ddq = ddq_arr.data();
    }
    const double *tp = t.data(), *qp = Q.data(), *vp = DQ.data(), *taup = TAU.data();
    const bool *okp = ok.data();
    double *lv = level_out.mutable_data();
    std::vector<double> pre, acc;
    if (stop > n || start < 0) throw std::invalid_argument("detector run: bad range");
    py::ssize_t k = start;
    while (k < stop) {
      py::ssize_t k1 = std::min(stop, k + kChunk);  // their model rows computed ahead
      const bool ahead = has_model && k1 - k >= kMinAhead;
      if (ahead) {
        py::gil_scoped_release release;
        precompute(tp, qp, vp, ddq, k, k1, threads, pre, acc);
      }
      for (py::ssize_t j = k; j < k1; ++j) {
        const double *a = ddq == nullptr ? nullptr : ddq + j * nv;
        const double *p = ahead ? pre.data() + (j - k) * 2 * nv : nullptr;
        if (!advance(tp[j], qp + j * nv, vp + j * nv, a, taup + j * nv, p, okp[j])) return j;
        lv[j] = level;
      }
      k = k1;
    }
    return stop;
  }

  void set_event(py::object on, py::object at, py::object lat, py::object count, bool now) {
    onset = std::move(on), detected_at = std::move(at), latency = std::move(lat);
    events = std::move(count);
    active = now;
  }

  static py::object opt_arr(const Vec &v) {
    return v.size() == 0 ? py::object(py::none()) : py::object(arr_of(v));
  }
  static py::object opt_mat(const Mat &m) {
    if (m.rows() == 0) return py::none();
    py::array_t<double> out({m.rows(), m.cols()});
    std::copy(m.data(), m.data() + m.size(), out.mutable_data());
    return out;
  }
  static py::object opt_time(double t) {
    return std::isnan(t) ? py::object(py::none()) : py::object(py::float_(t));
  }

  // (t, f_t, f_dt, f_decay, f_a, env, now, dq_prev, fddq, count, n_base, still, moved,
  //  onset_t, thr_rest, base, smooth, base_q, acc): None where the Python side has None.
  py::tuple get_state() const {
    return py::make_tuple(opt_time(s.t), opt_time(s.f_t), s.f_dt, s.f_decay, s.f_a,
                          opt_mat(s.env), opt_mat(s.now), opt_arr(s.dq_prev), arr_of(s.fddq),
                          static_cast<int>(s.count), static_cast<int>(s.n_base), s.still,
                          s.moved, opt_time(s.onset_t), arr_of(s.thr_rest), arr_of(s.base),
                          arr_of(s.smooth), arr_of(s.base_q), arr_of(s.acc));
  }

  void set_state(py::tuple st) {
    if (st.size() != 19) throw std::invalid_argument("set_state: 19 fields");
    auto time = [](py::handle h) { return h.is_none() ? kNaN : h.cast<double>(); };
    auto vec = [this](py::handle h, bool any) {
      if (h.is_none()) return Vec(0);
      CArr a = h.cast<CArr>();
      if (!any && a.size() != nv) throw std::invalid_argument("set_state: nv values");
      return Vec(Eigen::Map<const Vec>(a.data(), a.size()));
    };
    auto mat = [this](py::handle h) {
      if (h.is_none()) return Mat(0, nv);
      CArr a = h.cast<CArr>();
      if (a.ndim() != 2 || a.shape(0) != rows || a.shape(1) != nv)
        throw std::invalid_argument("set_state: (rows, nv) envelope");
      return Mat(Eigen::Map<const Mat>(a.data(), rows, nv));
    };
    s.t = time(st[0]);
    s.f_t = time(st[1]);
    s.f_dt = st[2].cast<double>();
    s.f_decay = st[3].cast<double>();
    s.f_a = st[4].cast<double>();
    s.env = mat(st[5]);
    s.now = mat(st[6]);
    s.dq_prev = vec(st[7], false);
    s.fddq = vec(st[8], true);
    s.count = st[9].cast<int>();
    s.n_base = st[10].cast<int>();
    s.still = st[11].cast<double>();
    s.moved = st[12].cast<double>();
    s.onset_t = time(st[13]);
    s.thr_rest = vec(st[14], false);
    s.base = vec(st[15], false);
    s.smooth = vec(st[16], false);
    s.base_q = vec(st[17], false);
    s.acc = vec(st[18], false);
  }
};

inline void bind(py::module_ &mod) {
  py::class_<Detector>(mod, "Detector")
      .def(py::init<const std::string &, int, CArr, double, CArr, CArr, double, double, double,
                    CArr, double, int, bool, py::object>())
      .def("reset", &Detector::reset)
      .def_property_readonly("t", [](const Detector &d) { return Detector::opt_time(d.s.t); })
      .def("step", &Detector::step)
      .def("run", &Detector::run)
      .def("set_event", &Detector::set_event)
      .def("get_state", &Detector::get_state)
      .def("set_state", &Detector::set_state);
}

}  // namespace fs_detector

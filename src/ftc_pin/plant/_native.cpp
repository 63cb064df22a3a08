// The plant engine's fused integration step, compiled: ftc_pin.plant._native.
//
// The same operations, in the same order, as PinocchioEngine._advance_fused and the
// kernels of ftc_pin/plant/integrators.py (joint_input, stage_input, _combine, _euler),
// with the ABA that pinocchio.aba runs: the explicit instantiation for
// Eigen::Ref<const VectorXd> arguments in the pin wheel's libpinocchio_default, declared
// extern by PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION (every call below passes Refs, so no
// copy of ABA is compiled here; tests/test_native.py checks the symbol is imported). A
// period is one call from Python instead of four ABA calls and four kernel calls.
// tests/test_native.py holds the two paths equal bit for bit.
//
// Built by CMakeLists.txt at install against the pin wheel's headers and libraries
// (and cmeel-eigen's headers); ftc_pin/plant/native.py loads it, or says why not.

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/multibody.hpp>

#include <boost/python.hpp>
#include <eigenpy/eigenpy.hpp>

#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace bp = boost::python;

namespace {

using Model = pinocchio::Model;
using Data = pinocchio::Data;
using Vec = Eigen::VectorXd;
using RefV = Eigen::Ref<Vec>;
using CRefV = const Eigen::Ref<const Vec>&;

// numpy's sign of one float: -1, 0 (either zero) or 1, and NaN for NaN (terms.sign)
inline double sign(double x) { return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : (x == 0.0 ? 0.0 : x)); }

// the C library's sin; for a non-finite x, x - x (integrators._sin)
inline double csin(double x) { return std::isfinite(x) ? std::sin(x) : x - x; }

// p1 / (1 + exp(-p2 (v + p3))) - c, exp's overflow as inf (disturbances.sigmoid)
inline double sigmoid(double v, double p1, double p2, double p3, double c) {
  const double x = -p2 * (v + p3);
  const double e = !(x > 709.0) ? std::exp(x) : std::numeric_limits<double>::infinity();
  return p1 / (1.0 + e) - c;
}

void check(const char* what, Eigen::Index got, Eigen::Index want) {
  if (got != want) {
    std::ostringstream msg;
    msg << "ftc_pin.plant._native: " << what << " has " << got << " elements, expected " << want;
    throw std::invalid_argument(msg.str());
  }
}

// The fused step of one plant: its input model (the paper's sine, the sigmoid friction,
// the URDF friction) and its integrator, fixed when the engine is made.
class FusedStep {
 public:
  FusedStep(int nv, int substeps, bool rk4, CRefV amp, CRefV sig, bool has_sig, CRefV damping,
            CRefV coulomb, bool friction)
      : n_(nv), substeps_(substeps), rk4_(rk4), amp_(amp), sig_(sig), has_sig_(has_sig),
        damping_(damping), coulomb_(coulomb), friction_(friction) {
    if (nv < 1) throw std::invalid_argument("ftc_pin.plant._native: nv < 1");
    if (substeps < 1) throw std::invalid_argument("ftc_pin.plant._native: substeps < 1");
    check("amp", amp.size(), n_);
    check("sig", sig.size(), 4 * n_);
    check("damping", damping.size(), n_);
    check("coulomb", coulomb.size(), n_);
  }

  // (q, v) after `substeps` plant steps of dt / substeps under the held tau, into q_out, v_out
  void advance(const Model& model, Data& data, CRefV q0, CRefV v0, CRefV tau, double dt,
               RefV q_out, RefV v_out) const {
    const Eigen::Index n = n_;
    check("the model's nq", model.nq, n);
    check("the model's nv", model.nv, n);
    // a data of this model (pinocchio's own asserts are off in a release build)
    if (static_cast<Eigen::Index>(data.joints.size()) != model.njoints ||
        data.ddq.size() != model.nv || data.M.rows() != model.nv)
      throw std::invalid_argument("ftc_pin.plant._native: the data is not the model's");
    check("q", q0.size(), n);
    check("v", v0.size(), n);
    check("tau", tau.size(), n);
    check("q_out", q_out.size(), n);
    check("v_out", v_out.size(), n);
    Vec q = q0, v = v0, u(n), q2(n), v2(n), q3(n), v3(n), q4(n), v4(n), a1(n), a2(n), a3(n);
    const double h = dt / substeps_;
    // the wheel's instantiation: ABA on Eigen::Ref<const VectorXd>, LOCAL convention
    const auto aba = [&model, &data](const Vec& qq, const Vec& vv, const Vec& uu) -> const Vec& {
      const Eigen::Ref<const Vec> rq(qq), rv(vv), ru(uu);
      return pinocchio::aba(model, data, rq, rv, ru, pinocchio::Convention::LOCAL);
    };
    for (int s = 0; s < substeps_; ++s) {
      for (Eigen::Index i = 0; i < n; ++i) u[i] = input(tau, i, v[i]);
      a1 = aba(q, v, u);
      if (!rk4_) {
        for (Eigen::Index i = 0; i < n; ++i) {  // semi-implicit Euler (integrators._euler)
          v2[i] = v[i] + h * a1[i];
          q2[i] = q[i] + h * v2[i];
        }
        q.swap(q2);
        v.swap(v2);
        continue;
      }
      const double h2 = 0.5 * h;
      for (Eigen::Index i = 0; i < n; ++i) {  // integrators.stage_input
        q2[i] = q[i] + h2 * v[i];
        v2[i] = v[i] + h2 * a1[i];
        u[i] = input(tau, i, v2[i]);
      }
      a2 = aba(q2, v2, u);
      for (Eigen::Index i = 0; i < n; ++i) {
        q3[i] = q[i] + h2 * v2[i];
        v3[i] = v[i] + h2 * a2[i];
        u[i] = input(tau, i, v3[i]);
      }
      a3 = aba(q3, v3, u);
      for (Eigen::Index i = 0; i < n; ++i) {
        q4[i] = q[i] + h * v3[i];
        v4[i] = v[i] + h * a3[i];
        u[i] = input(tau, i, v4[i]);
      }
      const Vec& a4 = aba(q4, v4, u);  // data.ddq: no ABA after it
      const double h6 = h / 6.0;
      for (Eigen::Index i = 0; i < n; ++i) {  // integrators._combine
        const double qn = q[i] + h6 * (v[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]);
        const double vn = v[i] + h6 * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i]);
        q[i] = qn;
        v[i] = vn;
      }
    }
    q_out = q;
    v_out = v;
  }

 private:
  // joint i's tau + (-tau_f(v) + amp sin(v)) - (damping v + coulomb sgn v) (integrators._input)
  double input(CRefV tau, Eigen::Index i, double v) const {
    double x = tau[i];
    const double a = amp_[i];
    if (has_sig_) {  // phi_1, phi_2, phi_3 and the rest value: 4 rows of n, flat
      double d = -sigmoid(v, sig_[i], sig_[n_ + i], sig_[2 * n_ + i], sig_[3 * n_ + i]);
      if (a >= 0.0) d = d + a * csin(v);
      x = x + d;
    } else if (a >= 0.0) {
      x = x + a * csin(v);
    }
    if (friction_) x = x - (damping_[i] * v + coulomb_[i] * sign(v));
    return x;
  }

  Eigen::Index n_;
  int substeps_;
  bool rk4_;
  Vec amp_, sig_;
  bool has_sig_;
  Vec damping_, coulomb_;
  bool friction_;
};

}  // namespace

BOOST_PYTHON_MODULE(_native) {
  eigenpy::enableEigenPy();
  bp::scope().attr("PINOCCHIO_VERSION") = FTC_PIN_PINOCCHIO_VERSION;
  bp::scope().attr("SOURCE_SHA256") = FTC_PIN_SOURCE_SHA256;
  bp::class_<FusedStep>(
      "FusedStep",
      "The fused plant step of one plant (PinocchioEngine's fast path), compiled",
      bp::init<int, int, bool, CRefV, CRefV, bool, CRefV, CRefV, bool>(
          (bp::arg("nv"), bp::arg("substeps"), bp::arg("rk4"), bp::arg("amp"), bp::arg("sig"),
           bp::arg("has_sig"), bp::arg("damping"), bp::arg("coulomb"), bp::arg("friction"))))
      .def("advance", &FusedStep::advance,
           (bp::arg("self"), bp::arg("model"), bp::arg("data"), bp::arg("q"), bp::arg("v"),
            bp::arg("tau"), bp::arg("dt"), bp::arg("q_out"), bp::arg("v_out")),
           "(q, v) after the plant steps of one period dt, into q_out and v_out");
}

#include "erk.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "vsfc/util/errors.hpp"

namespace vsfc {

namespace {

// Dormand-Prince 5(4): nodes, stages, the 5th-order weights (the last stage row, FSAL) and the
// error weights b - b_hat (Hairer, Norsett and Wanner, Table II.5.2).
constexpr double c2 = 1.0 / 5, c3 = 3.0 / 10, c4 = 4.0 / 5, c5 = 8.0 / 9;
constexpr double a21 = 1.0 / 5;
constexpr double a31 = 3.0 / 40, a32 = 9.0 / 40;
constexpr double a41 = 44.0 / 45, a42 = -56.0 / 15, a43 = 32.0 / 9;
constexpr double a51 = 19372.0 / 6561, a52 = -25360.0 / 2187, a53 = 64448.0 / 6561,
                 a54 = -212.0 / 729;
constexpr double a61 = 9017.0 / 3168, a62 = -355.0 / 33, a63 = 46732.0 / 5247, a64 = 49.0 / 176,
                 a65 = -5103.0 / 18656;
constexpr double a71 = 35.0 / 384, a73 = 500.0 / 1113, a74 = 125.0 / 192, a75 = -2187.0 / 6784,
                 a76 = 11.0 / 84;
constexpr double e1 = 71.0 / 57600, e3 = -71.0 / 16695, e4 = 71.0 / 1920, e5 = -17253.0 / 339200,
                 e6 = 22.0 / 525, e7 = -1.0 / 40;
// Dense output of order 4 (Hairer's DOPRI5 code, contd5).
constexpr double d1 = -12715105075.0 / 11282082432.0, d3 = 87487479700.0 / 32700410799.0,
                 d4 = -10690763975.0 / 1880347072.0, d5 = 701980252875.0 / 199316789632.0,
                 d6 = -1453857185.0 / 822651844.0, d7 = 69997945.0 / 29380423.0;

// Bogacki-Shampine 3(2) (1989), FSAL: 3rd-order weights and the error weights b - b_hat.
constexpr double bs_b1 = 2.0 / 9, bs_b2 = 1.0 / 3, bs_b3 = 4.0 / 9;
constexpr double bs_e1 = 2.0 / 9 - 7.0 / 24, bs_e2 = 1.0 / 3 - 1.0 / 4, bs_e3 = 4.0 / 9 - 1.0 / 3,
                 bs_e4 = -1.0 / 8;

// Step-size control (Hairer's defaults): PI with beta = 0.04, safety 0.9, step ratio within
// [0.2, 10].
constexpr double kBeta = 0.04, kSafe = 0.9;
constexpr double kFacMin = 0.2, kFacMax = 10.0;
constexpr double kEps = std::numeric_limits<double>::epsilon();

}  // namespace

ExplicitRk::ExplicitRk(const Eigen::VectorXd& y0, const Eigen::VectorXd& atol, double rtol,
                       int nroots, Rhs f, Roots g, void* user, long max_steps, Method method)
    : method_(method),
      expo1_((method == Method::kBogackiShampine ? 1.0 / 3 : 0.2) - kBeta * 0.75),
      n_(static_cast<int>(y0.size())),
      nroots_(nroots),
      f_(f),
      g_(g),
      user_(user),
      max_steps_(max_steps),
      rtol_(rtol) {
  if (n_ > kMaxStates || nroots_ > kMaxRoots || atol.size() != y0.size())
    throw RuntimeFailure(fmt::format("ExplicitRk: {} states / {} roots exceed {} / {}", n_, nroots_,
                                     kMaxStates, kMaxRoots));
  y_ = y0;
  atol_ = atol;
  y1_.setZero(n_);
  ytmp_.setZero(n_);
  err_.setZero(n_);
  k1_given_.setZero(n_);
  for (Vec& k : k_) k.setZero(n_);
}

bool ExplicitRk::stage(double t, const Vec& y, Vec& k) {
  ++counters_.rhs_evals;
  return f_(t, y.data(), k.data(), user_) == 0 && k.allFinite();
}

void ExplicitRk::eval_roots(double t, const double* y, double* g) {
  ++counters_.root_evals;
  g_(t, y, g, user_);
}

double ExplicitRk::error_norm(const Vec& err) const {
  double s = 0;
  for (int i = 0; i < n_; ++i) {
    const double sc = atol_[i] + rtol_ * std::max(std::abs(y_[i]), std::abs(y1_[i]));
    const double r = err[i] / sc;
    s += r * r;
  }
  return std::sqrt(s / n_);
}

void ExplicitRk::dense(double theta, Vec& out) const {
  const double th1 = 1.0 - theta;
  if (method_ == Method::kBogackiShampine) {  // cubic Hermite on y0, y1, k1, k4: order 3
    const double h00 = (1 + 2 * theta) * th1 * th1, h10 = theta * th1 * th1,
                 h01 = theta * theta * (3 - 2 * theta), h11 = -theta * theta * th1;
    for (int i = 0; i < n_; ++i)
      out[i] = h00 * y_[i] + h10 * h_ * k_[0][i] + h01 * y1_[i] + h11 * h_ * k_[6][i];
    return;
  }
  for (int i = 0; i < n_; ++i) {
    const double ydiff = y1_[i] - y_[i];
    const double bspl = h_ * k_[0][i] - ydiff;
    const double rc4 = ydiff - h_ * k_[6][i] - bspl;
    const double rc5 = h_ * (d1 * k_[0][i] + d3 * k_[2][i] + d4 * k_[3][i] + d5 * k_[4][i] +
                             d6 * k_[5][i] + d7 * k_[6][i]);
    out[i] = y_[i] + theta * (ydiff + th1 * (bspl + theta * (rc4 + th1 * rc5)));
  }
}

ExplicitRk::Stop ExplicitRk::advance(double& t, double t_end, int* root_dir) {
  for (int i = 0; i < nroots_; ++i) root_dir[i] = 0;
  if (t_end - t <= 4 * kEps * std::max(std::abs(t), std::abs(t_end))) {
    t = t_end;
    return Stop::kReached;
  }
  // The root functions depend on the state and the contact mode only, not on the torque: where
  // the end of the last step still stands (fsal_valid_: no event, no moved state or surface
  // since), its values are those at t.
  const bool roots_known = fsal_valid_;
  // The right-hand side may have changed at t (a new held torque): the first stage afresh.
  if (first_given_) {
    k_[0] = k1_given_;
    first_given_ = false;
  } else if (!stage(t, y_, k_[0])) {
    throw RuntimeFailure(fmt::format("the plant's right-hand side failed at t = {:.6f} s", t));
  }
  fsal_valid_ = false;
  if (!roots_known) eval_roots(t, y_.data(), g0_.data());
  double h = h_next_ > 0 ? h_next_ : t_end - t;
  bool rejected = false;
  int failures = 0;
  for (long steps = 0;; ++steps) {
    if (steps >= max_steps_)
      throw RuntimeFailure(fmt::format(
          "integrator failed at t = {:.6f} s: more than {} steps within one position period "
          "(too much work: gains or stiffness far outside what this loop can follow)",
          t, max_steps_));
    if (h_max_ > 0) h = std::min(h, h_max_);
    const double remaining = t_end - t;
    const bool last = t + 1.01 * h >= t_end;
    const double hs = last ? remaining : h;
    if (hs <= 16 * kEps * std::abs(t))
      throw RuntimeFailure(fmt::format(
          "integrator failed at t = {:.6f} s: the step size underflowed ({:.3g} s)", t, hs));
    bool ok = true;
    if (method_ == Method::kBogackiShampine) {
      ytmp_ = y_ + hs * (0.5 * k_[0]);
      ok = ok && stage(t + 0.5 * hs, ytmp_, k_[1]);
      ytmp_ = y_ + hs * (0.75 * k_[1]);
      ok = ok && stage(t + 0.75 * hs, ytmp_, k_[2]);
      y1_ = y_ + hs * (bs_b1 * k_[0] + bs_b2 * k_[1] + bs_b3 * k_[2]);
      ok = ok && stage(t + hs, y1_, k_[6]);
    } else {
      ytmp_ = y_ + hs * a21 * k_[0];
      ok = ok && stage(t + c2 * hs, ytmp_, k_[1]);
      ytmp_ = y_ + hs * (a31 * k_[0] + a32 * k_[1]);
      ok = ok && stage(t + c3 * hs, ytmp_, k_[2]);
      ytmp_ = y_ + hs * (a41 * k_[0] + a42 * k_[1] + a43 * k_[2]);
      ok = ok && stage(t + c4 * hs, ytmp_, k_[3]);
      ytmp_ = y_ + hs * (a51 * k_[0] + a52 * k_[1] + a53 * k_[2] + a54 * k_[3]);
      ok = ok && stage(t + c5 * hs, ytmp_, k_[4]);
      ytmp_ = y_ + hs * (a61 * k_[0] + a62 * k_[1] + a63 * k_[2] + a64 * k_[3] + a65 * k_[4]);
      ok = ok && stage(t + hs, ytmp_, k_[5]);
      y1_ = y_ + hs * (a71 * k_[0] + a73 * k_[2] + a74 * k_[3] + a75 * k_[4] + a76 * k_[5]);
      ok = ok && stage(t + hs, y1_, k_[6]);
    }
    if (!ok) {
      // A failed evaluation (forward dynamics without a positive definite inertia, NaN) is
      // retried with a quarter of the step, as CVODE does with a recoverable failure.
      if (++failures > 10)
        throw RuntimeFailure(fmt::format(
            "integrator failed at t = {:.6f} s: the plant's right-hand side failed 10 times in "
            "a row (the arm's inertia matrix is not positive definite or a state is not finite)",
            t));
      h = 0.25 * hs;
      rejected = true;
      ++counters_.rejected;
      continue;
    }
    failures = 0;
    if (method_ == Method::kBogackiShampine)
      err_ = hs * (bs_e1 * k_[0] + bs_e2 * k_[1] + bs_e3 * k_[2] + bs_e4 * k_[6]);
    else
      err_ = hs * (e1 * k_[0] + e3 * k_[2] + e4 * k_[3] + e5 * k_[4] + e6 * k_[5] + e7 * k_[6]);
    const double err = error_norm(err_);
    const double fac11 = std::pow(err, expo1_);
    double fac = fac11 / std::pow(facold_, kBeta);
    fac = std::clamp(fac / kSafe, 1.0 / kFacMax, 1.0 / kFacMin);
    double h_new = hs / fac;
    if (!(err <= 1.0)) {  // NaN is rejected too
      h = hs / std::min(1.0 / kFacMin, fac11 / kSafe);
      if (!std::isfinite(h) || !(h > 0)) h = 0.25 * hs;
      rejected = true;
      ++counters_.rejected;
      continue;
    }
    // Accepted.
    ++counters_.steps;
    facold_ = std::max(err, 1e-4);
    if (rejected) h_new = std::min(h_new, hs);
    rejected = false;
    t0_ = t;
    h_ = hs;
    h_last_ = hs;
    // A step cut short to land on t_end says nothing against the step proposed before it.
    h_next_ = last && hs < h ? std::max(h_new, h) : h_new;
    eval_roots(t + hs, y1_.data(), g1_.data());
    int found = -1;
    for (int i = 0; i < nroots_; ++i)
      if (g0_[static_cast<size_t>(i)] != 0 &&
          (g1_[static_cast<size_t>(i)] == 0 ||
           (g0_[static_cast<size_t>(i)] < 0) != (g1_[static_cast<size_t>(i)] < 0)))
        found = i;
    if (found < 0) {
      t = last ? t_end : t + hs;
      y_ = y1_;
      k_[0] = k_[6];
      g0_ = g1_;
      fsal_valid_ = true;
      if (last) return Stop::kReached;
      h = h_next_;
      continue;
    }
    // A root within the step: the Illinois method on the dense output, to CVODE's tolerance
    // 100 eps (|t| + |h|) in time. [a, b] brackets the earliest sign change.
    double a = 0, b = 1;
    std::array<double, kMaxRoots> ga = g0_, gb = g1_;
    const double ttol = 100 * kEps * (std::abs(t) + std::abs(hs)) / hs;
    int kept = 0;    // the end that stayed in the last iteration: -1 a, +1 b
    Vec& ym = err_;  // scratch: the error estimate is no longer needed
    // The weights halve for every repeat of the same end (Illinois); after 40 secant steps the
    // rest is bisection, which bounds the work at about 40 + log2(1 / ttol) evaluations.
    double wa_scale = 1, wb_scale = 1;
    for (int iter = 0; b - a > ttol; ++iter) {
      double theta = b;
      for (int i = 0; i < nroots_; ++i) {
        const size_t u = static_cast<size_t>(i);
        if (gb[u] != 0 && (ga[u] < 0) == (gb[u] < 0)) continue;
        const double wa = ga[u] * wa_scale, wb = gb[u] * wb_scale;
        const double s = gb[u] == 0 ? b : a + (b - a) * wa / (wa - wb);
        theta = std::min(theta, s);
      }
      if (iter >= 40) theta = 0.5 * (a + b);
      // Keep the trial point strictly inside, off the ends by a tenth of the tolerance.
      theta = std::clamp(theta, a + 0.1 * ttol, b - 0.1 * ttol);
      dense(theta, ym);
      eval_roots(t + theta * hs, ym.data(), gm_.data());
      bool sign_change = false;
      for (int i = 0; i < nroots_; ++i) {
        const size_t u = static_cast<size_t>(i);
        if (ga[u] != 0 && (gm_[u] == 0 || (ga[u] < 0) != (gm_[u] < 0))) sign_change = true;
      }
      if (sign_change) {
        wa_scale = kept == -1 ? 0.5 * wa_scale : 1.0;  // a stays again: halve its weight
        wb_scale = 1.0;
        b = theta, gb = gm_, kept = -1;
      } else {
        wb_scale = kept == 1 ? 0.5 * wb_scale : 1.0;
        wa_scale = 1.0;
        a = theta, ga = gm_, kept = 1;
      }
    }
    for (int i = 0; i < nroots_; ++i) {
      const size_t u = static_cast<size_t>(i);
      if (ga[u] != 0 && (gb[u] == 0 || (ga[u] < 0) != (gb[u] < 0)))
        root_dir[i] = gb[u] > ga[u] ? 1 : -1;
    }
    if (b >= 1.0) {
      y_ = y1_;
      t = last ? t_end : t + hs;
    } else {
      dense(b, ym);
      y_ = ym;
      t = t0_ + b * hs;
    }
    fsal_valid_ = false;
    return Stop::kRoot;
  }
}

}  // namespace vsfc

#include "kinoreach/closed_form.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <utility>

#include "kinoreach/errors.hpp"
#include "kinoreach/tolerances.hpp"

namespace kinoreach {

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();
}  // namespace

ClosedFormSet::ClosedFormSet(PathDynamics dyn, ConstantRows rows, double beta_floor,
                             std::vector<double> v_max)
    : dyn_(std::move(dyn)), rows_(std::move(rows)), beta_floor_(beta_floor),
      v_max_(std::move(v_max)) {
  KINOREACH_REQUIRE(rows_.nv == dyn_.nv(), "rows",
                    "expected rows of nv = " + std::to_string(dyn_.nv()) +
                        " joints (the cache's), got " + std::to_string(rows_.nv));
  KINOREACH_REQUIRE(std::isfinite(beta_floor_) && beta_floor_ >= 0.0, "beta_floor",
                    "must be finite and >= 0, got " + repr(beta_floor_));
  KINOREACH_REQUIRE(v_max_.empty() || v_max_.size() == dyn_.nv(), "v_max",
                    "expected none or " + std::to_string(dyn_.nv()) + " values, got " +
                        std::to_string(v_max_.size()));
  for (std::size_t i = 0; i < v_max_.size(); ++i) {
    KINOREACH_REQUIRE(v_max_[i] > 0.0, "v_max",  // inf disables a joint; NaN fails here
                      "must be > 0, got " + repr(v_max_[i]) + " at index " + std::to_string(i));
  }
}

ClosedFormSet::Point::Point(const ClosedFormSet& x)
    : raw(5 * x.nv()), v(x.n_rows()), work(x.n_rows()), D(x.n_rows()), A(x.n_rows()) {}

void ClosedFormSet::at(double s, std::size_t k, Point& p) const noexcept {
  const std::size_t nv = rows_.nv;
  p.s = s;
  dyn_.values_in(k, s, kDq * nv, 6 * nv, p.raw.data());
  p.v.fill(p.raw.data(), nv, rows_.n_blocks);
}

void ClosedFormSet::candidates(Point& p, double y) const noexcept {
  const std::size_t nv = rows_.nv, k = rows_.rows();
  for (std::size_t a = 0; a < k; a += nv) {  // one group of nv rows at a time
    double scale = 0.0;
    for (std::size_t i = a; i < a + nv; ++i) scale = std::max(scale, std::fabs(p.v.M[i]));
    const double thresh = tol::ZERO_INERTIA_RTOL * scale;
    for (std::size_t i = a; i < a + nv; ++i) {
      const double m = p.v.M[i];
      if (std::fabs(m) <= thresh) {  // zero inertia: no bound on s̈ from this row
        p.D[i] = -kInf;
        p.A[i] = kInf;
        continue;
      }
      const double rest = p.v.g[i] + p.v.C[i] * y;  // eqs. (2)-(3): s̈ = (τ − g − C ṡ²) / M
      if (m > 0.0) {
        p.A[i] = (rows_.hi[i] - rest) / m;
        p.D[i] = (rows_.lo[i] - rest) / m;
      } else {
        p.A[i] = (rows_.lo[i] - rest) / m;
        p.D[i] = (rows_.hi[i] - rest) / m;
      }
    }
  }
}

void ClosedFormSet::row_candidates(const Point& p, std::size_t k, double y, double& D,
                                   double& A) const noexcept {
  const std::size_t nv = rows_.nv, a = (k / nv) * nv;
  const double m = p.v.M[k];
  double scale = 0.0;
  for (std::size_t i = a; i < a + nv; ++i) scale = std::max(scale, std::fabs(p.v.M[i]));
  if (std::fabs(m) <= tol::ZERO_INERTIA_RTOL * scale) {
    D = -kInf;
    A = kInf;
    return;
  }
  const double rest = p.v.g[k] + p.v.C[k] * y;
  if (m > 0.0) {
    A = (rows_.hi[k] - rest) / m;
    D = (rows_.lo[k] - rest) / m;
  } else {
    A = (rows_.lo[k] - rest) / m;
    D = (rows_.hi[k] - rest) / m;
  }
}

void ClosedFormSet::bounds_sq(Point& p, double& lo, double& up) const noexcept {
  torque_sq_envelope(rows_, p.v, beta_floor_, p.work, lo, up);
  const double* dq = p.raw.data();  // q' leads the raw values
  for (std::size_t i = 0; i < v_max_.size(); ++i) {
    const double rate = std::fabs(dq[i]);
    if (rate > 0.0) {
      const double r = v_max_[i] / rate;
      up = std::min(up, r * r);
    }
  }
}

}  // namespace kinoreach

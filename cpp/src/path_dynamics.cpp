#include "kinoreach/path_dynamics.hpp"

#include <algorithm>
#include <cmath>
#include <string>
#include <utility>

#include "kinoreach/errors.hpp"

namespace kinoreach {

void require_finite(const double* x, std::size_t n, const std::string& field) {
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(x[i])) {
      throw InvalidInput(field, "must be finite, got " + repr(x[i]) + " at index " +
                                    std::to_string(i));
    }
  }
}

PathDynamics::PathDynamics(std::vector<double> coef, std::vector<double> starts,
                           std::vector<double> half, std::vector<double> centres,
                           std::size_t degree, std::size_t width, double s_lo, double s_hi)
    : nv_(width / 6), width_(width), degree_(degree), n_panels_(starts.size()),
      s_lo_(s_lo), s_hi_(s_hi), starts_(std::move(starts)), half_(std::move(half)),
      centres_(std::move(centres)) {
  KINOREACH_REQUIRE(width_ > 0 && width_ % 6 == 0, "cache.coef",
          "expected 6 nv columns [q, q', q'', M, C, g], got " + std::to_string(width_));
  KINOREACH_REQUIRE(n_panels_ > 0, "cache.starts", "expected at least one panel, got none");
  KINOREACH_REQUIRE(half_.size() == n_panels_, "cache.half",
          "expected " + std::to_string(n_panels_) + " values, got " +
              std::to_string(half_.size()));
  KINOREACH_REQUIRE(centres_.size() == n_panels_, "cache.centres",
          "expected " + std::to_string(n_panels_) + " values, got " +
              std::to_string(centres_.size()));
  const std::size_t terms = degree_ + 1;
  KINOREACH_REQUIRE(coef.size() == terms * n_panels_ * width_, "cache.coef",
          "expected " + std::to_string(terms) + " x " + std::to_string(n_panels_) + " x " +
              std::to_string(width_) + " values, got " + std::to_string(coef.size()));
  require_finite(coef.data(), coef.size(), "cache.coef");
  require_finite(starts_.data(), n_panels_, "cache.starts");
  require_finite(half_.data(), n_panels_, "cache.half");
  require_finite(centres_.data(), n_panels_, "cache.centres");
  KINOREACH_REQUIRE(std::isfinite(s_lo_), "cache.s_lo", "must be finite, got " + repr(s_lo_));
  KINOREACH_REQUIRE(std::isfinite(s_hi_), "cache.s_hi", "must be finite, got " + repr(s_hi_));
  for (std::size_t k = 0; k < n_panels_; ++k) {
    KINOREACH_REQUIRE(half_[k] > 0.0, "cache.half",
            "must be > 0, got " + repr(half_[k]) + " at index " + std::to_string(k));
    KINOREACH_REQUIRE(k == 0 || starts_[k] > starts_[k - 1], "cache.starts",
            "must increase strictly, got " + repr(starts_[k]) + " after " +
                repr(k ? starts_[k - 1] : 0.0) + " at index " + std::to_string(k));
  }
  for (std::size_t k = 0; k < n_panels_; ++k) {
    KINOREACH_REQUIRE(centres_[k] > starts_[k] && centres_[k] < starts_[k] + 2.0 * half_[k],
            "cache.centres",
            "must lie inside its panel, got " + repr(centres_[k]) + " at index " +
                std::to_string(k));
  }
  KINOREACH_REQUIRE(s_lo_ == starts_[0], "cache.s_lo",
          "must be the first panel's start " + repr(starts_[0]) + ", got " + repr(s_lo_));
  KINOREACH_REQUIRE(s_hi_ > starts_[n_panels_ - 1], "cache.s_hi",
          "must be beyond the last panel's start " + repr(starts_[n_panels_ - 1]) +
              ", got " + repr(s_hi_));

  // panel-major copies; the derivative coefficients as the reference forms them:
  // coef[d] * (degree − d) / half, for the q'', M, C, g columns
  const std::size_t w4 = 4 * nv_;
  coef_.resize(n_panels_ * terms * width_);
  dcoef_.resize(n_panels_ * degree_ * w4);
  for (std::size_t d = 0; d < terms; ++d) {
    for (std::size_t k = 0; k < n_panels_; ++k) {
      const double* src = coef.data() + (d * n_panels_ + k) * width_;
      std::copy(src, src + width_, coef_.begin() + static_cast<std::ptrdiff_t>(
                                                       (k * terms + d) * width_));
      if (d < degree_) {
        const double power = static_cast<double>(degree_ - d);
        double* dst = dcoef_.data() + (k * degree_ + d) * w4;
        for (std::size_t c = 0; c < w4; ++c) dst[c] = src[kDdq * nv_ + c] * power / half_[k];
      }
    }
  }
}

void PathDynamics::check_points(const double* s, std::size_t n, const char* field) const {
  for (std::size_t i = 0; i < n; ++i) {
    if (!(s[i] >= s_lo_ && s[i] <= s_hi_)) {  // also false for NaN
      throw InvalidInput(field, std::isfinite(s[i])
                                    ? "must lie in the cache's range [" + repr(s_lo_) + ", " +
                                          repr(s_hi_) + "], got " + repr(s[i]) +
                                          " at index " + std::to_string(i)
                                    : "must be finite, got " + repr(s[i]) + " at index " +
                                          std::to_string(i));
    }
  }
}

std::size_t PathDynamics::panel(double s, Side side) const noexcept {
  // searchsorted(starts, s, side) = number of starts <= s ("right") or < s ("left")
  auto it = side == Side::right ? std::upper_bound(starts_.begin(), starts_.end(), s)
                                : std::lower_bound(starts_.begin(), starts_.end(), s);
  const auto idx = static_cast<std::size_t>(it - starts_.begin());
  return idx == 0 ? 0 : std::min(idx - 1, n_panels_ - 1);
}

void PathDynamics::values_in(std::size_t k, double s, std::size_t first, std::size_t last,
                             double* out) const noexcept {
  const double u = (s - centres_[k]) / half_[k];
  const std::size_t terms = degree_ + 1;
  const double* c = coef_.data() + k * terms * width_;
  for (std::size_t j = first; j < last; ++j) out[j - first] = c[j];
  for (std::size_t d = 1; d < terms; ++d) {
    const double* cd = c + d * width_;
    for (std::size_t j = first; j < last; ++j) {
      out[j - first] = out[j - first] * u + cd[j];  // Horner: out *= u; out += c
    }
  }
}

void PathDynamics::slopes(double s, Side side, std::size_t first, std::size_t last,
                          double* out) const noexcept {
  const std::size_t k = panel(s, side);
  const double u = (s - centres_[k]) / half_[k];
  const std::size_t w4 = 4 * nv_;
  if (degree_ == 0) {  // constant panels: zero slopes
    std::fill(out, out + (last - first), 0.0);
    return;
  }
  const double* c = dcoef_.data() + k * degree_ * w4;
  for (std::size_t j = first; j < last; ++j) out[j - first] = c[j];
  for (std::size_t d = 1; d < degree_; ++d) {
    const double* cd = c + d * w4;
    for (std::size_t j = first; j < last; ++j) out[j - first] = out[j - first] * u + cd[j];
  }
}

void PathDynamics::derivatives(double s, Side side, double* out) const noexcept {
  slopes(s, side, nv_, 4 * nv_, out);
}

void PathDynamics::third(double s, Side side, double* out) const noexcept {
  slopes(s, side, 0, nv_, out);
}

}  // namespace kinoreach

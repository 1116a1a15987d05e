#include "kinoreach/controller.hpp"

#include <algorithm>
#include <cmath>
#include <string>
#include <utility>

#include "kinoreach/errors.hpp"

namespace kinoreach {

ControllerTable::ControllerTable(std::vector<double> knots, std::vector<double> coef,
                                 std::vector<double> inv_h)
    : knots_(std::move(knots)), coef_(std::move(coef)), inv_h_(std::move(inv_h)) {
  const std::size_t n = knots_.size();
  KINOREACH_REQUIRE(n >= 2, "controller.s",
                    "expected at least 2 knots, got " + std::to_string(n));
  require_finite(knots_.data(), n, "controller.s");
  for (std::size_t i = 1; i < n; ++i) {
    KINOREACH_REQUIRE(knots_[i] >= knots_[i - 1], "controller.s",
                      "knots must not decrease, got " + repr(knots_[i]) + " after " +
                          repr(knots_[i - 1]) + " (index " + std::to_string(i) + ")");
  }
  KINOREACH_REQUIRE(coef_.size() == (n - 1) * kControllerColumns, "controller.coefficients",
                    "expected (" + std::to_string(n - 1) + ", 10) values, got " +
                        std::to_string(coef_.size()));
  require_finite(coef_.data(), coef_.size(), "controller.coefficients");
  KINOREACH_REQUIRE(inv_h_.size() == n - 1, "controller.inv_h",
                    "expected " + std::to_string(n - 1) + " values (one per interval), got " +
                        std::to_string(inv_h_.size()));
  require_finite(inv_h_.data(), n - 1, "controller.inv_h");
  for (std::size_t i = 0; i + 1 < n; ++i) {
    KINOREACH_REQUIRE(inv_h_[i] >= 0.0, "controller.inv_h",
                      "must be >= 0, got " + repr(inv_h_[i]) + " at index " + std::to_string(i));
  }
}

std::size_t ControllerTable::interval(double s, std::size_t hint) const noexcept {
  const std::size_t last = knots_.size() - 2;
  // the hint's interval holds s when knots[hint] <= s < knots[hint + 1]: then it is the
  // answer of the search (the last knot <= s); at hint = last only s < knots[last + 1]
  // cannot be asked (s >= the last knot clamps to last as well)
  if (hint <= last && knots_[hint] <= s) {
    if (hint == last || s < knots_[hint + 1]) return hint;
    // the next interval: points sorted in s mostly move on by one
    if (hint + 1 == last || (hint + 1 < last && s < knots_[hint + 2])) return hint + 1;
  }
  if (std::isnan(s)) return last;  // NumPy sorts NaN after every number
  // the last knot <= s (0 if there is none), by a search without branches on the
  // data: scattered points do not stall on mispredicted comparisons
  const double* base = knots_.data();
  std::size_t len = knots_.size();
  while (len > 1) {
    const std::size_t half = len / 2;
    base = base[half] <= s ? base + half : base;
    len -= half;
  }
  return std::min(static_cast<std::size_t>(base - knots_.data()), last);
}

double ControllerTable::local(double s, std::size_t k) const noexcept {
  // t = (s − s_k) / h_k in [0, 1] (end values held outside the table)
  return std::min(std::max((s - knots_[k]) * inv_h_[k], 0.0), 1.0);
}

void ControllerTable::inner_at(std::size_t k, double t, double& zu, double& zl) const noexcept {
  const double* c = coef_.data() + k * kControllerColumns;
  const double zu_sq = c[0] + t * (c[1] + t * (c[2] + t * c[3]));
  const double zl_sq = c[4] + t * (c[5] + t * (c[6] + t * c[7]));
  const double band = c[8] + t * c[9];
  zu = std::max(std::sqrt(std::max(zu_sq, 0.0)) - band, 0.0);
  zl = std::sqrt(std::max(zl_sq, 0.0)) + band;
}

double ControllerTable::lambda_at(std::size_t k, double t, double sd) const noexcept {
  double zu, zl;
  inner_at(k, t, zu, zl);
  const double lam = (sd - zu) / std::min(zl - zu, -1e-12);  // Theorem 1: 0 on Z_u, 1 on Z_l
  return std::min(std::max(lam, 0.0), 1.0);
}

void ControllerTable::inner(double s, std::size_t k, double& zu, double& zl) const noexcept {
  inner_at(k, local(s, k), zu, zl);
}

double ControllerTable::lambda(double s, double sd, std::size_t k) const noexcept {
  return lambda_at(k, local(s, k), sd);
}

void ControllerTable::lambda_batch(const double* s, const double* sd, std::size_t n,
                                   double* out) const noexcept {
  // in blocks: first every point's interval and t, then the cubics, square roots and
  // the quotient of the block with no search in the way (they pipeline, and vectorise)
  constexpr std::size_t kBlock = 256;
  std::size_t k[kBlock];
  double t[kBlock];
  std::size_t hint = 0;
  for (std::size_t a = 0; a < n; a += kBlock) {
    const std::size_t m = std::min(kBlock, n - a);
    for (std::size_t i = 0; i < m; ++i) {
      hint = k[i] = interval(s[a + i], hint);
      t[i] = local(s[a + i], hint);
    }
    for (std::size_t i = 0; i < m; ++i) out[a + i] = lambda_at(k[i], t[i], sd[a + i]);
  }
}

void ControllerTable::inner_batch(const double* s, std::size_t n, double* zu,
                                  double* zl) const noexcept {
  constexpr std::size_t kBlock = 256;  // as lambda_batch
  std::size_t k[kBlock];
  double t[kBlock];
  std::size_t hint = 0;
  for (std::size_t a = 0; a < n; a += kBlock) {
    const std::size_t m = std::min(kBlock, n - a);
    for (std::size_t i = 0; i < m; ++i) {
      hint = k[i] = interval(s[a + i], hint);
      t[i] = local(s[a + i], hint);
    }
    for (std::size_t i = 0; i < m; ++i) inner_at(k[i], t[i], zu[a + i], zl[a + i]);
  }
}

}  // namespace kinoreach

// Condition (21) on the boundary of X through S(x) of the proof of Theorem 1, where the
// active candidate of the boundary is known, as kinoreach.reachavoid.condition evaluates
// it with kinoreach.xset.closed_form.ClosedForm.known_candidate_with_slope:
//   on V^u, a torque pair k = i·K + j: C_u² = −α_ij / β_ij with its exact s-derivative
//   (σ held at the point's signs), S = D(s, C_u) − m_u C_u, m_u = d(C_u²)/ds / (2 C_u)
//   (0 where C_u = 0), D the maximum deceleration (3);
//   on V^l, the column "rest" (C_l = 0): S = m_l C_l − A(s, 0) with m_l = 0.
// S <= 0: (21) holds (I_in); −inf where C is not finite (never reached).
#pragma once

#include <cstddef>
#include <vector>

#include "kinoreach/columns.hpp"

namespace kinoreach {

/// Scratch space of condition_known: a point of the columns and the rows' slopes.
struct ConditionWork {
  explicit ConditionWork(const SetColumns& c);
  SetColumns::Work w;
  std::vector<double> d;      // d/ds of M, C, g (3 nv)
  std::vector<double> dddq;   // q‴ (nv)
  std::vector<double> dM, dC, dg;  // the rows' slopes (K each)
};

/// The rows' s-derivatives at cw's point s into cw.dM, cw.dC, cw.dg: [dM, q'', ...],
/// [dC, q‴, ...], [dg, 0, ...] (one-sided at a panel boundary as `dir` says).
void row_slopes(const SetColumns& c, ConditionWork& cw, double s, Side dir) noexcept;

/// The pair candidate y = −α_ij / β_ij of column k = i·K + j and its s-derivative dy
/// (torque_pair_candidates, the same operations; σ held at the point's signs), NaN
/// where β_ij = 0; the rows' slopes from row_slopes.
void pair_with_slope(const SetColumns& c, const ConditionWork& cw, std::size_t k, double& y,
                     double& dy) noexcept;

/// S at s on V^u (`upper`, k a pair column < K²) or V^l (k = 0), the cache's panel on
/// the side `direction` of a panel boundary (one-sided slopes there).
double condition_known(const SetColumns& c, ConditionWork& work, bool upper, double s,
                       std::size_t k, Side direction) noexcept;

/// Whether each row has zero inertia at w's point: |M_r| <= ZERO_INERTIA_RTOL times the
/// largest |M| of its group of nv rows (K flags into out).
void zero_rows(const SetColumns& c, const SetColumns::Work& w, unsigned char* out) noexcept;

}  // namespace kinoreach

"""Tolerances with a meaning, each named once with the reason for its value.

Every module that needs one of these imports it from here; nothing else in the
package writes the literal.
"""

from __future__ import annotations

#: knots this close to a piece end of a boundary of R_ε bracket a jump of that
#: boundary (an ε offset of Algorithm 2): the controller table puts a knot on each
#: side, so linear interpolation never blends across the jump
JUMP_WIDTH = 1e-10

# ------------------------------------------------------------ the constraint set X
#: A pair whose speed coefficient |β_ij(s)| is below BETA_FLOOR_RTOL times the largest
#: max_i |C_i| · max_j |M_j| along the path is speed-independent (the problem passes
#: this ``beta_floor``): where C(s) is at the round-off level of the RNEA (e.g. a
#: stretched arm at the end of a path without gravity, where C = 0 exactly) the
#: velocity limit −α/β would be set by round-off (3.4e9 in one case) and is unbounded
#: instead; any genuine limit so removed is above 1e6 times the path's typical ones.
BETA_FLOOR_RTOL = 1e-12

#: the same floor on |β_ij| relative to the sample's own scale max|C_i| · max|M_j|:
#: β is a difference of two such products, so below this it is round-off
BETA_SAMPLE_RTOL = 1e-14

#: a speed-independent pair (β_ij ≈ 0) with α_ij below −ALPHA_RTOL · max|u0_i| · max|M_j|
#: cannot be met at any speed (X is empty there); above it α_ij < 0 is round-off
ALPHA_RTOL = 1e-12

#: A joint with |M_i(s)| ≤ ZERO_INERTIA_RTOL · max_j |M_j(s)| is treated as a
#: zero-inertia joint in A and D: it is left out of the min/max (its constraint acts
#: on the state only, through G_ij). Why it is safe: leaving joint i out changes the
#: torque it would need by |M_i| |s̈| ≤ 1e-9 · max_j |M_j| · |s̈|, i.e. a relative
#: torque error of about 1e-9, while |U_i| / |M_i| can no longer overflow (Lemma 1
#: gives max_j |M_j| ≥ α_1 > 0 under Assumption 1).
ZERO_INERTIA_RTOL = 1e-9

#: step of the one-sided differences used for boundary slopes (on one smooth piece):
#: the truncation error h·f'' and the round-off 1e-16/h of a second-order difference
#: balance near h = 1e-6 for curves of unit scale
SLOPE_STEP = 1e-6

#: two candidate curves within this relative distance are both "active" (tied); well
#: above the round-off of the closed forms, well below any visible gap
TIE_RTOL = 1e-9

#: absolute floor of the scale in :data:`TIE_RTOL` (candidates at ṡ = 0 tie absolutely)
TIE_FLOOR = 1e-12

#: tied candidates whose slopes differ by more than SLOPE_SPREAD_RTOL · (1 + |slope|)
#: meet at a kink (or a relabelling); closer slopes are one smooth curve
SLOPE_SPREAD_RTOL = 1e-9

#: accuracy in s of a kink of C_u / C_l, of a zero of some M_i and of the switch
#: bisection: a few ulps of s in [0, 1], so kinks are located to working precision
KINK_XTOL = 1e-14

#: the one-sided values of S at the ends of a smooth piece of C_u / C_l (kinks) are
#: taken this far inside the piece, beyond a kink's location error (KINK_XTOL), or
#: further where that point is of zero inertia (reachavoid.condition._inside)
END_PROBE = 4 * KINK_XTOL

#: default accuracy in s of the bracketing root finder (roots of S and of events):
#: ten ulps of s, below the 1e-12 at which results are compared
ROOT_XTOL = 1e-13

#: X is non-empty where C_l² ≤ C_u² (1 + NONEMPTY_RTOL): a touching slice (C_l = C_u
#: up to round-off of the two closed forms) is not an empty one
NONEMPTY_RTOL = 1e-12

#: scan-grid points within SCAN_GAP_RTOL · max(1, |hi|) of an end of (lo, hi) are not
#: inside it (the ends are evaluated on their own)
SCAN_GAP_RTOL = 1e-12

# ------------------------------------------------------------------- paths
#: Assumption 1 on a generic path: how many of the smallest local minima of ‖q'‖ on
#: the dense grid are refined by a bounded scalar minimisation (a zero of q' between
#: grid points sits next to one of the few smallest grid values)
ASSUMPTION1_REFINE = 5

#: Assumption 1 refinement: the s tolerance of that minimisation (far below any grid
#: spacing, so the minimum's value is resolved to the path's own accuracy)
ASSUMPTION1_XATOL = 1e-12

# ------------------------------------------------------------- closed loop
#: simulate integrates the last stretch of the path before the target slice, s in
#: [c - APPROACH_WIDTH, c], in s with ṡ² as state: coming to rest at s = c (ṡ → 0)
#: takes finite time, but in time the last float values of s next to c cannot
#: resolve the approach (a step that moves s by less than half an ulp leaves it
#: unchanged, so the run stalls a few ulps short of c). 1e-6 is far above the float
#: resolution of s yet short enough to cost a handful of steps when ṡ is large.
APPROACH_WIDTH = 1e-6

#: a controller's λ this far outside [0, 1] is rounding and is clipped; farther out
#: simulate raises (λ outside [0, 1] commands torques outside the limits, eq. (10))
LAMBDA_ROUNDING = 1e-12

#: simulate's after-the-fact check of the sampled run: slack for rounding between the
#: point evaluations the integrator's events use and the array evaluations of C_u,
#: C_l (relative) and of the torques (relative to the largest torque limit)
TRAJECTORY_CHECK_RTOL = 1e-9

#: default bound on right-hand-side evaluations of one simulate call (a DOP853 step
#: costs 12): a regular UR5 run takes a few thousand, a timeout run of 60 s at the
#: largest step 0.02 s about 40 000; the bound keeps a stalled run within ~1 min
MAX_EVALUATIONS = 1_000_000

#: torques of a sampled closed-loop run may exceed the limits by this much relative
#: to the largest limit before the run counts as "torque_limit": riding C_u within
#: simulate's leave_tol band (ṡ up to C_u (1 + 1e-6)) puts D slightly above A
TORQUE_CHECK_RTOL = 1e-6

#: simulate's last stretch integrates y = ṡ² with absolute tolerance ARC_ATOL_SCALE·atol
#: (so ṡ ≈ 3e-7 is resolved near rest with the default atol = 1e-12) and accepts ṡ²(c)
#: within atol of the target's [sd_min², sd_max²]. Much smaller and the last step into
#: s = c, where the controller's λ jumps (Z_u(c) = 0), shrinks below the float spacing of s
ARC_ATOL_SCALE = 1e-1

# ------------------------------------------------------------- trajectories
#: a forward trajectory counts as on Z_u / Z_l (and follows it) when its ṡ² is this
#: close to the boundary's, relative to max(Z², 1): the event roots of the
#: integrator are exact to about rtol = 1e-10 of y
ON_BOUNDARY_RTOL = 1e-9
#: V^u / V^l can be followed while u = d(C²/2)/ds is within [D, A] up to this
#: fraction of max(|D|, |A|, 1) (rounding of the closed-form slopes)
FOLLOW_RTOL = 1e-9
#: a requested trajectory duration is met to this relative error (root finding on α)
DURATION_RTOL = 1e-9
#: torques of a built trajectory may exceed their limits by this fraction of the
#: limit's size (the dynamics cache interpolates to 1e-10)
TRAJECTORY_TORQUE_RTOL = 1e-7

# ------------------------------------------------------------- robots and path adapters
#: Robot.with_payload: asymmetry and negative eigenvalue allowed in a user's 3x3
#: inertia matrix (kg·m²), round-off of inertias typed or computed elsewhere
PAYLOAD_INERTIA_ATOL = 1e-12

#: path_from: jump of q, q' or q'' at a breakpoint of a piecewise polynomial, relative
#: to the largest |value| of that derivative at the breakpoints, above which the path
#: is refused as not twice continuously differentiable (a C² spline's continuity
#: holds to round-off of its linear solve, ~1e-13)
PATH_C2_RTOL = 1e-8

#: path_from with callables: largest difference between a user's dq (ddq) and the
#: central difference of q (dq), relative to max |dq| (|ddq|) + 1, before the
#: derivatives are refused as inconsistent (the difference's own error is ~1e-8)
PATH_DERIVATIVE_RTOL = 1e-5

# ------------------------------------------------------------- extreme trajectories
#: two candidate accelerations D_i (or A_i) closer than this, relative to their size,
#: are tied at the probe point of flow._mode: rounding of the RNEA terms is ~1e-15
#: relative, so a gap of 1e-10 is a genuine order, not noise
MODE_TIE_RTOL = 1e-10

# ------------------------------------------------------------- chains and roadmaps
#: chain / Roadmap: largest |q_k(1) − q_{k+1}(0)| (rad, relative to max(1, |q|)) for two
#: segments to join; paths built from the same waypoints meet to rounding (~1e-15)
JUNCTION_POSITION_ATOL = 1e-9
#: chain / Roadmap: two unit tangents q'/|q'| closer than this are parallel (a smooth
#: junction): q̇ then jumps by at most this fraction of its size at the junction; above
#: it the junction is a corner and the robot must stop there
TANGENT_PARALLEL_ATOL = 1e-6
#: chain runs: an end speed of segment k mapped into segment k+1 may lie outside the next
#: set's start slice [Z_l(0), Z_u(0)] by this fraction of max(Z_u(0), 1) and is clipped
#: into it (simulate counts a target as reached within 1e-6 relative + 1e-9)
JUNCTION_SPEED_RTOL = 1e-5

# ------------------------------------------------------------- dynamics cache
#: DynamicsCache.inertia_bound: margin on Σ|c_j| (which bounds a panel polynomial for
#: |u| ≤ 1) for the rounding of evaluating it (Horner: ≤ 2·degree·1e-16 relative)
HORNER_BOUND_RTOL = 1e-12

# ------------------------------------------------------------- Algorithm 2 starts
# ------------------------------------------------------------------- Algorithm 2
#: extend: step left of (q_eff) at which Algorithm 2's start C_u(q_eff) − δ (l. 21) is
#: checked against the left limit of C_u (C_l + δ against that of C_l): 100 KINK_XTOL,
#: beyond the error with which kinks and roots of S locate q_eff, far below any
#: feature the boundary table resolves. Chord-knot splines with knots 4.7e-7 apart
#: give C_u² a step of 1.3e-3 at a knot (stress corpus, panda path 22)
LEFT_LIMIT_STEP = 1e-12

#: extend: the left limit replaces C(q_eff) only where it is inside by more than this
#: fraction of δ (a step of C there); a smooth C differs by |C'| LEFT_LIMIT_STEP, and
#: a start that much closer to V costs nothing, so ordinary paths keep their start
LEFT_LIMIT_DELTA_FRACTION = 0.01

#: extend: a trajectory of Algorithm 2 (l. 22) that meets V again within this length
#: of s is a tooth of a sawtooth: where C is steep and the flow at C − δ points into X
#: (so far always an I_in run between close path knots that the scan grid labelled
#: I_out before Definition 5 was split at knots), each T_b from C − δ meets V within
#: 1e-10 … 3e-8 of s (3875 of them on the xarm7 path of tests/test_offset_stretch.py);
#: the offset stretch C − δ is followed instead where it is viable (docs/paper_map.md,
#: departure 17)
SAWTOOTH_LENGTH = 1e-6
#: ... its viability is checked on this many points of the I_out at least (and on the
#: problem's scan grid), the last sign change refined to ROOT_XTOL by bisection
OFFSET_SCAN_POINTS = 64
#: ... where Γ is not viable either, each tooth that follows a tooth (no I_in between)
#: starts this many times further below V than the one before (δ, 2δ, 4δ, ..., at most
#: half the slice width): a tooth's length grows with its offset, so an I_out of length L
#: takes O(log(L / tooth)) teeth instead of L / tooth ∝ 1/ε. Every tooth is still a
#: trajectory of the backward flow from inside X, only lower: R_ε stays inside R
SAWTOOTH_GROWTH = 2.0
#: ... and the growth factor stops here (the half slice width caps δ long before)
SAWTOOTH_GROWTH_MAX = 2.0 ** 40

#: simulate(method="collocation"): Newton's sweeps on the Gauss collocation equations
#: stop when the estimated error left in each stage value of ṡ² is below this (relative):
#: a few ulps, so the result is the collocation solution, not an iterate of it
COLLOCATION_NEWTON_RTOL = 1e-14

"""Every regression case in one table: the data, the property checked, and why.

Each case pins a past failure on the input that showed it. A row names the data (a
waypoint file under tests/data/, or the builder that makes the problem), the property
that a regression of the fix breaks, the test functions of tests/regressions/ that
check it (``module::function``), and one line of why. The history of each case is in
git. tests/regressions/conftest.py refuses a run where a test function of this folder
is missing from the table, or a row names a function that does not exist.

Other tables of past failures: tests/test_fuzz_regressions.py (reader inputs found by
the fuzzers, data in fuzz/regressions/) and tests/model/test_path_inputs.py (hostile
path inputs).
"""

from __future__ import annotations

from typing import NamedTuple


class Case(NamedTuple):
    """One regression case."""

    id: str
    #: a file under tests/data/ (``*.csv``), or the builder of the problem
    data: str
    #: what must hold on it
    property: str
    #: the test functions that check it, ``module::function``
    tests: tuple[str, ...]
    #: the failure it pins, in one line
    why: str


_HIDDEN = "test_hidden_switch::"
_STUBS = "test_knot_stubs::"
_ENDS = "test_one_sided_ends::"
_OFFSET = "test_offset_stretch::"
_KNOTS = "test_knots::"
_PLANNER = "test_planner_paths::"
_TEETH = "test_sawtooth_growth::"
_PANDA = "test_panda_soundness::"
_FIXED = "test_fixed_payload_fastest::"
_COINCIDENT = "test_three_waypoint_kinks::"

CASES: tuple[Case, ...] = (
    Case("ur10-tangent-exit", "ur10_tangent_exit_10_waypoints.csv (10 kg at tool0)",
         "fastest from rest leaves the wrist_3 velocity limit near s = 0.3434 and reaches "
         "the target inside R_eps and X, torques within the limits by RNEA",
         ("test_tangent_exit::test_fastest_leaves_a_velocity_limit_stretch_tangentially",),
         "the flight of maximum acceleration leaving V^u starts tangent to it; its first step "
         "rounded a hair above C_u and the sweep stopped with an IntegrationError"),
    Case("ur5-narrow-excursion",
         "helpers.stress_case(777, 1, 'ur5/uniform/m=46/path0/target0', 0.01)",
         "Z_u <= C_u across the near-tangency at s = 0.0462; fastest((0, 0)) verifies",
         ("test_narrow_excursion::test_z_u_stays_below_c_u_on_a_narrow_near_tangency",),
         "a backward trajectory crossed C_u and came back between two check points of "
         "the frozen integrator; Algorithm 2's trajectories are now checked at the roots of S"),
    Case("panda-switch-inside-one-cell", "panda_hidden_switch_9_waypoints.csv",
         "the 1.2e-4 wide I_out at s = 0.82678 is found; closed loops from R_eps reach the target",
         (_HIDDEN + "test_the_narrow_i_out_is_found",
          _HIDDEN + "test_closed_loops_from_the_set_reach_the_target",
          _HIDDEN + "test_labels_follow_s_across_the_hidden_switch"),
         "a third candidate active inside one scan cell was missed and its I_out labelled I_in"),
    Case("panda-chain-of-switches", "panda_chord_31_waypoints.csv",
         "every switch of a chain 1.3e-11 wide is a kink; Z_u below full deceleration into "
         "the dip; fastest from rest passes it and matches toppra to 1e-3",
         (_HIDDEN + "test_every_switch_of_the_chain_is_a_kink",
          _HIDDEN + "test_labels_follow_s_across_the_chain",
          _HIDDEN + "test_z_u_is_below_full_deceleration_into_the_dip",
          _HIDDEN + "test_fastest_from_rest_passes_the_dip",
          _HIDDEN + "test_fastest_from_rest_to_rest_matches_toppra_on_a_grid_through_the_stubs"),
         "switches narrower than the sub-grid: only the first was found, and Z_u followed V^u "
         "down a fall no input can follow"),
    Case("xarm7-chains-of-switches", "xarm7_chord_45_waypoints.csv",
         "labels follow S across both chains; Z_u below full deceleration into both dips; "
         "fastest from rest passes them",
         (_HIDDEN + "test_labels_follow_s_across_the_chain",
          _HIDDEN + "test_z_u_is_below_full_deceleration_into_the_dip",
          _HIDDEN + "test_fastest_from_rest_passes_the_dip"),
         "the same missed chain of switches, twice on one path"),
    Case("xarm7-chain-beside-zero-inertia", "xarm7_chord_43_waypoints.csv",
         "the two switches before the zero of M_3 are kinks with the right active pairs; "
         "Z_u below full deceleration into the dip; fastest from rest passes it",
         (_HIDDEN + "test_the_chain_before_a_zero_inertia_kink_is_found",
          _HIDDEN + "test_labels_follow_s_across_the_chain",
          _HIDDEN + "test_z_u_is_below_full_deceleration_into_the_dip",
          _HIDDEN + "test_fastest_from_rest_passes_the_dip"),
         "a chain ending at a zero of inertia is found only if the zeros of inertia are "
         "found first"),
    Case("panda-fall-between-stub-knots", "panda_chord_42_waypoints.csv",
         "labels follow S between two knots 6.3e-7 apart; Z_u below full deceleration into "
         "the dip; fastest from rest reaches the target",
         (_STUBS + "test_labels_follow_s_between_the_knots",
          _STUBS + "test_z_u_is_below_full_deceleration_into_the_dip",
          _STUBS + "test_fastest_from_rest_reaches_the_target"),
         "C_u fell steeply between close knots with one candidate active, no kink marked it, "
         "and the fall was labelled I_in"),
    Case("ur10-peak-after-a-knot", "ur10_chord_40_waypoints.csv",
         "the fall after the kink at s = 0.89727114 is one I_out; its end is probed END_PROBE "
         "inside; Z_u below full deceleration into the dip; fastest from rest reaches the target",
         (_ENDS + "test_the_fall_after_the_peak_is_an_i_out",
          _ENDS + "test_the_ends_are_probed_out_of_the_zero_inertia_band",
          _ENDS + "test_labels_follow_s_at_the_piece_ends",
          _ENDS + "test_z_u_is_below_full_deceleration_into_the_dip",
          _ENDS + "test_fastest_from_rest_reaches_the_target"),
         "S at a piece's end was taken at the kink itself, with the neighbouring candidate"),
    Case("xarm7-kink-at-a-zero-of-inertia",
         "xarm7_quintic_50_waypoints.csv (quintic B-spline, uniform knots)",
         "the I_out before the kink at s = 0.07143348 is found; its end is probed outside the "
         "zero-inertia band; Z_u below full deceleration; fastest from rest reaches the target",
         (_ENDS + "test_the_i_out_before_the_zero_inertia_kink_is_found",
          _ENDS + "test_the_ends_are_probed_out_of_the_zero_inertia_band",
          _ENDS + "test_labels_follow_s_at_the_piece_ends",
          _ENDS + "test_z_u_is_below_full_deceleration_into_the_dip",
          _ENDS + "test_fastest_from_rest_reaches_the_target"),
         "S at a kink that is a zero of M_3 was taken inside the zero-inertia band, where D "
         "leaves that row out"),
    Case("xarm7-sawtooth-offset-stretch",
         "xarm7_sawtooth_30_waypoints.csv, labels of Definition 5 not split at knots",
         "the teeth are one offset stretch on Gamma = C_u - delta, forward-invariant under "
         "full deceleration; closed loops from it reach the target",
         (_OFFSET + "test_the_sawtooth_is_one_offset_stretch",
          _OFFSET + "test_offset_stretches_are_forward_invariant_under_full_deceleration",
          _OFFSET + "test_closed_loop_from_the_offset_stretch_reaches_the_target"),
         "on steep I_out stretches every trajectory of Algorithm 2 from C_u - delta was a "
         "tooth: thousands of pieces"),
    Case("xarm7-offset-stretch-left-end",
         "xarm7_sawtooth_30_waypoints.csv, labels of Definition 5 not split at knots",
         "fastest((0, 0)) verifies across the offset stretch's left end",
         (_OFFSET + "test_fastest_from_rest_crosses_the_left_end_of_an_offset_stretch",),
         "Z_u just left of a steep offset stretch was Gamma's extrapolation, below the "
         "trajectory starting on Gamma, so the profile left R_eps"),
    Case("xarm7-left-limit-starts", "xarm7_chord_45_waypoints.csv, labels not split at knots",
         "at eps = 1e-4 and 1e-5 the set has < 200 pieces and follows viable offset stretches",
         (_OFFSET + "test_left_limit_starts_take_the_offset_stretch_too",),
         "starts of line 21 on C_u's left limit built teeth without bound and raised"),
    Case("xarm7-one-sided-slopes-at-knots", "xarm7_sawtooth_30_waypoints.csv",
         "boundary_slope on each side of every knot is that spline piece's slope (RNEA "
         "differences)",
         (_KNOTS + "test_one_sided_slopes_at_knots_are_those_of_each_spline_piece",),
         "the left slope at a knot was the right panel's of the dynamics cache"),
    Case("labels-at-knots",
         "xarm7_sawtooth_30_waypoints.csv; panda_chord_31_waypoints.csv (arc-length knots)",
         "each side of every knot is labelled by the sign of S taken from that side, and "
         "every knot ends an interval",
         (_KNOTS + "test_labels_at_knots_follow_the_sign_of_S_on_each_side",),
         "S jumps at a spline's knots, so Definition 5 decided across a knot mislabels one side"),
    Case("xarm7-i_in-between-close-knots", "xarm7_sawtooth_30_waypoints.csv",
         "Z_u = C_u on the two stretches between close knots; full deceleration from V^u "
         "stays in X there; closed loops from on and below V^u reach the target",
         (_KNOTS + "test_z_u_follows_v_between_close_knots",
          _KNOTS + "test_full_deceleration_from_v_stays_in_x_between_close_knots",
          _KNOTS + "test_closed_loop_from_v_between_close_knots_reaches_the_target"),
         "I_in runs between close knots were labelled I_out and Z_u followed delta below V^u"),
    Case("panda-i_out-on-a-short-spline-piece",
         "panda_chord_31_waypoints.csv (arc-length knots)",
         "the 4.7e-7 long piece is an I_out ending at its knot, Z_u <= C_u on it, and "
         "closed loops from left of it reach the target",
         (_KNOTS + "test_an_i_out_on_a_short_spline_piece_is_found",),
         "the piece was part of one I_in, and the closed loop left X at its knot"),
    Case("ur10-mode-probe-at-a-near-stop", "examples/ur10_50_waypoints.csv",
         "the frozen mode at the zero inertia of joint 0 is joint 1's, which leads D by 1e5",
         (_PLANNER + "test_mode_probe_does_not_jump_over_the_active_joint",),
         "a fixed 1e-8 mode probe jumped over the 0.7e-8 where joint 1 leads and froze "
         "D_0 = -2.7e13"),
    Case("ur10-near-stops", "examples/ur10_50_waypoints.csv (and as a quintic B-spline)",
         "the set solves at eps = 1e-3, 1e-4 (1e-6 quintic) with every integrated piece in X "
         "at the zeros of inertia; closed loops pass the last near-stop",
         (_PLANNER + "test_ur10_csv_solves",
          _PLANNER + "test_ur10_quintic_bspline_solves",
          _PLANNER + "test_ur10_csv_closed_loop_through_the_last_near_stop"),
         "near-stops make D_i and A_i sweep decades within 1e-8 of s, and the extreme "
         "trajectories stalled (IntegrationError)"),
    Case("ur10-dips-at-zeros-of-inertia", "examples/ur10_50_waypoints.csv",
         "no I_in where S > 0; Z_u inside toppra's controllable set away from the zeros "
         "of inertia; closed loops cross the dip at s = 0.8633",
         (_PLANNER + "test_ur10_csv_no_boundary_stretch_where_s_is_positive",
          _PLANNER + "test_ur10_csv_set_inside_toppra_controllable_set",
          _PLANNER + "test_ur10_csv_closed_loops_cross_the_dip_at_the_zero_inertia_point"),
         "without the zero-inertia kinks Z_u followed C_u down into dips and closed loops "
         "left X there"),
    Case("xarm7-stub-dip", "xarm7_stub_23_waypoints.csv",
         "every integrated piece is in X at the zero of inertia near s = 0.2457; Z_u's first "
         "piece ends on V^u",
         (_PLANNER + "test_xarm7_stub_path_does_not_step_over_a_dip",),
         "the backward trajectory stepped over a C_u dip, then switched to a frozen D above A "
         "and stalled"),
    Case("panda-start-below-the-left-limit", "panda_chord_31_waypoints.csv (arc-length knots)",
         "a start of line 21 inside the rise right of a knot is delta below C_u's left limit, "
         "and T_b makes progress from it",
         (_PLANNER + "test_panda_chord_knots_algorithm_2_starts_below_the_left_limit",),
         "a start at C_u's right value was above C_u just left of the knot, and T_b made no "
         "progress"),
    Case("ur5-slope-next-to-a-knot",
         "helpers.stress_case(777, 16, 'ur5/chord/m=39/path4', 1e-3) (its cache does not "
         "converge: X is evaluated numerically)",
         "dC_u/ds within 2e-6 of the knot near s = 0.1500841 has the piece's own sign and size",
         ("test_slope_at_knots::test_numeric_slopes_next_to_a_knot_are_the_pieces_own",),
         "a one-sided difference stepped across the knot and read -6.3e5 where the piece's "
         "slope is +7.6e3, so an I_in stretch was labelled I_out (the runs of teeth below)"),
    Case("ur5-runs-of-teeth", "helpers.stress_case(777, 5, 'ur5/chord/m=39/path4/target0', 1e-4)",
         "few pieces; the offsets of a run of teeth double; Z_u is the paper's away from the "
         "teeth; full deceleration from each tooth stays in X; each tooth is a trajectory of it",
         (_TEETH + "test_a_run_of_teeth_takes_few_trajectories",
          _TEETH + "test_the_offsets_of_consecutive_teeth_grow",
          _TEETH + "test_the_set_differs_only_at_the_teeth",
          _TEETH + "test_teeth_start_where_full_deceleration_stays_in_x",
          _TEETH + "test_each_tooth_is_a_trajectory_of_full_deceleration"),
         "with delta = eps at every start a run of teeth took one trajectory per 1e-8 of s, "
         "their number growing as 1/eps"),
    Case("panda20-switch-inside-a-step", "benchmarks corpus.case_by_name('panda_20'), eps = 1e-6",
         "Z_u not above maximum deceleration integrated on Pinocchio's RNEA; braking from "
         "1e-5 below Z_u stays in X",
         (_PANDA + "test_upper_trajectories_not_above_max_deceleration",
          _PANDA + "test_braking_from_below_z_u_stays_in_x"),
         "a step cut by the event 'meets V^u' hid the switch of the frozen joint, and Z_u lay "
         "above the controllable set"),
    Case("tiny-acceleration-limits",
         "ur5 and xarm7 on a random 5-waypoint spline, acceleration limits 1e-3 ... 1e-12",
         "Z_u / sqrt(a), Z_l / sqrt(a) and s_min are the same for every a (rtol 1e-12)",
         ("test_small_limits::test_the_set_scales_with_the_square_root_of_the_limit",),
         "the frozen rows' switch test had an absolute floor that hid switches at small "
         "limits"),
    Case("ur5-knot-dip", "ur5_knot_dip_15_waypoints.csv (uniform knots, 5 kg at wrist_2_link)",
         "fastest from rest leaves V^u before the knot s = 3/14 where A dips below "
         "d(C_u^2/2)/ds; torques within the limits by an independent RNEA at every node",
         (_FIXED + "test_fastest_leaves_v_u_before_the_dip_of_a_at_a_knot",
          _FIXED + "test_the_heavy_end_of_a_mass_range_holds_at_the_knot"),
         "the admissibility grid of a followed stretch of V^u stepped over a dip of A "
         "1.7e-4 wide at a knot; time_optimal failed its own torque check by 0.5 % (with the "
         "range (0, 5) kg the heavy end broke the limits unseen)"),
    Case("ur5-ee-speed-exit",
         "ur5_ee_speed_exit_20_waypoints.csv (uniform knots, 5 kg at tool0, "
         "EndEffectorSpeedLimit('tool0', 1.0))",
         "fastest from rest reaches the target within the speed limit and, by an "
         "independent RNEA, the torque limits",
         (_FIXED + "test_fastest_with_an_end_effector_speed_limit_and_5_kg",),
         "the flight leaving the speed limit's V^u near s = 0.1844 starts tangent to it and "
         "the sweep stopped with 'leaves R_eps at once' (the fix of ur10-tangent-exit)"),
    Case("ur5-coincident-velocity-limits",
         "ur5 on a 3-waypoint chord-knot spline moving joints 2 and 3 by opposite amounts, "
         "rest-to-rest, eps = 1e-3",
         "the kinks and the set are those of an elbow velocity limit 1e-6 looser; closed "
         "loops and fastest((0, 0)) from the set reach the target; without the merge, or "
         "on a chain of switches that does not end, an IntegrationError",
         (_COINCIDENT + "test_the_two_limits_are_one_curve_and_are_merged",
          _COINCIDENT + "test_the_kinks_are_those_of_a_slightly_looser_elbow_limit",
          _COINCIDENT + "test_the_set_is_that_of_a_slightly_looser_elbow_limit",
          _COINCIDENT + "test_closed_loops_from_the_set_reach_the_target",
          _COINCIDENT + "test_fastest_from_rest_reaches_the_target",
          _COINCIDENT + "test_a_chain_that_does_not_end_raises",
          _COINCIDENT + "test_flips_not_recognised_as_one_curve_raise_soon"),
         "two velocity-limit candidates equal to rounding: the active one flipped between "
         "them at round-off and the kink search chased the flips without end"),
)

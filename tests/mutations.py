"""Mutation check: does the suite catch plausible bugs?

Each entry below plants one small bug of the kind a person writes by mistake (a sign, a missing
term, one body of a pair forgotten, a threshold changed) in a copy of the tree, runs the tests that
guard that code, and reports whether they failed. Every entry must be caught; one that is not
marks a hole in the suite. Outside the fast suite (minutes: mutated kernels recompile):

    python -m tests.mutations                    # every entry, a table at the end
    python -m tests.mutations --list             # names and stages
    python -m tests.mutations --only NAME ...    # some entries
    python -m tests.mutations --stage solver     # one stage
    python -m tests.mutations --json out.json    # also write the results
    python -m tests.mutations --no-baseline      # skip the first run of the selections unmutated

"Caught" means pytest exited 1 (a test failed); an entry whose snippet is not found exactly once,
or whose run errors in another way (collection error, time-out), is reported as such, never as
caught. Before the entries, every selected test runs once unmutated and must pass, so that a
failure means the planted bug.
"""

import argparse
import dataclasses
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# what a copy needs for the tests to run (examples and the README are tested too)
COPIED = ("warpbody", "kernels", "tests", "examples", "README.md", "pyproject.toml")


@dataclasses.dataclass(frozen=True)
class Mutation:
    name: str
    stage: str
    path: str  # relative to the repository root
    old: str  # must occur exactly once in the file
    new: str
    tests: tuple  # pytest node ids or files, relative to the repository root
    why: str  # what the bug does


M = Mutation
MUTATIONS = [
    # ---- islands / sleeping
    M("sleep_threshold_unsquared", "islands", "kernels/island.py",
      "wp.dot(v, v) < th[0] * th[0] and wp.dot(w, w) < th[1] * th[1]",
      "wp.dot(v, v) < th[0] and wp.dot(w, w) < th[1]",
      ("tests/test_island.py::test_sleeping_thresholds_are_speeds_compared_squared",),
      "thresholds compared unsquared: a body at 0.85 m/s freezes in mid-flight"),
    M("sleep_timer_never_resets", "islands", "kernels/island.py",
      "        t = float(0.0)\n        if slow != 0:\n            t = body_sleep_timer[i] + dt[0]",
      "        t = body_sleep_timer[i]\n        if slow != 0:\n            t = body_sleep_timer[i] + dt[0]",
      ("tests/test_island.py::test_a_fast_moment_restarts_the_sleep_timer",),
      "the sleep timer keeps its time through a fast moment: a body sleeps too early"),
    M("sleep_ignores_linear_speed", "islands", "kernels/island.py",
      "wp.dot(v, v) < th[0] * th[0] and wp.dot(w, w) < th[1] * th[1]",
      "wp.dot(w, w) < th[1] * th[1]",
      ("tests/test_island.py::test_a_fast_moment_restarts_the_sleep_timer",
       "tests/test_island.py::test_sleeping_thresholds_are_speeds_compared_squared"),
      "only the spin is compared: a body drifting at 0.85 m/s falls asleep (a sudden push is caught by the "
      "drift rule too)"),
    M("sleep_in_mid_air", "islands", "kernels/island.py",
      "        if under_gravity != 0 and body_touching[i] == 0:\n            slow = 0",
      "        if under_gravity != 0 and body_touching[i] < 0:\n            slow = 0",
      ("tests/test_island.py::test_slow_throw_under_weak_gravity_never_sleeps_in_flight",
       "tests/test_island.py::test_a_ball_under_very_weak_gravity_never_sleeps_in_mid_air"),
      "the support rule dropped: a body falling too gently for the drift rule freezes in mid-air"),
    M("sleep_ignores_acceleration", "islands", "kernels/island.py",
      "        if slow != 0 and running:\n", "        if slow != 0 and running and False:\n",
      ("tests/test_island.py::test_a_slow_pendulum_swings_on_for_30_s",),
      "speed alone decides (Bullet's rule): a slow pendulum freezes mid-swing"),
    M("sleep_drift_from_last_step", "islands", "kernels/island.py",
      "        if slow != 0 and not running:\n", "        if slow != 0:\n",
      ("tests/test_island.py::test_a_box_sliding_to_a_stop_sleeps_where_it_stops",),
      "the velocities compared with the last step's, not the window's start: a slow deceleration "
      "never exceeds the drift in one step, and the box sleeps mid-slide"),
    M("sleep_ignores_angular_drift", "islands", "kernels/island.py",
      "wp.dot(dw, dw) > SLEEP_ANGULAR_DRIFT * SLEEP_ANGULAR_DRIFT", "wp.dot(dw, dw) < 0.0",
      ("tests/test_island.py::test_a_rocking_plank_sleeps_only_once_it_rests",),
      "only the linear velocity's drift counts: a rocking plank (its centre barely moves) sleeps tilted"),
    # ---- contact solver
    M("restitution_threshold_zero", "solver", "warpbody/contact_solver.py",
      "RESTITUTION_THRESHOLD = 1.0  # m/s", "RESTITUTION_THRESHOLD = 0.0  # m/s",
      ("tests/test_contact_solver.py::test_no_bounce_below_1_m_per_s",),
      "restitution at any approach speed: resting bodies jitter and slow drops bounce"),
    M("restitution_threshold_two", "solver", "warpbody/contact_solver.py",
      "RESTITUTION_THRESHOLD = 1.0  # m/s", "RESTITUTION_THRESHOLD = 2.0  # m/s",
      ("tests/test_contact_solver.py::test_bounce_above_1_m_per_s_rebounds_at_e_times_the_approach",),
      "no bounce between 1 and 2 m/s"),
    M("restitution_single_sweep", "solver", "warpbody/contact_solver.py",
      "RESTITUTION_SWEEPS = 8", "RESTITUTION_SWEEPS = 1",
      ("tests/test_contact_solver.py::test_bounce_above_1_m_per_s_rebounds_at_e_times_the_approach",),
      "one restitution pass in a fixed point order: a box landing flat comes back slow and spinning"),
    M("position_pass_turns_the_wrong_way", "solver", "kernels/contact_solver.py",
      "                    dra = dra - lam * ma\n",
      "                    dra = dra + lam * ma\n",
      ("tests/test_contact_solver.py::test_tower_of_20_stands", "tests/test_contact_solver.py::test_pyramid_of_210_stands",
       "tests/test_contact_solver.py::test_resting_box_penetration_and_jitter"),
      "the position projection turns body a against its correction: stacks tilt and sink"),
    M("point_sweep_fixed_forward", "solver", "kernels/contact_solver.py",
      "forward = (sweep + use_bias) % 2 == 1", "forward = True",
      ("tests/test_contact_solver.py::test_tower_faces_share_their_load_evenly",),
      "the solver's point sweeps in one fixed order: a face's load piles onto some of its points"),
    M("point_sweep_fixed_backward", "solver", "kernels/contact_solver.py",
      "forward = (sweep + use_bias) % 2 == 1", "forward = False",
      ("tests/test_contact_solver.py::test_tower_faces_share_their_load_evenly",),
      "the same, in the other order"),
    M("friction_pyramid_clamp", "solver", "kernels/contact_solver.py",
      "sc = coulomb_scale(f1, f2, wp.cw_mul(mu, lam[k]))",
      "sc = wide(1.0); f1 = wp.min(wp.max(f1, -wp.cw_mul(mu, lam[k])), wp.cw_mul(mu, lam[k])); "
      "f2 = wp.min(wp.max(f2, -wp.cw_mul(mu, lam[k])), wp.cw_mul(mu, lam[k]))",
      ("tests/test_contact_solver.py::test_friction_disk_lets_a_push_above_mu_m_g_slide_at_the_excess",
       "tests/test_contact_solver.py::test_diagonal_slide_decelerates_at_mu_g_and_travels_straight"),
      "each tangent clamped on its own (a friction pyramid): √2 μN holds a diagonal push"),
    M("friction_disk_max_norm", "solver", "kernels/contact_solver.py",
      "mag = wp.sqrt(f1[lane] * f1[lane] + f2[lane] * f2[lane])",
      "mag = wp.max(wp.abs(f1[lane]), wp.abs(f2[lane]))",
      ("tests/test_contact_solver.py::test_friction_disk_lets_a_push_above_mu_m_g_slide_at_the_excess",
       "tests/test_contact_solver.py::test_diagonal_slide_decelerates_at_mu_g_and_travels_straight"),
      "the friction impulse's size measured with the max norm: a square, not a disk"),
    M("friction_mix_max", "solver", "kernels/contact_solver.py",
      "manifold_friction[p] = wp.sqrt(fa * fb)",
      "manifold_friction[p] = wp.max(fa, fb)",
      ("tests/test_contact_solver.py::test_unequal_friction_combines_as_the_geometric_mean",),
      "friction combined as the larger of the pair (Bullet: the geometric mean)"),
    M("friction_mix_min", "solver", "kernels/contact_solver.py",
      "manifold_friction[p] = wp.sqrt(fa * fb)",
      "manifold_friction[p] = wp.min(fa, fb)",
      ("tests/test_contact_solver.py::test_unequal_friction_combines_as_the_geometric_mean",),
      "friction combined as the smaller of the pair"),
    M("friction_mix_mean", "solver", "kernels/contact_solver.py",
      "manifold_friction[p] = wp.sqrt(fa * fb)",
      "manifold_friction[p] = 0.5 * (fa + fb)",
      ("tests/test_contact_solver.py::test_unequal_friction_combines_as_the_geometric_mean",),
      "friction combined as the arithmetic mean"),
    M("solver_iterations_ignored", "solver", "warpbody/pipeline.py",
      "for _ in range(self.solver_iterations):", "for _ in range(1):",
      ("tests/test_contact_solver.py::test_solver_iterations_reduce_the_resting_sink",),
      "world.solver_iterations has no effect"),
    M("solver_substeps_ignored", "solver", "warpbody/world.py",
      "substeps = _substeps.setting(solver_substeps)",
      "substeps = 8 if _substeps.setting(solver_substeps) else 8",
      ("tests/test_integrate.py::test_free_fall_at_other_substep_counts",
       "tests/test_contact_solver.py::test_substeps_shrink_the_resting_sink_as_h_squared"),
      "World(solver_substeps=...) has no effect"),
    M("solver_substeps_hard_coded", "solver", "warpbody/pipeline.py",
      "dt, substeps = self.dt, self.substeps", "dt, substeps = self.dt, 8",
      ("tests/test_integrate.py::test_free_fall_at_other_substep_counts",
       "tests/test_contact_solver.py::test_substeps_shrink_the_resting_sink_as_h_squared"),
      "the step runs 8 substeps whatever was asked"),
    # ---- narrowphase
    M("cylinder_cap_polygon_6", "narrowphase", "kernels/narrowphase/constants.py",
      "_CAP_SIDES = 8", "_CAP_SIDES = 6",
      ("tests/test_narrowphase.py",),
      "a cylinder's cap approximated by a hexagon: points off the rim"),
    M("cylinder_cap_polygon_3", "narrowphase", "kernels/narrowphase/constants.py",
      "_CAP_SIDES = 8", "_CAP_SIDES = 3",
      ("tests/test_narrowphase.py",),
      "a cylinder's cap approximated by a triangle"),
    M("clip_drops_inside_points", "narrowphase", "kernels/narrowphase/manifold.py",
      "elif dprev <= 0.0 and r < MAX_CANDIDATES:", "elif dprev <= 0.0 and r < 0:",
      ("tests/test_narrowphase.py::test_small_box_straddling_large_box_edge",),
      "face clipping keeps no vertex that lies inside the clip plane"),
    # ---- damping (integrate)
    M("linear_damping_per_step", "stepping", "kernels/integrate.py",
      "v = v * wp.pow(1.0 - lin_damping, h)", "v = v * wp.pow(1.0 - lin_damping, dt[0])",
      ("tests/test_integrate.py::test_linear_damping_decays_velocity_as_one_minus_d_to_the_time",),
      "linear damping applied for a whole step in every substep"),
    M("linear_damping_linearised", "stepping", "kernels/integrate.py",
      "v = v * wp.pow(1.0 - lin_damping, h)", "v = v * (1.0 - lin_damping * h)",
      ("tests/test_integrate.py::test_linear_damping_decays_velocity_as_one_minus_d_to_the_time",),
      "Bullet's (1 - d)^dt replaced by 1 - d·dt"),
    M("angular_damping_ignored", "stepping", "kernels/integrate.py",
      "wn = wn * wp.pow(1.0 - ang_damping, h)", "wn = wn * 1.0",
      ("tests/test_integrate.py::test_angular_damping_decays_spin_as_one_minus_d_to_the_time",),
      "angular damping has no effect"),
    M("angular_damping_uses_linear", "stepping", "kernels/integrate.py",
      "wn = wn * wp.pow(1.0 - ang_damping, h)", "wn = wn * wp.pow(1.0 - lin_damping, h)",
      ("tests/test_integrate.py::test_angular_damping_decays_spin_as_one_minus_d_to_the_time",),
      "the spin damped by the linear coefficient"),
    M("auto_substeps_never_change", "stepping", "warpbody/substeps.py",
      "        if depth <= deepest:\n            return substeps", "        if depth <= deepest:\n            return AUTO_FIRST",
      ("tests/test_substeps.py::test_the_table_gives_each_tower_its_substeps",),
      '"auto" keeps the first step\'s 8 substeps whatever the stack'),
    M("support_depth_ignores_body_b", "stepping", "kernels/substeps.py",
      "            if body_inv_mass[ab[1]] > 0.0 and da + 1 < db:", "            if False:",
      ("tests/test_substeps.py::test_support_depth_counts_the_contacts_down_to_a_static_body",),
      "the depth climbs only through a pair's first body: a tower's depths stop where the pairs flip"),
    M("graph_never_recaptured", "stepping", "warpbody/pipeline.py",
      "        self.graphs = {}\n        self.small_graphs = {}\n        self.tree_dirty = self.tree_dirty or tree",
      "        self.small_graphs = {}\n        self.tree_dirty = self.tree_dirty or tree",
      ("tests/test_integrate.py::test_step_replays_captured_graph",),
      "a changed setting never reaches the captured step"),
    M("profile_keeps_last_time_only", "stepping", "warpbody/pipeline.py",
      "times[name] = times.get(name, 0.0) + time.perf_counter() - t0",
      "times[name] = time.perf_counter() - t0",
      ("tests/test_integrate.py::test_profile_step_times_the_stages_of_one_step",),
      "profile_step reports only a stage's last launch"),
    # ---- constraint coloring (a shared body within a color is a data race on CUDA)
    M("joint_color_checks_body_a_only", "coloring", "warpbody/joints.py",
      "            for body, d in zip((a, b), dyn):\n                if d:\n                    mask |=",
      "            for body, d in zip((a, b)[:1], dyn):\n                if d:\n                    mask |=",
      ("tests/test_constraint_graph.py::test_joints_on_one_hub_get_one_color_each",
       "tests/test_constraint_graph.py::test_random_joint_graph_colors_are_independent_and_statics_never_conflict"),
      "joint coloring checks only body a: five joints on one hub share a color"),
    M("joint_color_marks_body_a_only", "coloring", "warpbody/joints.py",
      "        for body, d in zip((c.body_a, c.body_b), self._dynamic[j]):\n            if d:\n                self._body_colors[body.index] =",
      "        for body, d in zip((c.body_a, c.body_b)[:1], self._dynamic[j]):\n            if d:\n                self._body_colors[body.index] =",
      ("tests/test_constraint_graph.py",),
      "joint coloring records only body a as used by a color"),
    M("joint_color_static_counts", "coloring", "warpbody/joints.py",
      "dyn = (body_inv_mass[a] > 0, b >= 0 and body_inv_mass[b] > 0)", "dyn = (body_inv_mass[a] > 0, b >= 0)",
      ("tests/test_constraint_graph.py::test_random_joint_graph_colors_are_independent_and_statics_never_conflict",),
      "a static body blocks colors as if it moved: joints to the ground serialise"),
    M("contact_color_free_checks_body_a_only", "coloring", "kernels/constraint_graph.py",
      "if not (body_free(ab[0], a_dyn, r, body_colors) and body_free(ab[1], b_dyn, r, body_colors)):",
      "if not body_free(ab[0], a_dyn, r, body_colors):",
      ("tests/test_constraint_graph.py",),
      "contact coloring checks only body a's colors: two pairs on one body share a color"),
    M("contact_color_claim_ignores_body_b", "coloring", "kernels/constraint_graph.py",
      "if b_dyn and body_claim[ab[1]] != key:", "if False and b_dyn and body_claim[ab[1]] != key:",
      ("tests/test_constraint_graph.py",),
      "a pair wins its bid without body b's claim"),
    M("contact_color_not_marked_on_b", "coloring", "kernels/constraint_graph.py",
      "wp.atomic_or(body_colors, ab[1], 1 << r)", "pass",
      ("tests/test_constraint_graph.py",),
      "a colored pair does not mark its color on body b"),
    M("contact_color_kept_not_marked_on_b", "coloring", "kernels/constraint_graph.py",
      "wp.atomic_or(body_colors, ab[1], bit)", "pass",
      ("tests/test_constraint_graph.py",),
      "a pair that keeps its color does not mark it on body b"),
    M("contact_bid_ignores_body_b", "coloring", "kernels/constraint_graph.py",
      "            wp.atomic_max(body_claim, ab[1], key)", "            pass",
      ("tests/test_constraint_graph.py",),
      "bidding ignores body b: every such pair falls to the serial color"),
    # ---- joints
    M("erp_per_substep", "joints", "kernels/joints.py",
      "frac = 1.0 - wp.pow(wp.max(1.0 - erp, 0.0), 1.0 / float(substeps))", "frac = erp",
      ("tests/test_joints.py::test_erp_is_the_fraction_corrected_per_step",),
      "ERP applied in every substep: an offset closes far faster than Bullet's ERP per step"),
    M("erp_divided_by_substeps", "joints", "kernels/joints.py",
      "frac = 1.0 - wp.pow(wp.max(1.0 - erp, 0.0), 1.0 / float(substeps))", "frac = erp / float(substeps)",
      ("tests/test_joints.py::test_erp_is_the_fraction_corrected_per_step",),
      "ERP split linearly over the substeps: a little less than ERP per step"),
    M("projection_ignores_erp", "joints", "kernels/joints.py",
      "excess[i] = e - (1.0 - erp[i]) * e0", "excess[i] = e",
      ("tests/test_joints.py::test_erp_is_the_fraction_corrected_per_step",),
      "the position projection removes the whole error, not what ERP allows"),
    M("projection_ignores_erp_local", "joints", "kernels/joints.py",
      "excess_local[i] = (offset[i] - lo[i]) - (1.0 - erp[i]) * (v0[i] - lo[i])",
      "excess_local[i] = offset[i] - lo[i]",
      ("tests/test_joints.py::test_erp_is_the_fraction_corrected_per_step",),
      "the same on the general 6-DOF path"),
    M("relax_keeps_the_bias", "joints", "kernels/joints.py",
      "if springy or mode != MODE_RELAX:  # (a projected locked row is in the block)",
      "if True:  # (a projected locked row is in the block)",
      ("tests/test_joints.py::test_erp_is_the_fraction_corrected_per_step",),
      "the relax pass keeps the position bias: a corrected joint keeps a velocity"),
    M("no_joint_projection", "joints", "kernels/joints.py",
      "PROJECTION_ITERATIONS = wp.constant(2)", "PROJECTION_ITERATIONS = wp.constant(0)",
      ("tests/test_joints.py",),
      "no position projection: velocity-level drift opens the joints"),
    M("joint_bias_on_the_whole_error", "joints", "kernels/joints.py",
      "                        dc = value[i] - v0[i]\n", "                        dc = value[i] - lo[i]\n",
      ("tests/test_joints.py::test_a_weld_fighting_a_contact_does_not_pump_energy",),
      "a projected row's bias on its whole error, not its drift: a weld against a contact pumps"),
    M("joint_softness_without_a_floor", "joints", "kernels/joints.py",
      "hd = wp.max(h, MIN_SOFTNESS_STEP)  # the step the coefficients are defined at", "hd = h",
      ("tests/test_joints.py::test_every_joint_kind_takes_a_tiny_step_and_stays_finite",),
      "soft and capped rows' coefficients at the step itself: a tiny step's spring is infinitely stiff"),
    M("joint_block_by_sweeps", "joints", "kernels/joints.py",
      "if lo[i] == hi[i] and cfm[i] == 0.0 and not (i < 3 and capped):\n                    in_block[i] = 1.0",
      "if i < 3 and lo[0] == hi[0] and lo[1] == hi[1] and lo[2] == hi[2] and cfm[i] == 0.0 and not capped:\n"
      "                    in_block[i] = 1.0",
      ("tests/test_joints.py::test_locked_axes_drift_under_a_millimetre_in_ten_seconds",),
      "only the three linear rows as a block, the rest by sweeps: a slider sags at its long lever arm"),
    M("limit_lower_not_speculative", "joints", "kernels/joints.py",
      "bias = c_lo * inv_hs  # speculative: may close the gap, no more",
      "bias = 0.0  # speculative: may close the gap, no more",
      ("tests/test_joints.py::test_a_limited_linear_axis_falls_freely_then_rests_on_its_stops",
       "tests/test_joints.py::test_slider_limits_stop_the_travel_along_its_axis"),
      "a limit acts as soon as the axis is anywhere inside its range"),
    M("limit_upper_not_speculative", "joints", "kernels/joints.py",
      "bias = c_hi * inv_hs", "bias = 0.0",
      ("tests/test_joints.py",),
      "the upper limit acts anywhere inside the range"),
    M("limit_row_sign", "joints", "kernels/joints.py",
      "d = -mass[i] * ms * (-jv + bias) - isc * lam_hi[i]",
      "d = -mass[i] * ms * (jv + bias) - isc * lam_hi[i]",
      ("tests/test_joints.py",),
      "the upper-limit row pushes the wrong way"),
    M("linear_axes_in_world_frame", "joints", "kernels/joints.py",
      "axis = wp.quat_rotate(QA, e)", "axis = e",
      ("tests/test_joints.py",),
      "linear axes taken in the world frame instead of frame A's"),
    M("slider_limits_on_y", "joints", "warpbody/joints.py",
      "self.set_limit(0, lower, upper)", "self.set_limit(1, lower, upper)",
      ("tests/test_joints.py::test_slider_limits_stop_the_travel_along_its_axis",),
      "a slider's limits put on the wrong axis"),
    M("max_force_not_per_substep", "joints", "kernels/joints.py",
      "cap = joint_max_force[j] * hs", "cap = joint_max_force[j]",
      ("tests/test_joints.py::test_max_force_lets_a_locked_axis_slip_under_a_heavier_load",),
      "max_force capped as an impulse per substep, not a force"),
    M("max_force_ignored", "joints", "kernels/joints.py",
      "capped = joint_max_force[j] < FORCE_CAP_NONE\n        free_ang",
      "capped = False\n        free_ang",
      ("tests/test_joints.py::test_max_force_lets_a_locked_axis_slip_under_a_heavier_load",),
      "a joint's max_force has no effect"),
    M("applied_torque_is_an_impulse", "joints", "kernels/joints.py",
      "joint_applied_torque[j] = tq * inv_hs", "joint_applied_torque[j] = tq",
      ("tests/test_joints.py::test_applied_torque_is_what_holds_the_beam",),
      "applied_torque reports an impulse [N m s], not a torque"),
    M("applied_torque_limit_sign", "joints", "kernels/joints.py",
      "tq = tq + (lam_lo[i + 3] - lam_hi[i + 3] + lam_m[i + 3]) * ja[i + 3]",
      "tq = tq + (lam_lo[i + 3] + lam_hi[i + 3] + lam_m[i + 3]) * ja[i + 3]",
      ("tests/test_joints.py::test_applied_torque_is_what_holds_the_beam",),
      "an upper stop's torque counted with the wrong sign"),
    M("motor_velocity_sign", "joints", "kernels/joints.py",
      "    v_t = -velocity\n", "    v_t = velocity\n",
      ("tests/test_joint_motors.py::test_a_motor_spins_a_hinge_at_its_target_velocity_against_gravity",),
      "a motor drives b relative to a (the coordinate's rate) where Bullet's drives a relative to b"),
    M("motor_cap_ignored", "joints", "kernels/joints.py",
      "    cap = max_force * hs\n", "    cap = 1.0e30 * hs\n",
      ("tests/test_joint_motors.py::test_a_capped_motor_accelerates_as_its_max_torque_over_the_inertia",),
      "a motor pushes past its max force"),
    M("servo_speed_unbounded", "joints", "kernels/joints.py",
      "v_t = wp.clamp(-(erp / hd) * err, -speed, speed)", "v_t = -(erp / hd) * err",
      ("tests/test_joint_motors.py::test_a_servo_reaches_its_target_and_holds_it_under_gravity_with_enough_torque",),
      "a servo moves faster than its target velocity"),
    M("drive_acceleration_unscaled", "joints", "kernels/joints.py",
      "            k = k * mass\n            c = c * mass\n", "            k = k * 1.0\n            c = c * 1.0\n",
      ("tests/test_joint_motors.py::test_a_drive_is_the_damped_spring_it_describes",),
      "an acceleration drive's gains taken as forces (not per unit effective mass)"),
    M("drive_damping_sign", "joints", "kernels/joints.py",
      "bias = (k * err - c * v_t) / (k * hs + c)", "bias = (k * err + c * v_t) / (k * hs + c)",
      ("tests/test_joint_motors.py::test_a_drive_is_the_damped_spring_it_describes",),
      "a drive pushes away from its target velocity"),
    M("motor_cfm_ignored", "joints", "kernels/joints.py",
      "            c = mass / (cfm * hd)\n", "            c = -1.0\n",
      ("tests/test_joint_motors.py::test_motor_cfm_makes_it_a_damper_of_time_constant_cfm_h",),
      "a motor's CFM has no effect"),
    M("motor_before_stop_dropped", "joints", "kernels/joints.py",
      "                    if lo[i] > hi[i]:\n                        continue\n                    soft = row_softness",
      "                    if lo[i] > hi[i] or is_driven(motor, i):\n                        continue\n"
      "                    soft = row_softness",
      ("tests/test_joint_motors.py::test_a_stop_wins_over_its_motor",),
      "a motorised axis loses its stops"),
    M("drive_mirror_sign_lost", "usd", "warpbody/usd/joints.py",
      "            sign = -1.0\n", "",
      ("tests/test_joint_motors.py::test_drives_authored_by_others_load_in_their_units",),
      "a drive of a joint whose body0 is the world keeps its sign when the bodies are swapped"),
    M("collision_group_invert_ignored", "usd", "warpbody/usd/filters.py",
      "(everyone - listed) if inverted[p] else listed", "listed",
      ("tests/test_usd.py::test_collision_groups_become_filter_bits_and_filtered_pairs_ignore_each_other",),
      "an inverted collision group filters the listed groups instead of all the others"),
    M("collision_group_mask_unset", "usd", "warpbody/usd/filters.py",
      "mask[i] = int(mask[i]) & ~bits(off)", "mask[i] = int(mask[i])",
      ("tests/test_usd.py::test_collision_groups_become_filter_bits_and_filtered_pairs_ignore_each_other",),
      "collision groups get their bits but filter nothing"),
    M("double_sided_quad_one_sided", "usd", "warpbody/usd/load.py",
      "if mesh.GetDoubleSidedAttr().Get(time) and _world_up(stage, path, time) @ n < 0.0:",
      "if False:",
      ("tests/test_usd.py::test_a_double_sided_ground_quad_holds_whatever_its_winding",),
      "a double-sided ground quad wound downwards becomes a plane facing away: boxes fall through"),
    M("static_friction_silently_ignored", "usd", "warpbody/usd/report.py",
      "if static.HasAuthoredValue() and not math.isclose(", "if False and not math.isclose(",
      ("tests/test_usd_attributes.py",),
      "a static friction warpbody does not use goes unreported"),
    M("starts_asleep_ignored", "usd", "warpbody/usd/load.py",
      "    if asleep:\n        world.set_activation_states(asleep, ISLAND_SLEEPING)",
      "    if False:\n        world.set_activation_states(asleep, ISLAND_SLEEPING)",
      ("tests/test_usd_attributes.py::test_starts_asleep_is_honoured",),
      "RigidBodyAPI's startsAsleep is read and dropped"),
    M("cone_base_at_half_height", "narrowphase", "kernels/narrowphase/support.py",
      "        rim = wp.vec3(r * cx, -0.5 * hh, r * cz)\n", "        rim = wp.vec3(r * cx, -hh, r * cz)\n",
      ("tests/test_narrowphase.py::test_cone_lying_on_its_side_touches_along_the_side_line",),
      "the cone's side line ends at Bullet's half-height base instead of the centroid frame's"),
    M("cone_ray_misses_its_base", "rays", "kernels/raycast.py",
      "                best = closer(best, wp.vec4(t, 0.0, -1.0, 0.0))", "                best = best",
      ("tests/test_raycast.py",),
      "a ray from below passes through a cone's base"),
    M("cone_inertia_about_half_height", "bodies", "warpbody/shapes.py",
      "ix = 3.0 / 20.0 * mass * (r * r + h * h)", "ix = 3.0 / 20.0 * mass * (r * r + 4.0 * h * h / 3.0)",
      ("tests/test_cone.py",),
      "a cone's transverse inertia about its half height (Bullet's origin) instead of its centroid"),
    M("usd_cone_loaded_at_its_prim", "usd", "warpbody/usd/load.py",
      "        pos = pos + quat.rotate(rot, local + quat.rotate(turn, centre))\n",
      "        pos = pos + quat.rotate(rot, local)\n",
      ("tests/test_cone.py",),
      "a foreign cone's body at its prim's origin (half height), not its centroid"),
    M("hull_support_picks_the_least_vertex", "narrowphase", "kernels/hulls.py",
      "        if dv > bd:\n            bd = dv\n            best = i\n",
      "        if dv < bd:\n            bd = dv\n            best = i\n",
      ("tests/test_narrowphase.py::test_margin_rule_and_gap",),
      "a hull's support vertex is the one least along the direction (GJK on the wrong point)"),
    M("hull_feature_never_a_face", "narrowphase", "kernels/narrowphase/support.py",
      "    if wp.length(wp.cross(nf, dl)) <= FEATURE_SIN:\n",
      "    if wp.length(wp.cross(nf, dl)) <= 0.0:\n",
      ("tests/test_narrowphase.py::test_swap_symmetry",),
      "a hull touches with a vertex or an edge only: one or two points where a face rests"),
    M("hull_ray_exit_taken_for_entry", "rays", "kernels/hulls.py",
      "            if dn < 0.0:\n                if t > t_near:\n",
      "            if dn > 0.0:\n                if t > t_near:\n",
      ("tests/test_raycast.py", "tests/test_hulls.py::test_a_hull_is_drawn_and_rendered"),
      "a ray enters a hull where it leaves a face's plane"),
    M("hull_vertices_not_on_principal_axes", "bodies", "warpbody/shapes.py",
      "        local = (pts[qh.vertices] - origin) @ axes  # body frame: R^T (p - c)\n",
      "        local = pts[qh.vertices] - origin\n",
      ("tests/test_hulls.py",),
      "a hull's vertices kept in the points' axes while its inertia is on the principal ones"),
    M("usd_hull_at_its_prim_origin", "usd", "warpbody/usd/load.py",
      "    return hull, np.asarray(hull.rotation, dtype=np.float64), np.asarray(hull.center, dtype=np.float64)\n",
      "    return hull, np.asarray(hull.rotation, dtype=np.float64), np.zeros(3)\n",
      ("tests/test_hulls.py",),
      "a foreign mesh's hull body at its prim's origin, not its centroid"),
    M("hull_wireframe_without_edges", "rendering", "kernels/debug_draw.py",
      "        return hulls.edge_span[int(p[3])][1]\n", "        return 0\n",
      ("tests/test_hulls.py::test_a_hull_is_drawn_and_rendered",),
      "a hull drawn without its edges"),
    M("hull_center_of_mass_without_parallel_axis", "bodies", "warpbody/shapes.py",
      "            inertia = inertia + (d @ d) * np.eye(3) - np.outer(d, d)\n", "            inertia = inertia\n",
      ("tests/test_hulls.py",),
      "a centre of mass moved off the centroid keeps the centroid's inertia"),
    M("usd_center_of_mass_ignored", "usd", "warpbody/usd/mass.py",
      "        moved = float(np.max(np.abs(c_a - solid.center))) > CENTER_TOLERANCE",
      "        moved = False and float(np.max(np.abs(c_a - solid.center))) > CENTER_TOLERANCE",
      ("tests/test_hulls.py", "tests/test_usd.py", "tests/test_mass_frame.py"),
      "a body's MassAPI centerOfMass silently dropped"),
    M("usd_principal_axes_ignored", "usd", "warpbody/usd/mass.py",
      "        axes = np.array([0.0, 0.0, 0.0, 1.0]) if q_a is None else q_a\n",
      "        axes = np.array([0.0, 0.0, 0.0, 1.0])\n",
      ("tests/test_mass_frame.py",),
      "a body's MassAPI principalAxes dropped: its diagonal inertia on the prim's axes"),
    M("compound_center_of_mass_ignored", "bodies", "warpbody/shapes.py",
      "        com = sum(wi * p for wi, (_, p, _) in zip(w, flat)) if center_of_mass is None else center_of_mass\n",
      "        com = sum(wi * p for wi, (_, p, _) in zip(w, flat))\n",
      ("tests/test_mass_frame.py",),
      "Compound's center_of_mass dropped: the body's origin at the children's centre"),
    M("create_body_inertia_ignored", "bodies", "warpbody/bodies.py",
      "    if given_inertia is not None:\n        inertia = tuple(",
      "    if False:\n        inertia = tuple(",
      ("tests/test_mass_frame.py",),
      "create_body's inertia dropped for the shape's solid's"),
    M("snapshot_compound_mass_frame_dropped", "safety", "warpbody/snapshot.py",
      "        return compound_of(kids, None if com is None else _v.vec3(com, \"a compound's center_of_mass\"), axes, materials,\n"
      "                           masses)\n",
      "        return compound_of(kids, materials=materials, masses=masses)\n",
      ("tests/test_mass_frame.py::test_mass_frames_replay_bit_for_bit_from_a_snapshot_file",),
      "a snapshot's compound loses its centre of mass and axes"),
    M("cone_box_centred_on_its_body", "broadphase", "kernels/broadphase.py",
      "    lo = x + offset - half\n    hi = x + offset + half\n", "    lo = x - half\n    hi = x + half\n",
      ("tests/test_cone.py::test_a_ball_dropped_on_the_apex_meets_it_where_it_is",),
      "a cone's broadphase box centred on its centroid: the top half height below the apex is missing"),
    M("compound_first_child_only", "narrowphase", "kernels/hulls.py",
      "        return h.compound_span[int(params[3])][1]\n", "        return 1\n",
      ("tests/test_compound.py",),
      "a compound collides, draws, renders and is hit by rays as its first child alone"),
    M("compound_child_at_the_body_origin", "narrowphase", "kernels/narrowphase/dispatch.py",
      "        a = make_convex(ka, wp.quat_rotate(qa, xa_), qa * qa_, pa_, hulls, triangles)\n",
      "        a = make_convex(ka, wp.vec3(0.0), qa * qa_, pa_, hulls, triangles)\n",
      ("tests/test_compound.py",),
      "a compound's child collides at the body's origin, not at its offset"),
    M("compound_warm_start_from_another_child", "narrowphase", "kernels/common.py",
      "            if pq[0] == owner and pq[1] == other and prev_pair_children[q] == kids:\n",
      "            if pq[0] == owner and pq[1] == other:\n",
      ("tests/test_compound.py",),
      "a pair of children takes the history (warm start, kept manifold) of the body pair's first"),
    M("compound_mass_split_evenly", "bodies", "warpbody/shapes.py",
      "        w = volumes / total if masses is None else masses / float(np.sum(masses))  # mass fractions\n",
      "        w = np.full(len(volumes), 1.0 / len(volumes)) if masses is None else masses / float(np.sum(masses))\n",
      ("tests/test_compound.py",),
      "a compound's children share its mass evenly, not by volume"),
    M("reuse_ignores_the_turn", "narrowphase", "kernels/narrowphase/dispatch.py",
      "        moved = wp.length(rel_x - ref_x) + 2.0 * wp.acos(wp.min(dq, 1.0)) * lever\n",
      "        moved = wp.length(rel_x - ref_x)\n",
      ("tests/test_narrowphase.py", "tests/test_trimesh.py"),
      "a kept manifold's points measured by b's child's origin alone: a body turning in place keeps stale points"),
    M("overflow_left_in_scatter_order", "coloring", "warpbody/constraint_graph.py",
      "        wp.utils.array_scan(self.overflow_flag, self.overflow_rank, inclusive=False)\n",
      "        return\n",
      ("tests/test_constraint_graph.py::test_the_overflow_color_is_in_constraint_order_whatever_order_the_scatter_left",),
      "the overflow color keeps the scatter's order (varies between runs on CUDA)"),
    M("ball_rate_memo_never_refreshed", "joints", "kernels/joints.py",
      "                    if erp[0] != memo_erp:\n",
      "                    if memo_erp < 0.0:\n",
      ("tests/test_joints.py",),
      "the ball joints of one pass take the first one's ERP rate"),
    M("reuse_keeps_far_points", "narrowphase", "kernels/narrowphase/dispatch.py",
      "            if not (sep < pair_margin[p]):\n                far = 1\n",
      "            if not (sep < pair_margin[p]):\n                far = 0\n",
      ("tests/test_narrowphase.py",),
      "a kept manifold keeps a point past the margin: a resting pile's separations ratchet up"),
    M("reuse_lever_from_the_mesh_middle", "narrowphase", "kernels/narrowphase/dispatch.py",
      "            lever = wp.max(lever, wp.length(prev_local_b[q * MAX_MANIFOLD_POINTS + k] - child_origin))\n",
      "            lever = wp.max(lever, wp.length(prev_local_b[q * MAX_MANIFOLD_POINTS + k]))\n",
      ("tests/test_trimesh.py",),
      "reuse measures a triangle's points from the mesh's middle: a hull's triangles recomputed every step"),
    M("decomposition_as_one_hull", "bodies", "warpbody/shapes.py",
      "        parts = decompose(mesh.points, mesh.triangles, threshold, max_hulls, max_hull_vertices, seed)\n",
      "        parts = [np.asarray(mesh.points)]\n",
      ("tests/test_decompose.py",),
      "Compound.from_mesh gives the hull of the whole mesh: a U loses its slot"),
    M("usd_convex_decomposition_as_one_hull", "usd", "warpbody/usd/load.py",
      "    if approx == \"convexDecomposition\":\n", "    if False:\n",
      ("tests/test_decompose.py", "tests/test_hulls.py"),
      "USD's convexDecomposition made one hull of the whole mesh"),
    M("compound_children_all_paired", "broadphase", "kernels/hulls.py",
      "    if type_b == SHAPE_PLANE:\n        return True\n    alo, ahi",
      "    if True:\n        return True\n    alo, ahi",
      ("tests/test_compound.py",),
      "two compounds pair every child of one with every child of the other (64 x 64 pairs for two big ones)"),
    M("compound_child_boxes_without_the_margin", "broadphase", "kernels/hulls.py",
      "    alo, ahi = child_world_box(h, type_a, params_a, xa, qa, ca, margin)\n",
      "    alo, ahi = child_world_box(h, type_a, params_a, xa, qa, ca, 0.0)\n",
      ("tests/test_compound.py",),
      "children paired only once their boxes overlap: a fast compound passes through another's thin child"),
    M("usd_colliders_at_the_body_origin", "usd", "warpbody/usd/load.py",
      "    local = quat.rotate(back, cp - body_position)\n", "    local = np.zeros(3)\n",
      ("tests/test_compound.py",),
      "a foreign body's colliders all put at its origin"),
    M("mesh_pairs_all_with_its_first_triangle", "broadphase", "kernels/broadphase.py",
      "                        pair_children[q] = wp.vec2i(ca, t)\n",
      "                        pair_children[q] = wp.vec2i(ca, 0)\n",
      ("tests/test_trimesh.py",),
      "every triangle a body's box reaches collides as the mesh's first triangle"),
    M("mesh_box_in_world_axes", "broadphase", "kernels/hulls.py",
      "    c = wp.quat_rotate_inv(q, 0.5 * (lo + hi) - x)\n", "    c = 0.5 * (lo + hi) - x\n",
      ("tests/test_trimesh.py",),
      "a turned mesh's BVH is asked for the triangles under a body's box in world axes, not its own"),
    M("mesh_ray_normal_away_from_the_ray", "rays", "kernels/raycast.py",
      "            if wp.dot(nm, ul) > 0.0:\n                nm = -nm\n",
      "            if wp.dot(nm, ul) > 1.0:\n                nm = -nm\n",
      ("tests/test_trimesh.py",),
      "a ray from under a mesh gets the normal of the face's winding, not the side it hit"),
    M("usd_filter_bits_dropped", "usd", "warpbody/usd/filters.py",
      "    for i, g, m in own:\n        group[i], mask[i] = g, m\n", "    for i, g, m in own:\n        pass\n",
      ("tests/test_usd.py::test_filter_bits_go_through_usd_and_back",),
      "a recorded body's filter bits are written and not read back"),
    M("ignored_pair_outlives_its_body", "broadphase", "warpbody/bodies.py",
      "    if world.joint_storage.forget_ignored(idx):", "    if False:",
      ("tests/test_broadphase.py::test_ignore_collision_check_lets_a_pair_pass_through_and_follows_the_slots",),
      "a destroyed body's ignored pair passes to the next body in its slot"),
    M("ignored_pair_not_published", "broadphase", "warpbody/joints.py",
      "        keys = [self._link_key(c, body_capacity) for c in off] + [a * body_capacity + b for a, b in self._ignored]",
      "        keys = [self._link_key(c, body_capacity) for c in off]",
      ("tests/test_broadphase.py::test_ignore_collision_check_lets_a_pair_pass_through_and_follows_the_slots",),
      "set_ignore_collision_check is recorded and never reaches the broadphase"),
    M("usd_speed_at_the_limit_refused", "usd", "warpbody/usd/load.py",
      "    return _at_most(lin, _v.MAX_SPEED), _at_most(ang, _v.MAX_SPEED)\n",
      "    return lin, ang\n",
      ("tests/test_usd.py::test_a_velocity_at_the_limit_in_float32_loads",),
      "a recorded body at the speed limit reads back past it (float32) and is refused"),
    M("joint_warm_start_lost", "joints", "kernels/joints.py",
      "lam_local = lam_local + wp.quat_rotate_inv(QA, p_w)", "lam_local = wp.quat_rotate_inv(QA, p_w)",
      ("tests/test_joints.py",),
      "a ball joint's accumulated impulse keeps only the last increment"),
    M("energy_gain_in_integration", "stepping", "kernels/integrate.py",
      "v = v * wp.pow(1.0 - lin_damping, h)",
      "v = v * wp.pow(1.0 - lin_damping, h)\n        v = v * wp.pow(1.002, h)",
      ("tests/test_joints.py::test_pendulum_period_matches_small_angle_theory",),
      "every body's velocity grows 0.2 %/s (energy 0.4 %/s): a pendulum gains energy"),
    # ---- picking
    M("pick_pivot_rotated_by_q", "picking", "warpbody/joints.py",
      "qc = quat.conj(self._rotation)", "qc = self._rotation",
      ("tests/test_picking.py::test_a_turned_box_is_held_where_the_ray_hit_it",),
      "the pivot moved into the body frame with q, not conj(q): a turned box is yanked"),
    M("pick_lock_angular_ignored", "picking", "warpbody/picking.py",
      "if not self.lock_angular:", "if False:",
      ("tests/test_picking.py",),
      "lock_angular=False still locks the rotation"),
    M("pick_always_free", "picking", "warpbody/picking.py",
      "if not self.lock_angular:", "if True:",
      ("tests/test_picking.py",),
      "the default pick leaves the rotation free"),
    M("pick_cap_ten_weights", "picking", "warpbody/picking.py",
      "MAX_FORCE_WEIGHTS = 20.0", "MAX_FORCE_WEIGHTS = 10.0",
      ("tests/test_picking.py::test_the_default_cap_is_twenty_times_the_weight",),
      "the default pull cap is 10 weights, not 20"),
    M("pick_uncapped", "picking", "warpbody/picking.py",
      "c.max_force = self._max_force or MAX_FORCE_WEIGHTS * max(weight, body.mass * 9.81)",
      "c.max_force = self._max_force or np.inf",
      ("tests/test_picking.py::test_the_default_cap_is_twenty_times_the_weight",),
      "no default cap: a box dragged into a wall launches"),
    M("pick_cap_ignores_gravity", "picking", "warpbody/picking.py",
      "MAX_FORCE_WEIGHTS * max(weight, body.mass * 9.81)", "MAX_FORCE_WEIGHTS * body.mass * 9.81",
      ("tests/test_picking.py::test_the_default_cap_is_twenty_times_the_weight",),
      "the cap uses Earth's gravity whatever the world's"),
    M("release_keeps_the_body", "picking", "warpbody/picking.py",
      "        self.constraint = self.body = None\n        if c.is_added:", "        if c.is_added:",
      ("tests/test_picking.py::test_pick_misses_and_skips_static_bodies",),
      "release forgets to drop the body: a later drag wakes it"),
    M("release_restores_a_destroyed_body", "picking", "warpbody/picking.py",
      "        if body.is_valid:\n            self._restore(body)", "        if True:\n            self._restore(body)",
      ("tests/test_picking.py::test_destroying_the_held_body_lets_go",),
      "release after the held body was destroyed touches a dead handle"),
    # ---- broadphase
    M("aabb_capsule_radius_missing", "broadphase", "kernels/common.py",
      "wp.abs(ay[0]) * h + r, wp.abs(ay[1]) * h + r, wp.abs(ay[2]) * h + r",
      "wp.abs(ay[0]) * h + r, wp.abs(ay[1]) * h, wp.abs(ay[2]) * h + r",
      ("tests/test_broadphase.py::test_aabbs_of_every_shape_at_any_rotation_equal_their_support",),
      "a capsule's AABB misses its radius along one axis: pairs found too late"),
    M("aabb_cylinder_disc_unsquared", "broadphase", "kernels/common.py",
      "wp.abs(ay[1]) * h + r * wp.sqrt(wp.max(1.0 - ay[1] * ay[1], 0.0)),",
      "wp.abs(ay[1]) * h + r * wp.max(1.0 - ay[1] * ay[1], 0.0),",
      ("tests/test_broadphase.py::test_aabbs_of_every_shape_at_any_rotation_equal_their_support",),
      "a tilted cylinder's disc extent without the square root: its AABB is too small"),
    M("aabb_no_speculative_margin", "broadphase", "kernels/broadphase.py",
      "    half = half + wp.vec3(speculative_distance + spin)",
      "    half = half + wp.vec3(spin)",
      ("tests/test_broadphase.py",),
      "AABBs without the speculative margin: resting pairs flicker in and out"),
    M("aabb_no_sweep", "broadphase", "kernels/broadphase.py",
      "return wp.min(lo, lo + sweep), wp.max(hi, hi + sweep)",
      "return lo, hi",
      ("tests/test_contact_solver.py::test_no_tunneling_at_30_m_per_s",),
      "AABBs not swept by the step's motion: a fast ball tunnels through a wall"),
    M("filter_one_sided", "broadphase", "kernels/broadphase.py",
      "    return (body_collision_group[i] & body_collision_mask[j]) != 0 and \\\n"
      "        (body_collision_group[j] & body_collision_mask[i]) != 0",
      "    return (body_collision_group[i] & body_collision_mask[j]) != 0",
      ("tests/test_raycast.py::test_broadphase_filters_let_disjoint_bodies_pass_through_each_other",),
      "Bullet's pair filter tested one way only: a body that masks the other out still collides"),
    M("kept_rows_neighbours_unmarked", "broadphase", "kernels/broadphase.py",
      "                if leaf_dirty[j] == 0:\n                    requery[j] = 1",
      "                if leaf_dirty[j] == 0:\n                    requery[j] = 0",
      ("tests/test_broadphase.py::test_rows_kept_from_step_to_step_give_the_step_fresh_rows_give",),
      "a body that moved does not make its neighbours find their rows again: they keep stale pairs"),
    M("removed_joint_rows_still_link", "islands", "kernels/island.py",
      '    """Jointed bodies share an island, so they sleep and wake together."""\n'
      "    for j in range(block_begin(wp.tid(), joint_count[0], stride), block_end(wp.tid(), joint_count[0], stride)):",
      '    """Jointed bodies share an island, so they sleep and wake together."""\n'
      "    for j in range(block_begin(wp.tid(), joint_bodies.shape[0], stride), block_end(wp.tid(), "
      "joint_bodies.shape[0], stride)):",
      ("tests/test_island.py::test_a_removed_joint_no_longer_links_its_bodies_islands",
       "tests/test_worlds.py::test_worlds_stay_apart_under_random_calls"),
      "the islands walk every joint row, removed ones too: a removed joint's bodies stay one island"),
    # ---- many worlds (tests/test_worlds.py)
    M("worlds_pair_across_worlds", "broadphase", "kernels/broadphase.py",
      "    return wi == wj or wi < 0 or wj < 0", "    return True",
      ("tests/test_worlds.py::test_a_world_steps_bit_for_bit_whatever_the_other_worlds_hold",),
      "bodies of two worlds pair: the towers of two worlds on one spot become one pile"),
    M("worlds_tree_walks_only_the_shared_group", "broadphase", "kernels/broadphase.py",
      "    root = wp.bvh_get_group_root(bvh, wp.where(walk == 0, world, num_worlds))",
      "    root = wp.bvh_get_group_root(bvh, num_worlds)",
      ("tests/test_worlds.py::test_a_world_steps_bit_for_bit_whatever_the_other_worlds_hold",),
      "a body's query walks the shared group twice and never its own world's: no box touches another"),
    M("worlds_rays_see_every_world", "rays", "kernels/raycast.py",
      "    if ray_world >= 0 and body_world[j] >= 0 and body_world[j] != ray_world:",
      "    if ray_world >= 0 and body_world[j] >= 0 and body_world[j] == -5:",
      ("tests/test_worlds.py::test_rays_see_their_own_world_and_the_shared_bodies",),
      "a ray hits the bodies of every world"),
    M("worlds_rays_walk_world_0", "rays", "kernels/raycast.py",
      "                    root = query_root(bvh, tree_worlds, rw, walk)",
      "                    root = query_root(bvh, tree_worlds, 0, walk)",
      ("tests/test_worlds.py::test_rays_see_their_own_world_and_the_shared_bodies",),
      "a ray walks world 0's subtree whatever its world: it misses its own world's bodies"),
    M("worlds_all_hits_walk_world_0", "rays", "kernels/raycast.py",
      "then the shared one\n            root = query_root(bvh, tree_worlds, rw, walk)",
      "then the shared one\n            root = query_root(bvh, tree_worlds, 0, walk)",
      ("tests/test_worlds.py::test_rays_see_their_own_world_and_the_shared_bodies",),
      "an all-hits ray walks world 0's subtree whatever its world"),
    M("worlds_coloring_by_global_id", "coloring", "kernels/constraint_graph.py",
      "    if num_worlds <= 1:\n        return bid_key(bid_pass, constraint)",
      "    if num_worlds <= 100000000:\n        return bid_key(bid_pass, constraint)",
      ("tests/test_worlds.py::test_a_world_steps_bit_for_bit_whatever_the_other_worlds_hold",),
      "the coloring's priorities come from the global pair ids: a world's solve order depends on the others"),
    M("worlds_coloring_by_slot", "coloring", "kernels/constraint_graph.py",
      "    ra = body_world_rank[ab[0]] + wp.where(body_world[ab[0]] < 0, 0x40000, 0)\n"
      "    rb = body_world_rank[ab[1]] + wp.where(body_world[ab[1]] < 0, 0x40000, 0)",
      "    ra = ab[0] + wp.where(body_world[ab[0]] < 0, 0x40000, 0)\n"
      "    rb = ab[1] + wp.where(body_world[ab[1]] < 0, 0x40000, 0)",
      ("tests/test_worlds.py::test_a_world_built_among_others_steps_as_it_does_alone_among_empty_worlds",),
      "the priorities come from the bodies' slots: a world built among others colors otherwise"),
    M("usd_collider_density_ignored", "usd", "warpbody/usd/mass.py",
      '            d = own(prim, "physics:density") or body_density', "            d = body_density",
      ("tests/test_mass_frame.py::test_a_colliders_own_mass_or_density_weights_its_share",),
      "a collider's own density is skipped: a steel head on a wooden handle loads as one density"),
    M("compound_masses_ignored", "shapes", "warpbody/shapes.py",
      "        w = volumes / total if masses is None else masses / float(np.sum(masses))  # mass fractions",
      "        w = volumes / total  # mass fractions",
      ("tests/test_mass_frame.py::test_a_compound_of_given_masses_has_their_centre_and_inertia",),
      "Compound(masses=) is ignored: the hammer is a uniform solid"),
    M("overflow_packed_ignoring_shared_bodies", "coloring", "kernels/constraint_graph.py",
      "                    if not clash:\n                        slot = (first + bt) * BATCH_LANES + free",
      "                    if True:\n                        slot = (first + bt) * BATCH_LANES + free",
      ("tests/test_constraint_graph.py::test_a_serial_chain_of_contacts_runs_each_batch_in_one_pass",),
      "the serial color's packing ignores shared bodies: a tower's batches take two passes again"),
    M("resize_drops_pair_history", "worlds", "warpbody/contacts.py",
      '                keep = 0 if old is None or f.per == "batch" else min(old.shape[0], new.shape[0])',
      '                keep = 0',
      ("tests/test_worlds.py::test_a_world_steps_alike_when_another_world_overflows_the_buffers",),
      "growing the pair buffers drops the pairs' history: another world's pile changes a tower's steps"),
    M("resize_drops_kept_colors", "worlds", "warpbody/constraint_graph.py",
      "        if old is not None and min(old.shape[0], capacity):",
      "        if False:",
      ("tests/test_worlds.py::test_a_world_steps_alike_when_another_world_overflows_the_buffers",),
      "growing the constraint graph drops the kept colors: another world's pile changes a tower's steps"),
    M("overflow_lanes_first_fit_across_worlds", "worlds", "kernels/contact_solver.py",
      "            if serial and order_lanes != 0:",
      "            if serial and order_lanes == 7:",
      ("tests/test_worlds.py::test_a_world_of_overflowing_colors_steps_alike_whatever_the_other_worlds_overflow",),
      "many worlds' overflow lanes go in the first pass they fit: a world's crowd steps as the others' fall"),
    M("overflow_packed_across_worlds", "worlds", "warpbody/constraint_graph.py",
      "        if self.num_worlds > 1:  # (packing fills batches first come, first served: across worlds)",
      "        if self.num_worlds > 99:  # (packing fills batches first come, first served: across worlds)",
      ("tests/test_worlds.py::test_a_world_of_overflowing_colors_steps_alike_whatever_the_other_worlds_overflow",),
      "many worlds' overflow constraints packed first come, first served across worlds"),
    M("batches_not_ordered_by_size", "coloring", "kernels/constraint_graph.py",
      "    return col * SIZE_BINS + MAX_SIZE - wp.clamp(size, 0, MAX_SIZE)",
      "    return col * SIZE_BINS + MAX_SIZE - wp.clamp(size % 2, 0, MAX_SIZE)",
      ("tests/test_constraint_graph.py::test_every_scene_keeps_colors_independent",),
      "a color's manifolds are binned by a wrong size: batches mix 1-point and 4-point manifolds "
      "and run every lane to 4 points"),
    M("worlds_pair_owner_by_slot", "broadphase", "kernels/broadphase.py",
      "        return body_world_rank[j] > body_world_rank[i]", "        return j > i",
      ("tests/test_worlds.py::test_a_world_steps_alike_while_other_worlds_churn",),
      "a pair's owner is its lower slot: a world whose bodies took other slots computes its manifolds "
      "from the other side"),
    M("worlds_reset_keeps_history", "stepping", "warpbody/bodies.py",
      "    world.contacts_buffers.forget_history_of(idx)\n", "",
      ("tests/test_worlds.py::test_reset_worlds_takes_some_worlds_back_and_leaves_the_others",),
      "a reset world warm-starts from the contacts of the state it left"),
    M("kept_rows_old_box_forgotten", "broadphase", "kernels/broadphase.py",
      "        changed_lower[i] = wp.min(old_lo, lo)\n        changed_upper[i] = wp.max(old_hi, hi)",
      "        changed_lower[i] = lo\n        changed_upper[i] = hi",
      ("tests/test_broadphase.py::test_rows_kept_from_step_to_step_give_the_step_fresh_rows_give",),
      "a body that moved away is looked for only where it is: rows it left keep it as a candidate"),
    M("kept_rows_wake_unseen", "broadphase", "kernels/broadphase.py",
      "if changed[i] != 0 or aw != row_awake[i]:",
      "if changed[i] != 0:",
      ("tests/test_broadphase.py::test_kept_rows_follow_a_wake_in_place",),
      "a body woken in place (same box) keeps the empty row it had asleep: its pairs are missing"),
    M("kept_rows_filter_change_unseen", "broadphase", "warpbody/bodies.py",
      "    if name in (\"collision_group\", \"collision_mask\"):\n        world.pipeline.forget_pairs()\n",
      "",
      ("tests/test_broadphase.py::test_filters_and_joint_links_changed_between_steps_reach_kept_rows",),
      "a collision filter changed between steps does not reach the kept rows"),
    M("kept_rows_links_unseen", "broadphase", "warpbody/pipeline.py",
      "        if self.joints.links_version != self._links_seen:",
      "        if False:",
      ("tests/test_broadphase.py::test_filters_and_joint_links_changed_between_steps_reach_kept_rows",),
      "a joint that turns a pair's collisions off does not reach the kept rows"),
    M("fat_box_never_grows", "broadphase", "kernels/broadphase.py",
      "            lo = lo - wp.vec3(fat_margin)\n            hi = hi + wp.vec3(fat_margin)",
      "",
      ("tests/test_broadphase.py::test_a_resting_world_finds_no_pair_again",),
      "boxes are not enlarged: every jitter changes a box and the rows are found again every step"),
    M("joint_link_key_twice", "joints", "warpbody/joints.py",
      "            if c.disable_collisions and b >= 0 and not relinked:",
      "            if c.disable_collisions and b >= 0:",
      ("tests/test_broadphase.py::test_filters_and_joint_links_changed_between_steps_reach_kept_rows",),
      "a joint added as the body capacity changed keeps its linked key twice: removing it leaves "
      "its bodies unable to collide"),
    # ---- rays
    M("ray_sphere_surface_start_hits", "rays", "kernels/raycast.py",
      "    if c <= 0.0 or b >= 0.0:  # inside, or moving away",
      "    if c < 0.0 or b >= 0.0:  # inside, or moving away",
      ("tests/test_raycast.py::test_ray_starting_exactly_on_a_surface_misses_that_shape",),
      "a ray starting on a sphere's surface hits it at distance 0 (the README says it misses)"),
    M("ray_box_surface_start_hits", "rays", "kernels/raycast.py",
      "if wp.abs(o[0]) <= h[0] and wp.abs(o[1]) <= h[1] and wp.abs(o[2]) <= h[2]:",
      "if wp.abs(o[0]) < h[0] and wp.abs(o[1]) < h[1] and wp.abs(o[2]) < h[2]:",
      ("tests/test_raycast.py::test_ray_starting_exactly_on_a_surface_misses_that_shape",),
      "a ray starting on a box's face hits that face at distance 0"),
    M("ray_box_normal_inward", "rays", "kernels/raycast.py",
      "    if u[axis] > 0.0:\n        s = -1.0",
      "    if u[axis] < 0.0:\n        s = -1.0",
      ("tests/test_raycast.py",),
      "a box hit's normal points into the box"),
    M("ray_filter_one_sided", "rays", "kernels/raycast.py",
      "return (ray_group & body_collision_mask[j]) != 0 and (body_collision_group[j] & ray_mask) != 0",
      "return (ray_group & body_collision_mask[j]) != 0",
      ("tests/test_raycast.py::test_filters_group_mask_exclude_static_and_exclude",),
      "the ray's mask ignored: a ray meant for one group hits every body"),
    M("ray_cylinder_cap_sign", "rays", "kernels/raycast.py",
      "                    best = closer(best, wp.vec4(t, 0.0, s, 0.0))",
      "                    best = closer(best, wp.vec4(t, 0.0, -s, 0.0))",
      ("tests/test_raycast.py",),
      "a cylinder cap's normal flipped"),
    M("one_ray_reuses_a_stale_launch", "rays", "warpbody/raycast.py",
      "last[0] is kernel and last[1] == inputs:",
      "last[0] is kernel:",
      ("tests/test_raycast.py::test_queries_are_never_stale",
       "tests/test_raycast.py::test_one_ray_after_a_step_agrees_with_the_grid"),
      "a ray test replays the last ray's launch whatever changed since (buffers, tree, filters)"),
    # ---- stepping
    M("step_clamp_keeps_time", "stepping", "warpbody/world.py",
      "            self._local_time = max(self._local_time - n * fixed_dt, 0.0)\n"
      "            n = min(n, int(max_substeps))",
      "            n = min(n, int(max_substeps))\n"
      "            self._local_time = max(self._local_time - n * fixed_dt, 0.0)",
      ("tests/test_integrate.py",),
      "the clamped-off steps' time is kept (the spiral of death Bullet's guard prevents)"),
    M("step_alpha_reversed", "stepping", "warpbody/world.py",
      "alpha = 1.0 if max_substeps == 0 else self._local_time / fixed_dt",
      "alpha = 1.0 if max_substeps == 0 else 1.0 - self._local_time / fixed_dt",
      ("tests/test_integrate.py", "tests/test_bodies.py"),
      "interpolation blends the wrong way"),
    M("gravity_full_step_per_substep", "stepping", "kernels/integrate.py",
      "v = body_linear_velocity[i] + h * (gravity + inv_m * body_force[i])",
      "v = body_linear_velocity[i] + dt[0] * (gravity + inv_m * body_force[i])",
      ("tests/test_integrate.py",),
      "gravity and forces applied with the whole step in every substep"),
    M("torque_ignored_for_asymmetric_bodies", "stepping", "kernels/integrate.py",
      "            lb = cap_speed(wp.cw_mul(unit_inertia, rotate_exact_inv(q, w))\n"
      "                           + cap_speed((h / s) * rotate_exact_inv(q, body_torque[i])))",
      "            lb = cap_speed(wp.cw_mul(unit_inertia, rotate_exact_inv(q, w)))",
      ("tests/test_bodies.py::test_apply_torque_on_a_rotated_box_turns_it_about_the_world_axis",),
      "torques reach only bodies of spherical inertia"),
    M("torque_in_body_frame", "stepping", "kernels/integrate.py",
      "(h / s) * rotate_exact_inv(q, body_torque[i])",
      "(h / s) * body_torque[i]",
      ("tests/test_bodies.py::test_apply_torque_on_a_rotated_box_turns_it_about_the_world_axis",),
      "a world torque treated as a body-frame one"),
    M("gyroscopic_explicit", "stepping", "kernels/integrate.py",
      "wn = cap_speed(rotate_exact(q, solve_gyroscopic(lb, unit_inertia, unit_inv_inertia, h)))",
      "wn = cap_speed(rotate_exact(q, wp.cw_mul(unit_inv_inertia, lb)))",
      ("tests/test_integrate.py::test_dzhanibekov_flip_conserves_angular_momentum",),
      "the angular update without the end-of-substep rotation: the angular momentum drifts"),
    M("positions_full_step", "stepping", "kernels/integrate.py",
      "        body_position[i] = body_position[i] + h * body_linear_velocity[i]",
      "        body_position[i] = body_position[i] + dt[0] * body_linear_velocity[i]",
      ("tests/test_integrate.py",),
      "positions advanced by the whole step in every substep"),
    M("gyroscopic_fixed_point", "stepping", "kernels/integrate.py",
      "d = wp.inverse(wp.diag(inertia) - h * (wp.skew(le) * right_jacobian(h * nu))) * r",
      "d = wp.cw_div(r, inertia)",
      ("tests/test_integrate.py::test_free_spin_at_any_rate_keeps_angular_momentum_and_never_gains_energy",),
      "the fixed-point iteration instead of Newton's step: fast spins diverge"),
    M("rotation_scales_by_q_squared", "stepping", "kernels/integrate.py",
      "    lr = wp.length(r)\n    if lr > 0.0:\n        r = r * (wp.length(v) / lr)\n",
      "    r = wp.quat_rotate(q, v)\n",
      ("tests/test_integrate.py::test_free_spin_at_any_rate_keeps_angular_momentum_and_never_gains_energy",),
      "the body-frame rotations' float32 bias left in: a free spin slowly gains |L| and energy"),
    # ---- bodies and handles
    M("generation_not_bumped", "bodies", "warpbody/bodies.py",
      "        self.alive[idx] = False\n        self.generation[idx] = np.maximum(self.generation[idx] + 1, self.next_generation[idx])",
      "        self.alive[idx] = False",
      ("tests/test_bodies.py",),
      "a destroyed body's slot keeps its generation: a stale handle reaches the new body"),
    M("destroy_wakes_only_the_destroyed", "bodies", "warpbody/bodies.py",
      "    island.wake(world, np.concatenate([others, idx]).astype(np.int32))",
      "    island.wake(world, idx)",
      ("tests/test_island.py::test_a_sleeping_stack_falls_when_the_static_platform_under_it_is_destroyed",
       "tests/test_island.py::test_sleeping_stack_falls_when_middle_box_is_destroyed"),
      "destroying a static platform under a sleeping stack leaves the stack floating"),
    M("interpolated_getter_reads_the_pose", "bodies", "warpbody/world.py",
      '        return self._get_batch("interp_position", bodies)',
      '        return self._get_batch("position", bodies)',
      ("tests/test_bodies.py::test_batch_interpolated_poses_blend_the_last_two_steps",),
      "get_interpolated_positions returns the simulated pose"),
    M("create_body_keeps_the_slots_old_spin", "bodies", "kernels/bodies.py",
      "    angular_velocity[i] = _row_vec3(floats, 10)\n", "",
      ("tests/test_bodies.py::test_one_body_create_and_destroy_recycle_their_slot_cleanly",),
      "create_body leaves a reused slot's angular velocity: the new body spins as the destroyed one did"),
    M("repeated_ray_ignores_moves", "rays", "warpbody/raycast.py",
      "        return collision_group, collision_mask, exclude_static, st.pose_version, st.topology_version, st.capacity",
      "        return collision_group, collision_mask, exclude_static, st.topology_version, st.capacity",
      ("tests/test_raycast.py::test_a_repeated_ray_test_replays_its_launch_and_sees_every_change",),
      "a repeated ray test replays the launch of before a teleport or a step: it hits where bodies were"),
    M("zero_moment_refused", "bodies", "warpbody/bodies.py",
      "    flat = (mass > 0) & ~np.all(inertia >= 0, axis=1)", "    flat = (mass > 0) & ~np.all(inertia > 0, axis=1)",
      ("tests/test_mass_frame.py::test_a_zero_moment_locks_its_axis_as_bullets_zero_local_inertia",),
      "a given moment of 0 is refused: a Bullet character's zero localInertia cannot be ported"),
    M("snapshot_compound_materials_dropped", "safety", "warpbody/snapshot.py",
      "            materials.append(None if m is None else Material(*m))", "            materials.append(None)",
      ("tests/test_compound.py::test_materials_survive_nesting_snapshots_and_usd",),
      "a snapshot's compound children lose their own materials"),
    M("compound_child_material_ignored", "narrowphase", "kernels/hulls.py",
      "        if m[0] >= 0.0:\n            return m[0], m[1]", "        if m[0] < -1.0:\n            return m[0], m[1]",
      ("tests/test_compound.py::test_a_compound_childs_own_friction_decides_its_slide",),
      "a compound child's own material is ignored: every child slides on its body's friction"),
    M("compound_child_bounce_leaves_the_pass_out", "bodies", "warpbody/bodies.py",
      "    if restitution > 0 or type_id == COMPOUND:", "    if restitution > 0:",
      ("tests/test_compound.py::test_a_compound_childs_own_restitution_bounces_it",),
      "a body of restitution 0 whose child bounces does not add the restitution pass: the child never bounces"),
    M("usd_colliders_share_the_first_material", "usd", "warpbody/usd/load.py",
      "    own = len(set(bound)) > 1", "    own = False",
      ("tests/test_compound.py::test_a_hand_authored_body_of_two_differently_bound_colliders_keeps_both",),
      "a body's colliders bound to different materials all get the first one's"),
    M("release_one_body_wakes_no_island", "bodies", "kernels/bodies.py",
      "    if nl > 0:  # the sleeping islands' members", "    if nl < 0:  # the sleeping islands' members",
      ("tests/test_bodies.py::test_destroy_body_one_body_kernel_matches_the_batch_path",),
      "destroying one body wakes what touched it but not their sleeping islands: a stack sleeps on, cut in two"),
    M("release_one_body_keeps_the_points", "bodies", "kernels/bodies.py",
      "            manifold_point_count[ints[2 + q]] = 0", "            pass",
      ("tests/test_bodies.py::test_destroy_body_one_body_kernel_matches_the_batch_path",),
      "a destroyed body's contact points of the last step are still reported"),
    M("release_one_body_leaves_wanting_bodies", "bodies", "kernels/bodies.py",
      "            if activation_state[o] == WANTS_DEACTIVATION:", "            if activation_state[o] == -7:",
      ("tests/test_bodies.py::test_destroy_body_one_body_kernel_matches_the_batch_path",),
      "a body about to sleep stays WANTS_DEACTIVATION when what it rested on is destroyed"),
    M("destroy_bodies_accepts_duplicates", "bodies", "warpbody/bodies.py",
      "    if len(idx) > 1 and len(np.unique(idx)) != len(idx):", "    if False:",
      ("tests/test_bodies.py::test_destroy_bodies_removes_a_batch_and_the_stack_above_falls",),
      "a body listed twice is destroyed twice (its slot freed twice)"),
    M("undeclared_contact_buffer", "bodies", "warpbody/contacts.py",
      "        self.capacity = capacity\n",
      "        self.capacity = capacity\n        self.arrays[\"scratch\"] = wp.zeros(capacity, dtype=float, device=self.device)\n",
      ("tests/test_buffers.py",),
      "a buffer allocated outside the declarations (undocumented, invisible to describe())"),
    M("contact_slop_ten_times", "solver", "warpbody/contact_solver.py",
      "LINEAR_SLOP = 0.0005", "LINEAR_SLOP = 0.005",
      ("tests/test_scenes.py::test_pile_settles_inside_its_pen_and_sleeps",),
      "the position projection tolerates 5 mm of penetration per contact"),
    # ---- USD
    M("usd_quaternion_order", "usd", "warpbody/usd/export.py",
      "value = make(*r) if make else Gf.Quatf(r[3], r[0], r[1], r[2])",
      "value = make(*r) if make else Gf.Quatf(r[0], r[1], r[2], r[3])",
      ("tests/test_usd.py",),
      "orientations written (x, y, z, w) where USD wants the real part first"),
    M("usd_angular_velocity_radians", "usd", "warpbody/usd/load.py",
      "    ang = _attr_vec(api.GetAngularVelocityAttr(), reader.time) / _DEG",
      "    ang = _attr_vec(api.GetAngularVelocityAttr(), reader.time)",
      ("tests/test_usd.py",),
      "USD's degrees per second read as radians per second"),
    M("usd_volume_units", "usd", "warpbody/usd/mass.py",
      "        vol = shape.volume() / L**3  # in stage units",
      "        vol = shape.volume() / L**2  # in stage units",
      ("tests/test_usd.py",),
      "a density in a centimetre stage gives the wrong mass (volume converted as an area)"),
    # ---- rendering and debug drawing
    M("render_two_sided_lambert", "rendering", "kernels/render.py",
      "lambert = wp.max(wp.dot(n / ln, light), 0.0)",
      "lambert = wp.abs(wp.dot(n / ln, light))",
      ("tests/test_render.py",),
      "faces turned away from the light are lit as if facing it"),
    M("render_lines_not_depth_tested", "rendering", "kernels/render.py",
      "                        if on_top != 0 or z <= surface_depth(keys[py * width + px], pt, width, height, tan_x, tan_y,\n"
      "                                                             near, far, vertices, triangles) * (1.0 + depth_bias):",
      "                        if on_top == 0 or z <= surface_depth(keys[py * width + px], pt, width, height, tan_x, tan_y,\n"
      "                                                             near, far, vertices, triangles) * (1.0 + depth_bias):",
      ("tests/test_render.py",),
      "debug lines drawn through the bodies in front of them"),
    M("debug_sleeping_color", "rendering", "kernels/debug_draw.py",
      "    if state == ISLAND_SLEEPING:\n        return wp.vec3(0.0, 1.0, 0.0)",
      "    if state == ISLAND_SLEEPING:\n        return wp.vec3(1.0, 1.0, 1.0)",
      ("tests/test_debug_draw.py", "tests/test_examples.py::test_chapter4_images_show_white_wireframes_then_green_once_asleep"),
      "sleeping bodies drawn white instead of Bullet's green"),
    # ---- safety: the non-finite rollback
    M("non_finite_never_flagged", "safety", "kernels/step.py",
      "                and wp.isfinite(q[2]) and wp.isfinite(q[3])):\n            healthy[0] = 0",
      "                and wp.isfinite(q[2]) and wp.isfinite(q[3])):\n            healthy[0] = 1",
      ("tests/test_non_finite.py",),
      "a step that makes a body infinite goes on silently (the NaN then spreads through contacts)"),
    M("non_finite_step_counts", "safety", "kernels/step.py",
      "    guard[0] = 0\n    if healthy[0] != 0:", "    guard[0] = 0\n    if healthy[0] != 2:",
      ("tests/test_non_finite.py",),
      "the failed step counts as done, so nothing is rolled back or reported"),
    M("rollback_keeps_the_failed_step", "safety", "warpbody/pipeline.py",
      "        self.bodies.restore_step_state()\n", "",
      ("tests/test_non_finite.py",),
      "the error is raised but the world keeps the infinite poses of the failed step"),
    M("rollback_skips_the_sleep_timer", "safety", "kernels/step.py",
      "    dst.sleep_timer[i] = src.sleep_timer[i]\n", "",
      ("tests/test_non_finite.py",),
      "the sleep timers are not backed up: a rolled-back step still counts toward sleeping"),
    M("rollback_misses_woken_bodies", "safety", "kernels/island.py",
      "            back_up_body(i, step_serial[0], step_stamp, step_fields, step_backup)\n", "",
      ("tests/test_non_finite.py",),
      "a body woken inside the failed step is not copied first: the rollback leaves it awake, its "
      "pose and velocity those of the failed step"),
]


def _copy_tree(dest):
    for name in COPIED:
        src = os.path.join(ROOT, name)
        if os.path.isdir(src):
            shutil.copytree(src, os.path.join(dest, name),
                            ignore=shutil.ignore_patterns("__pycache__", "*.pyc", ".pytest_cache"))
        elif os.path.exists(src):
            shutil.copy2(src, os.path.join(dest, name))


def _apply(dest, m):
    path = os.path.join(dest, m.path)
    with open(path) as f:
        text = f.read()
    count = text.count(m.old)
    if count != 1:
        return f"snippet found {count} times"
    with open(path, "w") as f:
        f.write(text.replace(m.old, m.new))
    return None


def _env(dest):
    env = dict(os.environ)
    env["PYTHONPATH"] = dest + os.pathsep + env.get("PYTHONPATH", "")
    env.pop("PYTEST_ADDOPTS", None)
    return env


def _check_imports_from(dest):
    """The copy's warpbody and kernels must be the ones imported (an editable install of the
    checkout would otherwise serve the unmutated kernels)."""
    code = ("import os, warpbody, warpbody.kernels.island as k; "
            "print(os.path.realpath(warpbody.__file__)); print(os.path.realpath(k.__file__))")
    out = subprocess.run([sys.executable, "-c", code], cwd=dest, env=_env(dest), capture_output=True,
                         text=True, check=True).stdout.split()
    real = os.path.realpath(dest)
    bad = [p for p in out if not p.startswith(real + os.sep)]
    if bad:
        raise SystemExit(f"mutations: the copy is not what gets imported ({bad}); install warpbody "
                         "non-editable (pip install .) or run from a plain venv")


def _pytest(dest, tests, timeout):
    cmd = [sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", *tests]
    t0 = time.perf_counter()
    try:
        r = subprocess.run(cmd, cwd=dest, env=_env(dest), capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return None, "", time.perf_counter() - t0
    return r.returncode, r.stdout + r.stderr, time.perf_counter() - t0


def _first_failure(output):
    m = re.search(r"^FAILED (\S+)", output, re.M)
    return m.group(1).split("::", 1)[-1] if m else ""


def run_one(m, timeout, keep=False):
    dest = tempfile.mkdtemp(prefix=f"mut_{m.name}_")
    try:
        _copy_tree(dest)
        err = _apply(dest, m)
        if err:
            return {"name": m.name, "stage": m.stage, "result": "bad entry", "detail": err, "seconds": 0.0}
        rc, out, secs = _pytest(dest, m.tests, timeout)
        if rc is None:
            result, detail = "error", f"timed out after {timeout} s"
        elif rc == 1:
            result, detail = "caught", _first_failure(out)
        elif rc == 0:
            result, detail = "NOT CAUGHT", ""
        else:
            tail = out.strip().splitlines()[-3:]
            result, detail = "error", f"pytest exit {rc}: " + " | ".join(tail)
        return {"name": m.name, "stage": m.stage, "result": result, "detail": detail,
                "seconds": round(secs, 1), "file": m.path, "why": m.why}
    finally:
        if not keep:
            shutil.rmtree(dest, ignore_errors=True)


def baseline(selected, timeout, run_tests=True):
    """Check on an unmutated copy that it is the copy that gets imported, then (``run_tests``)
    that every selected test passes there."""
    tests = sorted({t for m in selected for t in m.tests})
    dest = tempfile.mkdtemp(prefix="mut_baseline_")
    try:
        _copy_tree(dest)
        _check_imports_from(dest)
        if not run_tests:
            return
        rc, out, secs = _pytest(dest, tests, timeout * 4)
    finally:
        shutil.rmtree(dest, ignore_errors=True)
    print(f"baseline: {len(tests)} test selections, pytest exit {rc} in {secs:.0f} s")
    if rc != 0:
        print(out[-3000:])
        raise SystemExit("mutations: the selected tests fail without any mutation")


def table(rows):
    head = ("mutation", "stage", "result", "seconds", "first failing test / detail")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        lines.append(f"| {r['name']} | {r['stage']} | {r['result']} | {r['seconds']} | {r['detail']} |")
    caught = sum(r["result"] == "caught" for r in rows)
    lines.append(f"\n{caught} of {len(rows)} caught")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--list", action="store_true")
    ap.add_argument("--only", nargs="+", default=None)
    ap.add_argument("--stage", default=None)
    ap.add_argument("--json", default=None)
    ap.add_argument("--no-baseline", action="store_true",
                    help="skip checking that the selected tests pass unmutated (a failing test would "
                         "make every entry that selects it look caught)")
    ap.add_argument("--timeout", type=float, default=600.0, help="seconds per entry")
    ap.add_argument("--keep", action="store_true", help="keep the mutated copies (debugging)")
    a = ap.parse_args(argv)
    names = [m.name for m in MUTATIONS]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise SystemExit(f"mutations: duplicate names {sorted(dup)}")
    selected = [m for m in MUTATIONS if (a.only is None or m.name in a.only)
                and (a.stage is None or m.stage == a.stage)]
    if a.only:
        unknown = set(a.only) - set(names)
        if unknown:
            raise SystemExit(f"mutations: unknown names {sorted(unknown)}")
    if a.list:
        for m in selected:
            print(f"{m.name:40s} {m.stage:12s} {m.why}")
        return 0
    baseline(selected, a.timeout, run_tests=not a.no_baseline)
    rows = []
    t0 = time.perf_counter()
    for k, m in enumerate(selected):
        r = run_one(m, a.timeout, a.keep)
        rows.append(r)
        print(f"[{k + 1}/{len(selected)}] {m.name}: {r['result']} ({r['seconds']} s) {r['detail']}", flush=True)
    print()
    print(table(rows))
    print(f"total {time.perf_counter() - t0:.0f} s")
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"rows": rows, "python": sys.version.split()[0]}, f, indent=1)
    return 0 if all(r["result"] == "caught" for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())

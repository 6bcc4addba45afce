"""Exact tooth-pair gaps (reducer.tooth_contact) against a dense-polygon distance of the profiles (shapely), the
zero-backlash symmetry of drive and coast flanks, and the conjugate action of perfect involutes."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from shapely.geometry import Polygon

from reducer import kinematics as kin
from reducer import profiles
from reducer import tooth_contact as tc
from reducer.design import load_design, shipped_designs

GAP_TOL = 0.05e-6  # m: the tolerance asked of the gaps; the polygons' chord error is below 1e-10 m at 1500 flank points


def _pose(design, theta_c, rng=None):
    c = kin.plate_centre(design, theta_c, 0)
    th1 = float(kin.nominal_output_angle(design, theta_c))
    th2 = kin.plate_tooth_turn(design, 0)
    if rng is not None:
        c = c + rng.normal(0.0, 10e-6, 2)
        th1 += rng.normal(0.0, 2e-4)
        th2 += rng.normal(0.0, 1e-4)
    return (0.0, 0.0, th1, float(c[0]), float(c[1]), th2)


def _polygon_check(design, outline1, outline2, n_poses, seed):
    g = tc.pair_geometry(design)
    rng = np.random.default_rng(seed)
    checked, worst = 0, 0.0
    for _ in range(n_poses):
        pose = _pose(design, rng.uniform(0, 2 * math.pi), rng)
        table = tc.contacts(g, pose, gap_max=60e-6)
        for j, k in {(int(r[tc.C_J]), int(r[tc.C_K])) for r in table if r[tc.C_GAP] > 0.3e-6}:
            mine = table[(table[:, tc.C_J] == j) & (table[:, tc.C_K] == k), tc.C_GAP].min()
            p1 = Polygon(profiles.place(outline1, angle=pose[2] + 2 * math.pi * j / g.z1))
            p2 = Polygon(profiles.place(outline2, angle=pose[5] + 2 * math.pi * k / g.z2, centre=pose[3:5]))
            worst = max(worst, abs(mine - p1.distance(p2)))
            checked += 1
    return checked, worst


@pytest.mark.parametrize("path", shipped_designs(), ids=lambda p: p.stem)
def test_gaps_equal_the_polygon_distance(path):
    design = load_design(path)
    o1 = profiles.tooth_outline(design.output_gear, n_involute=1500, n_fillet=20, n_tip=20)
    o2 = profiles.tooth_outline(design.plate_gear, n_involute=1500, n_fillet=20, n_tip=20)
    checked, worst = _polygon_check(design, o1, o2, 8, seed=3)
    assert checked > 80
    assert worst < GAP_TOL, f"largest |gap - polygon distance| = {worst * 1e6:.4f} um"


def test_rounded_tip_edges():
    """A tip rounding radius rho: each edge's centre lies rho from its own tooth's sharp outline (tangent to flank
    and tip circle), and an edge contact's gap is the polygon distance from that centre to the other tooth, less
    rho."""
    from shapely.geometry import Point

    base = load_design()
    rho = 0.2e-3
    design = dataclasses.replace(base, output_gear=dataclasses.replace(base.output_gear, tip_rounding_radius_m=rho),
                                 plate_gear=dataclasses.replace(base.plate_gear, tip_rounding_radius_m=rho))
    g = tc.pair_geometry(design)
    o1 = profiles.tooth_outline(design.output_gear, n_involute=4000, n_fillet=40, n_tip=400)
    o2 = profiles.tooth_outline(design.plate_gear, n_involute=4000, n_fillet=40, n_tip=400)
    own1, own2 = Polygon(o1).exterior, Polygon(o2).exterior
    for side in (1, -1):
        q1 = tc._w_edge(g, 0.0, 0.0, 0.0, side)
        q2 = tc._p_edge(g, 0.0, 0.0, 0.0, side)
        assert abs(own1.distance(Point(q1[0], q1[1])) - rho) < GAP_TOL
        assert abs(own2.distance(Point(q2[0], q2[1])) - rho) < GAP_TOL
    rng = np.random.default_rng(5)
    checked, worst = 0, 0.0
    for _ in range(10):
        pose = _pose(design, rng.uniform(0, 2 * math.pi), rng)
        for r in tc.contacts(g, pose, gap_max=60e-6):
            if r[tc.C_KIND] not in (1, 2) or r[tc.C_GAP] < 0.3e-6:
                continue
            j, k, side = int(r[tc.C_J]), int(r[tc.C_K]), int(r[tc.C_SIDE])
            phi1, phi2 = pose[2] + j * g.pitch1, pose[5] + k * g.pitch2
            if r[tc.C_KIND] == 1:
                q = tc._w_edge(g, 0.0, 0.0, phi1, side)
                other = Polygon(profiles.place(o2, angle=phi2, centre=pose[3:5]))
            else:
                q = tc._p_edge(g, pose[3], pose[4], phi2, side)
                other = Polygon(profiles.place(o1, angle=phi1))
            worst = max(worst, abs(other.distance(Point(q[0], q[1])) - rho - r[tc.C_GAP]))
            checked += 1
    assert checked > 30
    assert worst < GAP_TOL, f"largest |gap - polygon distance| = {worst * 1e6:.4f} um"


@pytest.mark.parametrize("path", shipped_designs(), ids=lambda p: p.stem)
def test_conjugate_action_and_zero_backlash(path):
    """Perfect involutes at the working centre distance: a pair on the line of action touches on both flanks
    (a_w solves the no-backlash equation), every other gap is positive, and the share of crank positions with a
    pair on the line is the contact ratio (0.942 for the shipped design: a stretch of each cycle has none)."""
    from reducer.gears import InternalPair

    design = load_design(path)
    g = tc.pair_geometry(design)
    n_pos, on_line = 200, 0
    for theta_c in np.arange(n_pos) / n_pos * 2 * math.pi / g.z2:
        table = tc.contacts(g, _pose(design, theta_c), gap_max=50e-6)
        flank = table[table[:, tc.C_KIND] == 0]
        on_line += np.count_nonzero(flank[:, tc.C_SIDE] == 1)
        for side in (1, -1):
            gaps = flank[flank[:, tc.C_SIDE] == side, tc.C_GAP]
            assert gaps.size == 0 or np.max(np.abs(gaps)) < 1e-12, gaps
        assert table[:, tc.C_GAP].min() > -1e-12
        # flank-flank forces act along the line of action: the arm about W's centre is -r_b1 (drive), +r_b1 (coast)
        np.testing.assert_allclose(np.abs(flank[:, tc.C_ARM1]), g.rb1, rtol=1e-12)
        np.testing.assert_allclose(flank[:, tc.C_ARM1] * flank[:, tc.C_SIDE], -g.rb1, rtol=1e-12)
    # the path of contact ends where the W tip begins to round (none here): eps = share of positions, to 1 / n_pos
    assert abs(on_line / n_pos - InternalPair.from_design(design).contact_ratio) <= 1.0 / n_pos


@pytest.mark.parametrize("path", shipped_designs(), ids=lambda p: p.stem)
def test_drive_and_coast_mirror_each_other(path):
    """Zero backlash, symmetric teeth: the drive gaps at mesh phase p are the coast gaps at phase -p."""
    design = load_design(path)
    g = tc.pair_geometry(design)
    for frac in (0.13, 0.3, 0.71):
        theta_c = frac * 2 * math.pi / g.z2
        a = tc.contacts(g, _pose(design, theta_c), gap_max=80e-6)
        b = tc.contacts(g, _pose(design, -theta_c), gap_max=80e-6)
        drive = np.sort(a[a[:, tc.C_SIDE] == 1, tc.C_GAP])
        coast = np.sort(b[b[:, tc.C_SIDE] == -1, tc.C_GAP])
        n = min(drive.size, coast.size) - 2  # the window's edge may cut one list earlier
        np.testing.assert_allclose(drive[:n], coast[:n], atol=1e-12)


def test_pitch_deviation_moves_the_flank_by_its_base_projection():
    """A tooth of W turned forward by f / r closes its drive gap by r_b1 f / r = f cos(alpha)."""
    base = load_design()
    z1 = base.output_gear.teeth
    f = 2e-6
    g0 = tc.pair_geometry(base)
    pose = _pose(base, 0.0)
    t0 = tc.contacts(g0, pose, gap_max=50e-6)
    row = t0[(t0[:, tc.C_KIND] == 0) & (t0[:, tc.C_SIDE] == 1)][0]
    j = int(row[tc.C_J])
    devs = [0.0] * z1
    devs[j] = f
    design = dataclasses.replace(base, tooth_errors=dataclasses.replace(base.tooth_errors,
                                                                        output_pitch_deviations_m=tuple(devs)))
    t1 = tc.contacts(tc.pair_geometry(design), pose, gap_max=50e-6)
    moved = t1[(t1[:, tc.C_KIND] == 0) & (t1[:, tc.C_SIDE] == 1) & (t1[:, tc.C_J] == j), tc.C_GAP]
    expected = -f * math.cos(base.output_gear.pressure_angle_rad)
    np.testing.assert_allclose(moved, expected, rtol=1e-9)


def test_the_normal_line_foot_without_trigonometry_is_the_angle_sum_and_difference():
    """tooth_contact._foot gives (cos t, sin t) of t = angle(d) -+ angle(r_b, w), w = sqrt(|d|^2 - r_b^2), by the
    angle formulas: equal to the trigonometric form to rounding (1e-14), for points all round the gear."""
    rng = np.random.default_rng(3)
    for _ in range(2000):
        rb = rng.uniform(0.02, 0.08)
        rho = rb * rng.uniform(1.0001, 1.6)
        phi = rng.uniform(-math.pi, math.pi)
        dx, dy = rho * math.cos(phi), rho * math.sin(phi)
        rq2 = dx * dx + dy * dy
        w = math.sqrt(rq2 - rb * rb)
        for side, sign in ((1, -1.0), (-1, 1.0)):
            t = math.atan2(dy, dx) + sign * math.atan2(w, rb)
            c, s = tc._foot(dx, dy, rb, w, side, rq2)
            assert abs(c - math.cos(t)) < 1e-14 and abs(s - math.sin(t)) < 1e-14, (side, c, s, t)
            assert abs(c * c + s * s - 1.0) < 1e-14

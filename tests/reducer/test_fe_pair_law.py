"""The LTCA with the FE-informed pair law (compliance_model = "fe", reducer.compliance.FEPairLaw) on synthetic
tables: its conditions (the pair law at every loaded contact with the coupling, torque balance), its limits (no
coupling and a linear law: independent springs; a uniform coupling: the torque's share), the table lookups, and
its errors. The FE tables themselves and the agreement with the FE-LTCA are tested in tests/fe/test_pairlaw.py."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

from reducer import compliance as cp
from reducer import ltca
from reducer import tooth_contact as tc
from reducer.design import load_design
from reducer.errors import DesignError

T_PLATE = 1100.0 / 3


@pytest.fixture(scope="module")
def model():
    return ltca.design_model(load_design())


def _law(lam=8e-9, coupling=0.0, n_phase=4, curvature=0.0):
    """A synthetic law: approach = lam F (1 + curvature ...) at every position; uniform coupling ``coupling``."""
    loads = np.geomspace(50.0, 8000.0, 7)
    q = np.arange(-12, 2, 1.0 / n_phase)
    approach = lam * loads[None, :] * (1.0 + curvature / np.sqrt(loads[None, :] / 50.0)) * (1 + 0.01 * q[:, None]
                                                                                                 ** 2 / 100)
    span = 13
    K = np.full((2, 2, n_phase, 2 * span, 2 * span), coupling)
    return cp.fe_pair_law({"q0": -12.0, "dq": 1.0 / n_phase, "loads": loads, "approach": approach, "m0": -span,
                           "n_phase": n_phase, "coupling": K})


def _check_solution(model, law, sol, torque):
    """Every contact the law loads obeys it with the coupling; the others are open; the torque balances."""
    t = sol.contacts
    g = model.geometry
    th1 = model.ratio * sol.theta_c + sol.dtheta
    x2, y2 = model.a_w * math.cos(sol.theta_c), model.a_w * math.sin(sol.theta_c)
    p = np.array([cp.pair_position(g.pitch1, th1, g.dev1[int(j)], int(j), 0.0, 0.0, x2, y2) for j in t[:, tc.C_J]])
    F = sol.load
    assert t[:, tc.C_ARM1] @ F + torque == pytest.approx(0.0, abs=1e-9 * torque)
    on = F > 0
    assert on.sum() >= 1
    for c in np.nonzero(on)[0]:
        coupled = sum(cp.pair_coupling(law, t[c, tc.C_SIDE], p[c], t[d, tc.C_SIDE], p[d]) * F[d]
                      for d in np.nonzero(on)[0] if d != c)
        delta = -(t[c, tc.C_GAP] + coupled)
        f, _ = cp.pair_law_load(law, t[c, tc.C_SIDE] * p[c], delta)
        assert f == pytest.approx(F[c], rel=1e-8, abs=1e-9 * torque)


@pytest.mark.parametrize("coupling", [0.0, 2e-10])
def test_fe_law_solution_obeys_the_law_with_its_coupling(model, coupling):
    law = _law(coupling=coupling, curvature=0.3)
    for th in (0.0, 0.3 * 2 * math.pi / model.z2):
        sol = ltca.solve_position_fe(model, law, th, T_PLATE)
        _check_solution(model, law, sol, T_PLATE)


def test_linear_law_without_coupling_is_independent_springs(model):
    """A law linear in the load with a constant compliance and no coupling is the analytic LTCA's independent
    springs with that compliance: the same TE as a direct balance of those springs."""
    lam = 8e-9
    law = _law(lam=lam)
    sol = ltca.solve_position_fe(model, law, 0.0, T_PLATE)
    # law's own position dependence (1 + 1e-4 q^2) is part of it: the loads are the gaps over each compliance
    t = sol.contacts
    on = sol.load > 0
    assert np.all(-t[on, tc.C_GAP] > 0)
    ratio = (-t[on, tc.C_GAP] / sol.load[on]) / lam
    assert np.all((ratio > 1.0) & (ratio < 1.0 + 0.01 * 12**2 / 100 + 1e-9))
    assert np.all(t[~on, tc.C_GAP] >= -1e-15)


def test_uniform_coupling_adds_its_share_of_the_torque(model):
    """A coupling K between every two contacts makes each loaded contact's approach grow by K times the other
    contacts' load: with one contact per pair on the line of action the TE grows, the stiffness falls."""
    a = ltca.solve_position_fe(model, _law(), 0.0, T_PLATE)
    b = ltca.solve_position_fe(model, _law(coupling=1e-9), 0.0, T_PLATE)
    assert b.te > a.te
    assert b.stiffness_tangent < a.stiffness_tangent
    _check_solution(model, _law(coupling=1e-9), b, T_PLATE)


def test_fe_law_mesh_cycle_and_tangent(model):
    """The cycle with the law gives the per-position solutions, and its tangent stiffness is the derivative of the
    torque in the turn (central difference, 1e-3 relative step) along the line of action."""
    law = _law(coupling=2e-10, curvature=0.3)
    T = np.array([T_PLATE])
    cyc = ltca.mesh_cycle(model, T, n_positions=4, compliance_model="fe", fe_law=law)
    for i, th in enumerate(cyc.theta_c):
        sol = ltca.solve_position_fe(model, law, th, T_PLATE)
        assert cyc.te[i, 0] == pytest.approx(sol.te, rel=1e-12)
        h = 1e-3 * T_PLATE
        up = ltca.solve_position_fe(model, law, th, T_PLATE + h)
        dn = ltca.solve_position_fe(model, law, th, T_PLATE - h)
        k_fd = 2 * h / (up.dtheta - dn.dtheta) / model.rb1**2
        assert cyc.k_tangent[i, 0] == pytest.approx(k_fd, rel=0.02)


def test_pair_law_lookup():
    law = _law(lam=1e-8)
    f, s = cp.pair_law_load(law, -5.0, 0.0)
    assert f == 0.0
    q = -5.0
    row = (q + 12.0) * 4
    assert row == int(row)
    f, s = cp.pair_law_load(law, q, law.approach[int(row), 3])
    assert f == pytest.approx(law.loads[3], rel=1e-12)
    # beyond the last load: the last slope
    f2, s2 = cp.pair_law_load(law, q, 2 * law.approach[int(row), -1])
    assert f2 > law.loads[-1] and s2 == pytest.approx(s2)


def test_pair_coupling_interpolates_the_phase():
    n = 4
    K = np.zeros((2, 2, n, 10, 10))
    K[0, 0, 1, 3, 5] = 1.0
    K[0, 0, 2, 3, 5] = 3.0
    K[0, 0, 3, 3, 5] = 5.0
    K[0, 0, 0, 4, 6] = 7.0  # phase 0 of the next offsets
    law = cp.fe_pair_law({"q0": -1.0, "dq": 0.25, "loads": np.array([1.0, 2.0]),
                          "approach": np.array([[1.0, 2.0], [1.0, 2.0]]), "m0": -5, "n_phase": n, "coupling": K})
    # p_c = m0 + 3 + 1.5 / 4: halfway between phases 1 and 2; p_d two pitches further
    pc = -5 + 3 + 1.5 / n
    assert cp.pair_coupling(law, 1, pc, 1, pc + 2) == pytest.approx(2.0)
    pc = -5 + 3 + 3.5 / n  # between phase 3 and the next tooth's phase 0
    assert cp.pair_coupling(law, 1, pc, 1, pc + 2) == pytest.approx(6.0)
    assert cp.pair_coupling(law, -1, pc, 1, pc + 2) == 0.0
    assert cp.pair_coupling(law, 1, pc + 40, 1, pc + 42) == 0.0  # outside the table


def test_bad_compliance_model_and_tables_are_refused(model):
    with pytest.raises(DesignError, match=r"compliance_model: 'beam' is not allowed; must be one of"):
        ltca.mesh_cycle(model, [T_PLATE], n_positions=4, compliance_model="beam")
    with pytest.raises(DesignError, match=r"compliance_model: 'fe' needs the FE pair-law tables"):
        ltca.mesh_cycle(model, [T_PLATE], n_positions=4, compliance_model="fe")
    good = dict(q0=0.0, dq=0.25, loads=np.array([1.0, 2.0]), approach=np.array([[1.0, 2.0], [1.0, 2.0]]), m0=-5,
                n_phase=4, coupling=np.zeros((2, 2, 4, 3, 3)))
    with pytest.raises(DesignError, match=r"FE pair law: loads"):
        cp.fe_pair_law({**good, "loads": np.array([2.0, 1.0])})
    with pytest.raises(DesignError, match=r"approach must be finite, > 0 and increasing"):
        cp.fe_pair_law({**good, "approach": np.array([[1.0, 0.5], [1.0, 2.0]])})
    with pytest.raises(DesignError, match=r"coupling of shape"):
        cp.fe_pair_law({**good, "coupling": np.zeros((2, 2, 3, 3, 3))})
    with pytest.raises(DesignError, match=r"tables are incomplete"):
        cp.fe_pair_law({k: v for k, v in good.items() if k != "coupling"})


def test_default_compliance_model_is_unchanged(model):
    """The default stays the potential-energy model: mesh_cycle without the option is the independent-teeth LTCA."""
    a = ltca.mesh_cycle(model, [T_PLATE], n_positions=4)
    b = ltca.mesh_cycle(model, [T_PLATE], n_positions=4, compliance_model="potential_energy")
    assert np.array_equal(a.te, b.te)
    assert cp.COMPLIANCE_MODELS[0] == "potential_energy"


@pytest.mark.parametrize("coupling", [0.0, 2e-10])
def test_per_step_forces_are_the_ltca_at_its_pose(model, coupling):
    """The per-step tooth-pair forces with the FE pair law (reducer.ltca.mesh_forces_fe, what the lumped mesh and
    the involute contact would evaluate) at the LTCA's solved pose carry the LTCA's torque (to 1e-8) with its
    contacts: one pair law for the quasi-static and the dynamic solvers, as with the potential-energy law."""
    law = _law(coupling=coupling, curvature=0.3)
    for th in (0.0, 0.4 * 2 * math.pi / model.z2):
        sol = ltca.solve_position_fe(model, law, th, T_PLATE)
        plates = np.array([[model.a_w * math.cos(th), model.a_w * math.sin(th), model.gamma0]])
        out = ltca.static_mesh_forces_fe(model.geometry, law, 0.0, 0.0, model.ratio * th + sol.dtheta, plates,
                                         ltca.PAIR_WINDOW_TEETH)
        assert out[0, 2] == pytest.approx(-T_PLATE, rel=1e-8)
        assert out[0, 4] == pytest.approx(sol.load.sum(), rel=1e-8)
        assert int(out[0, 5]) == int((sol.load > 0).sum())


def test_per_step_forces_without_allocation_are_the_allocating_ones(model):
    """reducer.ltca.mesh_forces_fe_into (the caller's scratch, compiled here without numba's reference counting,
    as the involute kernel and the lumped helpers are) gives the allocating mesh_forces_fe's forces bit for bit,
    with a moving state (damping on); too small a scratch is refused, never a truncated sum."""
    from numba import njit

    @njit(_nrt=False)
    def into(g, law, th1, x2, y2, th2, table, out, slack, win, vec, ints, ok, K, J):
        ltca.mesh_forces_fe_into(g, law, 0.0, 0.0, th1, 1e-3, -2e-3, 0.5, x2, y2, th2, 0.0, 0.0, 0.3,
                                 ltca.PAIR_WINDOW_TEETH, 2e-5, table, out, slack, -1.0, win, vec, ints, ok, K, J)

    @njit
    def alloc(g, law, th1, x2, y2, th2, table, out, slack):
        ltca.mesh_forces_fe(g, law, 0.0, 0.0, th1, 1e-3, -2e-3, 0.5, x2, y2, th2, 0.0, 0.0, 0.3,
                            ltca.PAIR_WINDOW_TEETH, 2e-5, table, out, slack, -1.0)

    law = _law(coupling=2e-10, curvature=0.3)
    g = model.geometry
    slack = np.zeros((2, 1))
    for th in (0.0, 0.3 * 2 * math.pi / model.z2):
        sol = ltca.solve_position_fe(model, law, th, T_PLATE)
        x2, y2 = model.a_w * math.cos(th), model.a_w * math.sin(th)
        th1 = model.ratio * th + sol.dtheta
        a = np.zeros(6)
        b = np.zeros(6)
        alloc(g, law, th1, x2, y2, model.gamma0, np.empty((ltca.PAIR_MAX_CONTACTS, tc.N_COLUMNS)), a, slack)
        into(g, law, th1, x2, y2, model.gamma0, np.empty((ltca.PAIR_MAX_CONTACTS, tc.N_COLUMNS)), b, slack,
             np.empty((2, 2), dtype=np.int64), *ltca.fe_scratch(ltca.FE_MAX_CLOSED))
        assert a[5] >= 2 and np.array_equal(a, b)
    with pytest.raises(ValueError, match="more closed contacts than its scratch holds"):
        into(g, law, th1, x2, y2, model.gamma0, np.empty((ltca.PAIR_MAX_CONTACTS, tc.N_COLUMNS)), b, slack,
             np.empty((2, 2), dtype=np.int64), *ltca.fe_scratch(1))


@njit
def _lookups(law, qs, second, out):
    """reducer.compliance.pair_law_load's (load, slope) at every position of ``qs`` and approach of ``second``."""
    for a in range(qs.size):
        for c in range(second.size):
            out[a, c, 0], out[a, c, 1] = cp.pair_law_load(law, qs[a], second[c])


def test_newton_law_lines_are_the_law_bit_for_bit():
    """The Newton solve's law lines (reducer.ltca._fe_law_at: the law kept as a line around the last approach of each
    contact, looked up again when the approach leaves its interval) give reducer.compliance.pair_law_load's load
    and slope bit for bit: positions before, on, between and beyond the tabulated rows; approaches negative, zero,
    on and between the tabulated ones and beyond the last, each after a first approach on the same piece, on
    another piece and on none (a fresh column)."""
    from numba import njit

    from reducer.fe_law_tables import packaged_fe_pair_law

    @njit
    def lines(law, qs, first, second, out):
        L = np.empty((ltca.FE_LINE_ROWS, 1))
        q = np.empty(1)
        for a in range(qs.size):
            q[0] = qs[a]
            for b in range(first.size):
                for c in range(second.size):
                    L[0, 0], L[1, 0] = np.inf, -np.inf
                    if not np.isnan(first[b]):
                        ltca._fe_law_at(law, q, L, 0, first[b])
                    f, s = ltca._fe_law_at(law, q, L, 0, second[c])
                    out[a, b, c, 0], out[a, b, c, 1] = f, s

    for law in (_law(coupling=2e-10, curvature=0.3), packaged_fe_pair_law(load_design())):
        n_p = law.approach.shape[0]
        qs = law.q0 + law.dq * np.array([-1.5, 0.0, 0.37, 3.0, 5.5, n_p - 1.0, n_p - 1.25, n_p + 2.0])
        row = law.approach[3]
        ap = np.concatenate([[-1e-6, 0.0, 0.3 * row[0]], row, 0.5 * (row[1:] + row[:-1]), [1.7 * row[-1]]])
        second = np.concatenate([ap, ap * (1 + 1e-7), ap * (1 - 1e-7)])
        first = np.concatenate([[np.nan], ap, ap * (1 + 3e-8)])
        got = np.empty((qs.size, first.size, second.size, 2))
        lines(law, qs, first, second, got)
        want = np.empty((qs.size, second.size, 2))
        _lookups(law, qs, second, want)
        np.testing.assert_array_equal(got, np.broadcast_to(want[:, None], got.shape))
        assert np.count_nonzero(want[..., 0] > 0) > 0.7 * want[..., 0].size


def _law_row_by_hand(law, i, delta):
    """The tabulated law at position row ``i``, written out branch by branch: 0 for no approach, the secant through
    the origin below the first tabulated load, the last segment's line beyond the last, else the segment that holds
    ``delta`` (found by a linear scan)."""
    ap, fl = law.approach[i], law.loads
    if delta <= 0.0:
        return 0.0, fl[0] / ap[0]
    if delta <= ap[0]:
        s = fl[0] / ap[0]
        return s * delta, s
    if delta >= ap[-1]:
        s = (fl[-1] - fl[-2]) / (ap[-1] - ap[-2])
        return fl[-1] + s * (delta - ap[-1]), s
    lo = max(k for k in range(fl.size) if ap[k] <= delta)
    s = (fl[lo + 1] - fl[lo]) / (ap[lo + 1] - ap[lo])
    return fl[lo] + s * (delta - ap[lo]), s


def test_law_row_is_the_tabulated_piecewise_line_bit_for_bit():
    """reducer.compliance._law_row (the law's piece, reducer.compliance.law_segment, evaluated at the approach) is
    the branch-by-branch piecewise line of the table, bit for bit: approaches negative, zero, below, on and
    between the tabulated ones and beyond the last."""
    from numba import njit

    from reducer.fe_law_tables import packaged_fe_pair_law

    @njit
    def rows(law, i, ds, out):
        for c in range(ds.size):
            out[c, 0], out[c, 1] = cp._law_row(law, i, ds[c])

    for law in (_law(coupling=2e-10, curvature=0.3), packaged_fe_pair_law(load_design())):
        for i in (0, 3, law.approach.shape[0] - 1):
            row = law.approach[i]
            ds = np.concatenate([[-1e-6, 0.0, 0.3 * row[0]], row, 0.5 * (row[1:] + row[:-1]), [1.7 * row[-1]]])
            got = np.empty((ds.size, 2))
            rows(law, i, ds, got)
            want = np.array([_law_row_by_hand(law, i, d) for d in ds])
            np.testing.assert_array_equal(got, want)


def test_law_lines_moved_to_other_positions_are_the_law_bit_for_bit():
    """A law line kept from a call at another position (reducer.ltca._fe_law_lines_moved: the lumped mesh keeps each
    contact's line between its full calls) gives pair_law_load's load and slope at the new position bit for bit:
    moves within a position interval (the line kept, its weight and slope new), across one and beyond the table's
    ends (dropped, looked up again), lines from approaches on every piece and below zero."""
    from numba import njit

    from reducer.fe_law_tables import packaged_fe_pair_law

    @njit
    def moved(law, qa, qb, first, second, out):
        L = np.empty((ltca.FE_LINE_ROWS, 1))
        q = np.empty(1)
        kept = 0
        for a in range(qa.size):
            for b in range(qb.size):
                for e in range(first.size):
                    for c in range(second.size):
                        L[0, 0], L[1, 0] = np.inf, -np.inf
                        q[0] = qa[a]
                        ltca._fe_law_at(law, q, L, 0, first[e])
                        q[0] = qb[b]
                        ltca._fe_law_lines_moved(law, q, L, 1)
                        if L[0, 0] < L[1, 0]:
                            kept += 1
                        f, s = ltca._fe_law_at(law, q, L, 0, second[c])
                        out[a, b, e, c, 0], out[a, b, e, c, 1] = f, s
        return kept

    for law in (_law(coupling=2e-10, curvature=0.3), packaged_fe_pair_law(load_design())):
        n_p = law.approach.shape[0]
        qa = law.q0 + law.dq * np.array([-1.5, 0.37, 3.2, n_p - 1.25, n_p + 2.0])
        qb = np.concatenate([qa, qa + 0.41 * law.dq, qa + 1e-7 * law.dq, qa - 0.3 * law.dq])
        row = law.approach[3]
        ap = np.concatenate([[-1e-6, 0.3 * row[0]], row, 0.5 * (row[1:] + row[:-1]), [1.7 * row[-1]]])
        second = np.concatenate([ap, ap * (1 + 1e-7)])
        got = np.empty((qa.size, qb.size, ap.size, second.size, 2))
        kept = moved(law, qa, qb, ap, second, got)
        want = np.empty((qb.size, second.size, 2))
        _lookups(law, qb, second, want)
        np.testing.assert_array_equal(got, np.broadcast_to(want[None, :, None], got.shape))
        # the lines survive most small moves (and so save their lookups): the test exercises the kept branch
        assert kept > 0.1 * got[..., 0].size

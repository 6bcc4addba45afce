"""``stiffness_model = "ltca"`` with ``compliance_model = "fe"``: the lumped tooth-pair mesh with the committed
FE-informed pair law (reducer.ltca.kept_mesh_forces_fe_into, chosen by the law's type): at the LTCA-with-the-law's
pose it carries that LTCA's torque with its pairs, its kept contacts move to first order, the compiled right-hand
side is the Python one, the other models' params carry none of the law's arrays, and a design without committed
tables is refused in one line."""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import pytest

from lumped import compiled, model
from reducer import ltca
from reducer.compliance import FEPairLaw, PairCompliance
from reducer.design import load_design, shipped_designs
from reducer.errors import DesignError
from reducer.fe_law_tables import packaged_fe_pair_law


@pytest.fixture(scope="module", params=[p.name for p in shipped_designs()])
def design(request):
    return load_design(next(p for p in shipped_designs() if p.name == request.param))


def _fe_params(design, **overrides):
    return model.build_params(design, design.case("vp360"), stiffness_model="ltca", support_crank="prescribed",
                              compliance_model="fe", ramp_time=0.0, **overrides)


def _ltca_pose(design, p, fraction, torque):
    m = ltca.design_model(design)
    theta_c = fraction * 2 * math.pi / m.z2
    sol = ltca.solve_position_fe(m, packaged_fe_pair_law(design), theta_c, torque)
    n_dof = model.dof_count(p)
    q, v = np.zeros(n_dof), np.zeros(n_dof)
    q[2] = sol.dtheta
    return theta_c / p.omega_c, q, v, sol


@pytest.mark.parametrize("fraction", [0.0, 0.31, 0.77])
def test_the_fe_ltca_pose_carries_the_fe_ltca_torque(design, fraction):
    """Plate 0 at crank angle theta_c, W turned by the LTCA-with-the-FE-law's dtheta at the case's load per plate,
    the plates at their nominal poses, no damping: the mesh's torque on W is that LTCA's torque to 1e-8 (its Newton
    tolerance; the involute contact's test holds the same) and the contacts carrying load are its pairs."""
    p = _fe_params(design, mesh_beta=0.0)
    assert isinstance(p.pair_compliance, FEPairLaw)
    torque = design.case("vp360").load_torque_N_m / design.layout.n_plates
    t, q, v, sol = _ltca_pose(design, p, fraction, torque)
    _, mesh_f, _, _, contacts, mesh_w = model.evaluate(t, q, v, p)
    assert mesh_w[0, 2] == pytest.approx(-torque, rel=1e-8)
    assert mesh_f[0] == pytest.approx(sol.load.sum(), rel=1e-8)
    assert contacts[0] == np.count_nonzero(sol.load > 0)
    if design.output_gear.teeth % design.layout.n_plates == 0:  # every plate at the same mesh phase (z1 = 63)
        np.testing.assert_allclose(mesh_w[:, 2], -torque, rtol=1e-8)


def test_the_kept_fe_contacts_move_to_first_order(design):
    """Within PAIR_REUSE_TRAVEL of the poses the contacts were found at, the FE law's kept contacts are solved again
    with their gaps moved to first order and their coupling kept (reducer.ltca.table_mesh_forces_fe_into): W turned
    by a fifth of that travel gives the fresh evaluation's mesh torque to 1e-8 and its change to 1%."""
    p = _fe_params(design, mesh_beta=0.0)
    t, q, v, _ = _ltca_pose(design, p, 0.31, design.case("vp360").load_torque_N_m / design.layout.n_plates)
    base = model.evaluate(t, q, v, p)[5][:, 2].copy()
    kept_pose = p.pair_state[:, 8:14].copy()
    q[2] += 0.2 * ltca.PAIR_REUSE_TRAVEL / (ltca.PAIR_SLACK_SAFETY * p.pair_reach)
    reused = model.evaluate(t, q, v, p)[5][:, 2]
    np.testing.assert_array_equal(p.pair_state[:, 8:14], kept_pose)  # the kept contacts were used
    fresh = model.evaluate(t, q, v, model.with_overrides(p, pair_state=np.zeros_like(p.pair_state)))[5][:, 2]
    assert np.all(np.abs(fresh - base) > 0)
    np.testing.assert_allclose(reused, fresh, rtol=1e-8)
    np.testing.assert_allclose(reused - base, fresh - base, rtol=1e-2)


def test_fe_damping_is_linear_in_the_rate_and_of_the_stiffness_size(design):
    """W turning at a small rate u / r_b1 relative to the plates closes every flank at about u: with the FE law each
    loaded pair is damped by beta times its secant stiffness F / delta (reducer.ltca._fe_newton_into), so the torque
    on W changes in proportion to u (2u: twice the change, to 1e-3) and by -beta k r_b1 u with k below the LTCA's
    tangent stiffness k_t (the secant of a stiffening pair is below its tangent; the coupling of the pairs lowers
    the response further) and above half of it (measured: 0.89 k_t shipped, 0.92 k_t second design)."""
    p = model.build_params(design, design.case("vp360"), stiffness_model="ltca", support_crank="prescribed",
                           compliance_model="fe", ramp_time=0.0, omega_c=1e-6)
    torque = design.case("vp360").load_torque_N_m / design.layout.n_plates
    t, q, v, sol = _ltca_pose(design, p, 0.4, torque)
    base = model.evaluate(t, q, v, p)[5][0, 2]
    u = 1e-4
    changes = []
    for rate in (u, 2 * u):
        v[2] = rate / p.rb1
        changes.append(model.evaluate(t, q, v, p)[5][0, 2] - base)
    assert p.mesh_beta > 0
    assert changes[1] == pytest.approx(2 * changes[0], rel=1e-3)
    k = -changes[0] / (p.mesh_beta * p.rb1 * u)
    assert 0.5 * sol.stiffness_tangent < k < sol.stiffness_tangent


def test_compiled_rhs_equals_the_python_rhs(design):
    """The compiled right-hand side with the FE law (its scratch in the params, the choice by type) gives the
    Python one's values bit for bit along a sequence of states: a loaded pose, one within the kept contacts'
    travel (the table path), one beyond it, with velocities (the law's damping)."""
    p = model.build_params(design, design.case("vp360"), stiffness_model="ltca", support_crank="free",
                           compliance_model="fe")
    torque = design.case("vp360").load_torque_N_m / design.layout.n_plates
    t, q, v, _ = _ltca_pose(design, p, 0.31, torque)
    t = 0.5  # after the ramp
    rng = np.random.default_rng(1)
    small = 0.2 * ltca.PAIR_REUSE_TRAVEL / (ltca.PAIR_SLACK_SAFETY * p.pair_reach)
    states = []
    for dq in (0.0, small, 1e-6):
        y = np.concatenate([q, 1e-3 * rng.standard_normal(q.size)])
        y[2] = q[2] + dq
        states.append(y)
    pp, pc = model.with_overrides(p), model.with_overrides(p)
    for y in states:
        np.testing.assert_array_equal(compiled.rhs_compiled(t, y, pc), model.rhs(t, y, pp))
    assert np.abs(model.rhs(t, states[0], model.with_overrides(p))).max() > 0


def test_other_models_carry_none_of_the_fe_law():
    """Params of the Table-2 models carry no tooth pairs and no FE scratch whatever the compliance model (the
    compiled code of the fast path is unchanged); the potential-energy tooth pairs carry their compliance and no FE
    scratch; the FE law's params carry the law and its scratch, and refuse to lose either."""
    design = load_design()
    case = design.case("vp360")
    for name in ("constant", "harmonic", "ishikawa"):
        for cm in ("potential_energy", "fe"):
            p = model.build_params(design, case, stiffness_model=name, compliance_model=cm)
            assert p.pair_geometry is None and p.pair_compliance is None and p.fe_scratch is None
    pe = model.build_params(design, case, stiffness_model="ltca", compliance_model="potential_energy")
    assert isinstance(pe.pair_compliance, PairCompliance) and pe.fe_scratch is None
    fe = model.build_params(design, case, stiffness_model="ltca", compliance_model="fe")
    assert isinstance(fe.pair_compliance, FEPairLaw) and fe.fe_scratch is not None
    copy = model.with_overrides(fe)
    assert all(a is not b for a, b in zip(copy.fe_scratch, fe.fe_scratch, strict=True))  # each params its own
    with pytest.raises(DesignError, match="fe_scratch"):
        model.with_overrides(fe, fe_scratch=None)
    with pytest.raises(DesignError, match="fe_scratch"):
        model.with_overrides(pe, fe_scratch=fe.fe_scratch)


def test_a_design_without_committed_tables_is_refused_in_one_line():
    """compliance_model "fe" on a design whose numbers have no committed FE pair-law table (W's bore changed): one
    line naming the design, the command that computes tables and the other choice; an unknown model named."""
    design = load_design()
    edited = dataclasses.replace(design, output_gear=dataclasses.replace(
        design.output_gear, body_radius_m=design.output_gear.body_radius_m * 1.01))
    case = design.case("vp360")
    with pytest.raises(DesignError) as err:
        model.build_params(edited, case, stiffness_model="ltca", compliance_model="fe")
    msg = str(err.value)
    assert "\n" not in msg and repr(design.name) in msg
    assert "python -m fe pairlaw" in msg and "--write" in msg and "'potential_energy'" in msg
    model.build_params(edited, case, stiffness_model="ltca", compliance_model="potential_energy")  # the other choice
    with pytest.raises(DesignError, match="compliance_model: 'beams' is not allowed"):
        model.build_params(design, case, stiffness_model="ltca", compliance_model="beams")


def test_a_design_with_another_clearance_builds_with_the_shipped_law():
    """A Monte Carlo sample or an edited copy that changes a bearing's clearance keeps its teeth: the FE law's params
    build from the shipped design's committed table (the key holds only what the law depends on)."""
    design = load_design()
    bearing = dataclasses.replace(design.planetary_bearing,
                                  radial_clearance_m=design.planetary_bearing.radial_clearance_m + 5e-6)
    edited = dataclasses.replace(design, planetary_bearing=bearing, name="sample_3")
    case = design.case("vp360")
    p = model.build_params(edited, case, stiffness_model="ltca", compliance_model="fe")
    nominal = model.build_params(design, case, stiffness_model="ltca", compliance_model="fe")
    assert isinstance(p.pair_compliance, FEPairLaw) and p.fe_scratch is not None
    for f in FEPairLaw._fields:
        assert np.array_equal(np.asarray(getattr(p.pair_compliance, f)),
                              np.asarray(getattr(nominal.pair_compliance, f)))
    assert p.k_mesh == nominal.k_mesh and p.clr_pb == nominal.clr_pb + 5e-6


def test_the_result_names_its_compliance_model():
    """A lumped result says which tooth-pair compliance it ran with (``lumped_compliance_model``): for ``ltca`` the
    law's type (whether the params came ready or not), for ``ltca_linear`` the one asked for, none without tooth pairs
    (Table-2); one short run of each kind through solve.run with the default (the FE law's run is not compiled here:
    its attributes come from the same function)."""
    from lumped import solve
    from reducer.compliance import DEFAULT_COMPLIANCE_MODEL

    design = load_design()
    case = design.case("vp360")
    for cm in ("fe", "potential_energy"):
        p = model.build_params(design, case, stiffness_model="ltca", compliance_model=cm)
        assert solve.compliance_model_of(p, None) == solve.compliance_model_of(p, cm) == cm
        lin = model.build_params(design, case, stiffness_model="ltca_linear", compliance_model=cm)
        assert solve.compliance_model_of(lin, cm) == cm and solve.compliance_model_of(lin, None) is None
    harmonic = model.build_params(design, case, stiffness_model="harmonic")
    assert solve.compliance_model_of(harmonic, DEFAULT_COMPLIANCE_MODEL) is None
    short = dataclasses.replace(case, duration_s=0.002, ramp_time_s=0.001)
    run = functools.partial(solve.run, design, short, case_name="vp360", support_crank="prescribed")
    assert run(stiffness_model="ltca").attrs["lumped_compliance_model"] == DEFAULT_COMPLIANCE_MODEL
    assert "lumped_compliance_model" not in run(stiffness_model="harmonic").attrs

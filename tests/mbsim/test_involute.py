"""The involute tooth contact (mbsim.contacts.involute_kernel, contact_model "involute"): the same loads as the LTCA,
exact skipping, the compiled loop equal to Python's, and the run's kinematics and torque balance on both designs."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from mbsim import builder
from mbsim import run as vp
from mbsim.builder import BuildOptions
from mbsim.contacts.involute import InvoluteContact
from mbsim.prototype import Prototype
from mbsim.static_mesh import static_mesh
from mbsim.stepping import step_functions
from reducer import kinematics as kin
from reducer import ltca
from reducer.design import load_design, shipped_designs
from tests.mbsim.conftest import short_case


@pytest.fixture(scope="module")
def design():
    return load_design()


def test_no_tooth_geoms_and_no_calibration(design):
    proto = Prototype(design, design.case("vp360"), options=BuildOptions(contact_model="involute"))
    names = [proto.model.geom(i).name for i in range(proto.model.ngeom)]
    assert not any("tooth" in n for n in names), names
    assert proto.options.contact is None  # nothing calibrated


def test_kernel_at_the_ltca_pose_gives_the_ltca_loads(design):
    """W turned by the LTCA's solution with the plates held at their nominal poses: each plate's teeth carry the
    LTCA's torque (compatibility and compliance are the same functions, through MuJoCo's body frames)."""
    case = design.case("vp360")
    proto = Prototype(design, case, options=BuildOptions(contact_model="involute"))
    m, d = proto.model, proto.data
    model = ltca.design_model(design)
    for theta_c in (0.0, 0.4 * 2 * math.pi / model.z2):
        sol = ltca.solve_position(model, theta_c, 1100.0 / 3)
        q = builder.nominal_qpos(design, theta_c)
        q["output"] = q["output"] + sol.dtheta
        builder.set_qpos(m, d, q)
        proto.forward()
        sums = proto.contact.plate_sums(m, d)
        # z1 = 63 is a multiple of N = 3: every plate is in plate 0's mesh phase and carries the same torque
        np.testing.assert_allclose(-sums[:, 3], 1100.0 / 3, rtol=1e-9)
        assert np.all(sums[:, 4] == np.count_nonzero(sol.load > 0))


@pytest.mark.slow
@pytest.mark.parametrize("torque", [550.0, 1100.0])
def test_static_run_reproduces_the_ltca(design, torque):
    """The prototype settled under load with the crank held and the bushings made 400x stiffer (the plates then
    only turn, as the LTCA holds them): per plate the LTCA's pairs in contact and its loaded TE at the torque the
    plate carries, within 2%, at two mesh phases."""
    case = design.case("vp360")
    model = ltca.design_model(design)
    for frac in (0.0, 0.37):
        theta_c = frac * 2 * math.pi / model.z2
        st = static_mesh(design, case, theta_c=theta_c, torque=torque, bearing_scale=400.0, settle_s=0.02)
        assert np.sum(st.torque) == pytest.approx(torque, rel=1e-3)
        for i in range(design.layout.n_plates):
            sol = ltca.solve_position(model, theta_c, float(st.torque[i]))
            assert st.approach[i] == pytest.approx(sol.te, rel=0.02)
            assert st.pairs[i] == sol.pairs


def _loaded_state(design):
    case = short_case(design)
    proto = Prototype(design, case, options=BuildOptions(contact_model="involute"))
    proto.begin()
    for _ in range(60):  # through the ramp with the load on
        proto.advance(50)
    return proto


def test_skipping_is_exact_and_compiled_equals_python(design):
    ref = _loaded_state(design)
    state = mujoco.MjData(ref.model)
    mujoco.mj_copyData(state, ref.model, ref.data)
    results = []
    for skip, compiled in ((True, True), (False, True), (True, False)):
        proto = _loaded_state(design) if not results else Prototype(design, short_case(design),
                                                                    options=BuildOptions(contact_model="involute"))
        mujoco.mj_copyData(proto.data, proto.model, state)
        proto.contact.kernel.reset()
        proto.contact.kernel.skip = skip
        proto.contact.use_compiled = compiled
        for _ in range(5):
            proto.advance(20)
        results.append((proto.data.qpos.copy(), proto.contact.plate_sums(proto.model, proto.data)))
    for q, sums in results[1:]:
        np.testing.assert_array_equal(q, results[0][0])
        np.testing.assert_array_equal(sums, results[0][1])


@pytest.mark.parametrize("path", shipped_designs(), ids=lambda p: p.stem)
def test_run_kinematics_and_torque_balance(path):
    design = load_design(path)
    case = short_case(design)
    ds = vp.run(design, case, case_name="short", contact_model="involute")
    s = vp.steady_summary(ds)
    omega_c = case.input_speed_rad_per_s
    expected_rpm = kin.speed_ratio(design) * omega_c * 60 / (2 * math.pi)
    assert s["mean_output_speed_rpm"] == pytest.approx(expected_rpm, rel=1e-3)
    assert s["mean_mesh_torque_Nm"] == pytest.approx(case.load_torque_N_m, rel=1e-3)
    assert np.all(np.asarray(s["active_contacts_mean"]) >= 2)  # the load spreads over several pairs


@pytest.mark.slow
@pytest.mark.parametrize("path", shipped_designs(), ids=lambda p: p.stem)
def test_mesh_dynamics_converge_when_the_timestep_halves(path):
    """Issue 10's criterion at the default timestep (docs/mbsim-convergence.md, "Involute contact"): the mesh band
    of each plate's mesh force and the output-speed ripple change by at most 5% from the involute contact's default
    dt (2e-5 s) to dt / 2, and the band lies far above its measured floor."""
    from mbsim import convergence

    design = load_design(path)
    case = builder.model_case(design)
    period = 2 * math.pi / case.input_speed_rad_per_s
    case = case.with_changes(duration_s=case.ramp_time_s + 0.1 + convergence.INVOLUTE_REVOLUTIONS * period * 1.02)
    dt = InvoluteContact.default_timestep_s
    assert dt == 2e-5  # the study of the docs
    res = [convergence.mesh_dynamics(vp.run(design, case, case_name="conv", timestep=step, contact_model="involute"),
                                     design) for step in (dt, dt / 2)]
    a, b = (np.asarray(r["mesh_band_rms_N"]) for r in res)
    assert np.max(np.abs(b / a - 1)) <= 0.05
    assert np.all(a > 100 * np.asarray(res[0]["mesh_band_floor_rms_N"]))
    ra, rb = (r["output_speed_ripple_rms_rad_per_s"] for r in res)
    assert abs(rb / ra - 1) <= 0.05


def test_contact_forces_are_the_kernels_contacts(design):
    """The render's arrows (``InvoluteKernel.contact_forces``): one per contact carrying load, their forces on W
    summing to the kernel's sums at the same state when the damping is off (1e-9), each along its contact normal
    and pushing W against the load (negative torque about W's axis: the drive flanks)."""
    proto = _loaded_state(design)
    kernel = proto.contact.kernel
    beta, kernel.beta = kernel.beta, 0.0
    try:
        proto.forward()
        sums = proto.contact.plate_sums(proto.model, proto.data)
        forces = kernel.contact_forces(proto.model, proto.data)
    finally:
        kernel.beta = beta
    assert len(forces) == int(sums[:, 4].sum())
    np.testing.assert_allclose(np.hypot(forces[:, 3], forces[:, 4]).sum(), sums[:, 0].sum(), rtol=1e-9)
    np.testing.assert_allclose(forces[:, 3:5].sum(axis=0), sums[:, 1:3].sum(axis=0), rtol=1e-9,
                               atol=1e-9 * sums[:, 0].sum())
    ob = proto.model.body("output").id
    r = forces[:, :2] - proto.data.xpos[ob, :2]
    assert np.all(r[:, 0] * forces[:, 4] - r[:, 1] * forces[:, 3] < 0)


def test_timestep_scan_reports_a_lost_mesh_as_a_row(design):
    """``python -m mbsim.convergence --scan``: a step the model cannot carry (8e-5 s, far beyond the measured
    breakdown at 6e-5 s) is a row naming the runner's message, with its omega_max dt, not an exception."""
    from mbsim import convergence
    from mbsim.run import OMEGA_DT_REFUSE

    (row,) = convergence.timestep_scan(design, [8e-5])
    assert "lost the mesh" in row["failed"]
    assert row["omega_dt"] > 2 * OMEGA_DT_REFUSE


def _with_fe_law(proto, design, case):
    """``proto``'s involute contact with the committed FE-informed pair law (compliance_model "fe") in place of the
    potential-energy compliance (not the default: docs/fe-validation.md section 4)."""
    from mbsim.contacts.involute_kernel import InvoluteKernel
    from reducer.fe_law_tables import packaged_fe_pair_law

    law = packaged_fe_pair_law(design)
    proto.contact.kernel = InvoluteKernel(proto.model, design, case, fe_law=law)
    return law


def test_fe_law_kernel_at_the_ltca_pose_gives_the_ltca_loads(design):
    """With the FE pair law the kernel (the coupled loads of each plate's closed contacts, through MuJoCo's body
    frames) carries the LTCA's torque with the law at its pose, with its pairs; the rendered contact forces are the
    same loads."""
    case = design.case("vp360")
    proto = Prototype(design, case, options=BuildOptions(contact_model="involute"))
    law = _with_fe_law(proto, design, case)
    m, d = proto.model, proto.data
    model = ltca.design_model(design)
    for theta_c in (0.0, 0.4 * 2 * math.pi / model.z2):
        sol = ltca.solve_position_fe(model, law, theta_c, 1100.0 / 3)
        q = builder.nominal_qpos(design, theta_c)
        q["output"] = q["output"] + sol.dtheta
        builder.set_qpos(m, d, q)
        proto.forward()
        sums = proto.contact.plate_sums(m, d)
        np.testing.assert_allclose(-sums[:, 3], 1100.0 / 3, rtol=1e-8)
        assert np.all(sums[:, 4] == np.count_nonzero(sol.load > 0))
        forces = proto.contact.contact_forces(m, d)
        assert len(forces) == sums[:, 4].sum()
        np.testing.assert_allclose(np.hypot(forces[:, 3], forces[:, 4]).sum(), sums[:, 0].sum(), rtol=1e-9)


def test_fe_law_compiled_steps_equal_python_steps(design):
    """The compiled loop with the FE law (the law's scratch threaded through it, no allocation) steps as the Python
    loop does, bit for bit, from a loaded state."""
    ref = _loaded_state(design)
    state = mujoco.MjData(ref.model)
    mujoco.mj_copyData(state, ref.model, ref.data)
    results = []
    for compiled in (True, False):
        case = short_case(design)
        proto = Prototype(design, case, options=BuildOptions(contact_model="involute"))
        _with_fe_law(proto, design, case)
        mujoco.mj_copyData(proto.data, proto.model, state)
        proto.contact.kernel.reset()
        proto.contact.use_compiled = compiled
        for _ in range(3):
            proto.advance(20)
        results.append((proto.data.qpos.copy(), proto.contact.plate_sums(proto.model, proto.data)))
    np.testing.assert_array_equal(results[1][0], results[0][0])
    np.testing.assert_array_equal(results[1][1], results[0][1])
    assert results[0][1][:, 4].min() >= 2  # loaded: several pairs on every plate


def test_fe_law_steps_started_from_the_last_steps_give_the_cold_solution(design):
    """The FE law's solve in a step starts from the last steps' loads (their line through the last two steps, by
    contact key): after 200 compiled steps from a loaded state, the loads of the next step's state are those of a
    solve from the uncoupled loads (:meth:`InvoluteKernel.reset`) at the same state, to 1e-9 of the plate's load
    (Newton's tolerance is 1e-12 of the loads: a start that led to another solution, or a looser convergence, fails
    here)."""
    ref = _loaded_state(design)
    case = short_case(design)
    proto = Prototype(design, case, options=BuildOptions(contact_model="involute"))
    _with_fe_law(proto, design, case)
    m, d = proto.model, proto.data
    mujoco.mj_copyData(d, m, ref.data)
    kernel = proto.contact.kernel
    kernel.reset()
    kernel.step(m, d, 200, step_functions())
    mujoco.mj_step1(m, d)
    assert np.all(kernel.scratch[5][:, 0] > 0)  # every plate's last contacts kept: the next solve starts warm
    kernel.apply(m, d)
    warm = kernel.stats.copy()
    kernel.reset()
    kernel.apply(m, d)
    cold = kernel.stats.copy()
    assert warm[:, 4].min() >= 2
    np.testing.assert_array_equal(warm[:, 4], cold[:, 4])
    np.testing.assert_allclose(warm[:, :4], cold[:, :4], rtol=0, atol=1e-9 * cold[:, 0].max())


def test_the_compliance_model_option_selects_the_fe_law(design):
    """``BuildOptions(compliance_model="fe")`` (``threering vp --compliance-model fe``) gives the involute contact the
    design's committed FE pair law, and it steps as the kernel built with that law does (the option is the same
    thing as the kernel's ``fe_law``); None and "potential_energy" give the potential-energy compliance; an unknown
    name is refused naming the allowed ones."""
    from reducer.compliance import FEPairLaw, PairCompliance
    from reducer.errors import DesignError

    case = short_case(design)
    fe = Prototype(design, case, options=BuildOptions(contact_model="involute", compliance_model="fe"))
    assert isinstance(fe.contact.kernel.fe_law, FEPairLaw)
    assert isinstance(fe.contact.kernel.compliance, FEPairLaw)
    for name in (None, "potential_energy"):
        pe = Prototype(design, case, options=BuildOptions(contact_model="involute", compliance_model=name))
        assert pe.contact.kernel.fe_law is None and isinstance(pe.contact.kernel.compliance, PairCompliance)
    ref = Prototype(design, case, options=BuildOptions(contact_model="involute"))
    _with_fe_law(ref, design, case)
    for proto in (fe, ref):
        proto.begin()
        proto.advance(200)
    np.testing.assert_array_equal(fe.data.qpos, ref.data.qpos)
    with pytest.raises(DesignError, match="compliance_model: 'beams' is not allowed"):
        BuildOptions(contact_model="involute", compliance_model="beams")

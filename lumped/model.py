"""The 12-DOF nonlinear lumped-parameter model (paper section 2.1, Eq. 1-10, corrected; see docs/lumped-model.md),
and its 13-DOF variant with a free support crank.

State and frames
    Generalised coordinates ``q`` (order fixed by :func:`dof_names`, :data:`DOF_NAMES` for three plates):
    ``x_w, y_w, theta_w`` of the output gear W, then ``x_ni, y_ni, theta_ni`` of each ring plate i. All are
    *deviations from the nominal motion* in the world frame of :mod:`reducer.frames`: the output's absolute
    angle is ``speed_ratio * theta_c + theta_w``; plate i's absolute centre is
    ``a_w (cos phi_i, sin phi_i) + (x_ni, y_ni)`` and its absolute rotation is ``theta_ni`` (a plate
    translates without turning). With ``support_crank="free"`` a 13th coordinate ``phi_s`` follows: the support
    crankshaft's rotation deviation (absolute angle ``theta_c + phi_s``). ``n_dof = 3 + 3 N`` (+1 when free),
    :func:`dof_count`. The first-order state is ``y = (q, qdot)``, shape ``(2 n_dof,)``.

Prescribed motion
    The input crank is rigid and prescribed: ``theta_c(t) = omega_c * step_ramp_integral(t, T_r)``,
    ``omega(t) = omega_c * step_ramp(t, T_r)``; the load torque ``T(t) = T_load * step_ramp(t, T_r)`` acts on the
    output as ``+T`` (counter-clockwise, against its clockwise motion), see :mod:`reducer.kinematics`.
    ``support_crank="prescribed"`` (default, the paper's 12 DOF): the support crank is prescribed too (its pins
    held on their nominal circle). ``"free"``: the support crank (inertia ``crankshaft.inertia``) turns only as
    the plates' support bearings drive it (Table 3 of the paper: a revolute pair to ground).

Forces (each sign from :mod:`reducer.frames`)
    Mesh of plate i, along the line of action at the working pressure angle alpha_w:
    ``delta_i = n_i . (u_i - u_w) + r_b1 theta_w - r_b2 theta_ni`` (compression positive; ``n_i`` rotates with
    the crank), ``F_i = k_i(t) f_bh(delta_i - e_i) + c_m (d delta_i/dt - d e_i/dt)`` (Eq. 6-9). On the output
    ``+F_i n_i`` and torque ``-r_b1 F_i``; on the plate ``-F_i n_i`` and torque ``+r_b2 F_i``.
    Plate bearings: holes at ``+-l_b`` along x on the rigid crank pins; each hole's deviation is
    ``(x_ni, y_ni +- l_b theta_ni)``; spring (with the radial clearance dead zone on the magnitude) and damper
    both act on that deviation relative to its pin; torque ``+-l_b F_y``. With the free support crank the
    support pin of plate i is displaced by ``a_w phi_s (-sin phi_i, cos phi_i)`` (rate: the exact time
    derivative, ``a_w (phi_s' (-sin, cos) - omega phi_s (cos, sin))``) and the support bearings' reactions put
    the torque ``a_w sum_i (B_x sin phi_i - B_y cos phi_i)`` on the support crank (``B``: force on the plate).
    Output shaft: ``output_bearing.count`` bearings in parallel on ``(x_w, y_w)``.
    Inertia of the nominal motion: the plates' circular translation (``-m a_nom``) and the output's ramped
    nominal acceleration (``-I_w ratio theta_c''``) appear as forces in the deviation equations; so does the free
    support crank's (``-I_s theta_c''``). A prescribed acceleration a_b(t) of the housing (the frame of the
    coordinates; a shaker test, docs/shaker.md) is the inertial force ``-m a_b`` on W and every plate, as gravity
    (:func:`base_acceleration`; the support crank is balanced, so it takes none).

One definition
    :func:`evaluate` and :func:`rhs` are plain Python over numpy arrays and ``math`` scalars, decorated with
    ``numba.extending.register_jitable``: called from Python they run as the numpy reference; called from
    ``numba.njit`` code (:mod:`lumped.solve`) the *same source* is compiled. No second copy exists.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba.core import types as nb_types
from numba.extending import overload, register_jitable

from reducer import kinematics as kin
from reducer import ltca
from reducer.compliance import FEPairLaw, check_compliance_model
from reducer.design import MESH_DAMPING_MODELS
from reducer.errors import DesignError
from reducer.fe_law_tables import pair_law_of
from reducer.gears import InternalPair
from reducer.ltca import (
    PAIR_MAX_CONTACTS,
    PAIR_REUSE_TRAVEL,
    PAIR_SLACK_SAFETY,
    PAIR_TABLE_COLUMNS,
    PAIR_WINDOW_TEETH,
    kept_fe_views,
    kept_mesh_forces,
    kept_mesh_forces_fe_into,
    mesh_travel,
    table_mesh_forces,
    table_mesh_forces_fe_into,
)
from reducer.mesh import damping_per_stiffness, mesh_damping  # shared with mbsim; re-exported

STIFFNESS_CONSTANT = 0
"""``ModelParams.stiff_model`` codes: ``k_p`` throughout."""
STIFFNESS_HARMONIC = 1
"""Eq. 9 (corrected): ``k_p (1 + sum_j A_j sin(j psi + phi_m))``."""
STIFFNESS_ISHIKAWA = 2
"""The Ishikawa table over one mesh cycle (``k_table``, ``n_table``)."""
STIFFNESS_LTCA_LINEAR = 3
"""The LTCA linearised about the case's load: the tables of model 2 and the loaded-TE excitation ``te_table``."""
STIFFNESS_LTCA = 4
"""The LTCA's tooth pairs at the state (:func:`reducer.ltca.mesh_forces`, ``pair_geometry``, ``pair_compliance``)."""
STIFFNESS_MODELS = {"constant": STIFFNESS_CONSTANT, "harmonic": STIFFNESS_HARMONIC, "ishikawa": STIFFNESS_ISHIKAWA,
                    "ltca_linear": STIFFNESS_LTCA_LINEAR, "ltca": STIFFNESS_LTCA}
"""``stiffness_model`` name -> ``ModelParams.stiff_model`` code (an int: the compiled code branches on it)."""
DAMPING_MODELS = MESH_DAMPING_MODELS
SUPPORT_CRANK_MODES = {"prescribed": 0, "free": 1}
"""``support_crank`` option: the paper's 12 DOF with both cranks prescribed (default), or the free support crank."""
SUPPORT_DOF = "phi_s"
PAIR_STATE_COLUMNS = 16
"""Columns of ``ModelParams.pair_state`` (the tooth-pair mesh's skipping and kept contacts, per plate)."""
_BODY_DOFS = ("x", "y", "theta")


def _support_flag(support_crank: str) -> int:
    if support_crank not in SUPPORT_CRANK_MODES:
        raise DesignError(f"support_crank {support_crank!r} is not allowed; one of {tuple(SUPPORT_CRANK_MODES)}")
    return SUPPORT_CRANK_MODES[support_crank]


def dof_names(n_plates: int, *, support_crank: str = "prescribed") -> tuple[str, ...]:
    """State order of q: ``("x_w", "y_w", "theta_w", "x_n1", "y_n1", "theta_n1", ...)``; length 3 + 3 N,
    followed by ``"phi_s"`` (the support crank's rotation deviation) when ``support_crank="free"``."""
    names = [f"{d}_w" for d in _BODY_DOFS]
    for i in range(n_plates):
        names += [f"{d}_n{i + 1}" for d in _BODY_DOFS]
    if _support_flag(support_crank):
        names.append(SUPPORT_DOF)
    return tuple(names)


DOF_NAMES = dof_names(3)
"""The paper's Eq. 1 order for three plates (use :func:`dof_names` for another plate count)."""
DOF_NAMES_FREE_SUPPORT = dof_names(3, support_crank="free")
"""The 13 coordinates of the free-support-crank variant for three plates: DOF_NAMES and ``"phi_s"``."""


def support_crank_name(p) -> str:
    """``"prescribed"`` or ``"free"`` for a :class:`ModelParams`."""
    return {v: k for k, v in SUPPORT_CRANK_MODES.items()}[p.support_free]


def bearing_names(n_plates: int) -> tuple[str, ...]:
    """Bearing labels of the result schema: ``("output", "n1_input", "n1_support", ...)``."""
    names = ["output"]
    for i in range(n_plates):
        names += [f"n{i + 1}_input", f"n{i + 1}_support"]
    return tuple(names)


class ModelParams(NamedTuple):
    """All numbers of the model in SI units (a numba-compatible named tuple). Built by :func:`build_params`."""

    n_plates: int
    m_w: float  # output gear mass, kg
    i_w: float  # output gear inertia, kg m^2
    m_p: float  # plate mass, kg
    i_p: float  # plate inertia about its centre, kg m^2
    rb1: float  # base radius of the output gear, m
    rb2: float  # base radius of the plate's internal gear, m
    alpha_w: float  # working pressure angle, rad
    a_w: float  # crank eccentricity = working centre distance, m
    lb: float  # plate centre to each bearing hole, m
    ratio: float  # omega_w / omega_c
    z1: float
    z2: float
    k_out: float  # output bearings in parallel (count x per-bearing), per direction, N/m
    c_out: float  # N s/m
    clr_out: float  # radial clearance of the output bearing, m
    k_pb: float  # one plate bearing, per direction, N/m
    c_pb: float
    clr_pb: float
    k_mesh: float  # mean mesh stiffness k_p, N/m
    c_mesh: float  # mesh damping, N s/m
    b_h: float  # half backlash (Eq. 8), m
    stiff_model: int  # one of STIFFNESS_MODELS' codes: STIFFNESS_CONSTANT ... STIFFNESS_LTCA
    harmonics: np.ndarray  # (n_h,) A_j / k_p of Eq. 9
    phi_m: float  # phase of Eq. 9, rad
    k_table: np.ndarray  # (n_tab,) k / k_p over one mesh cycle (model 2), uniform in mesh phase [0, 2 pi)
    n_table: np.ndarray  # (n_tab,) number of tooth pairs in contact over one mesh cycle (models 2, 3)
    te_table: np.ndarray  # (n_tab,) loaded-TE excitation e(psi) of the LTCA linearisation, m (model 3)
    pair_geometry: object  # reducer.tooth_contact.PairGeometry (model 4; None for the other models)
    pair_compliance: object  # reducer.compliance.PairCompliance or FEPairLaw (model 4; None for the other models)
    fe_scratch: object  # reducer.ltca.kept_fe_scratch's arrays (model 4 with the FE pair law; None otherwise)
    plate_turn: np.ndarray  # (N,) gamma_i: each plate's teeth turned from its bearing holes, rad (model 4)
    pair_reach: float  # bound on a contact point's distance from W's centre, m (model 4's skipping)
    pair_slack: np.ndarray  # (N, 2, z1) scratch of the exact skipping (reducer.tooth_contact.mesh_contacts)
    pair_state: np.ndarray  # (N, PAIR_STATE_COLUMNS) per plate: the last full call's poses (6), the travel sum acc,
    # started (0/1), the kept table's poses (6), its contacts, kept (0/1); acc < 0 turns the skipping off (model 4).
    # Evaluate updates these in place: the skipping is exact (a tooth is skipped only while its gap exceeds the
    # travel since it was computed), so the forces do not depend on it; the kept table is reused only within
    # reducer.ltca.PAIR_REUSE_TRAVEL of its poses (reducer.ltca.table_mesh_forces)
    pair_table: np.ndarray  # (N, PAIR_MAX_CONTACTS, PAIR_TABLE_COLUMNS) per plate the kept contacts (model 4)
    mesh_beta: float  # mesh damping per unit pair stiffness, s (model 4: reducer.mesh.damping_per_stiffness)
    te_amp: float  # e_r of Eq. 7, m
    te_phase: np.ndarray  # (N,) phi_i of Eq. 7, rad
    omega_c: float  # input crank speed after the ramp, rad/s
    ramp_time: float  # s
    t_load: float  # load torque after the ramp, N m
    gravity: float  # along -y, m/s^2
    support_free: int  # 0: support crank prescribed (12 DOF); 1: free (13 DOF, phi_s last)
    i_s: float  # support crankshaft inertia about its axis, kg m^2 (used when support_free = 1)
    base_t0: float  # time of the first sample of base_accel, s
    base_rate: float  # samples of base_accel per second; 0: no base excitation
    base_accel: np.ndarray  # (n_b, 2) the housing's prescribed acceleration a_b (x, y), m/s^2 (base_acceleration)


def build_params(
    design,
    case,
    *,
    stiffness_model: str | None = None,
    damping_model: str | None = None,
    ishikawa_scaling: str = "mean",
    support_crank: str = "prescribed",
    compliance_model: str | None = None,
    **overrides: object,
) -> ModelParams:
    """Model parameters of ``design`` under operating ``case``.

    ``support_crank``: one of :data:`SUPPORT_CRANK_MODES` ("prescribed": the paper's 12 DOF, default; "free":
    13 DOF with the support crank's rotation). ``stiffness_model`` / ``damping_model`` override the design's
    mesh models. ``ishikawa_scaling``:
    "mean" scales the Ishikawa shape so that its mean is the design's ``mean_stiffness`` (Table 2's k_m);
    "none" uses the Ishikawa values as computed. ``"ltca"``: the tooth pairs of the loaded tooth contact analysis
    evaluated at the state (:func:`reducer.ltca.mesh_forces`, the involute contact's law): W and each plate at
    their nominal poses plus the deviations ``q``, every contact of a window of teeth with its exact gap (both
    flanks and the tip edges: the backlash is the geometry's, ``mesh.backlash`` is not used) and the pair
    compliance, damped per pair with the one ``beta`` of :func:`reducer.mesh.damping_per_stiffness`; the force on
    each body is the sum of the contacts' forces along their own normals. ``"ltca_linear"``: the LTCA
    linearised about the case's load per plate along the line of action, ``F = k_t(psi) (delta - e(psi))`` with
    ``e = TE(psi) - F_op / k_t(psi)`` (its tangent stiffness and loaded TE at the operating load,
    :func:`ltca_tables`; constant damping ``c_m``; it needs a load > 0). ``compliance_model``: the tooth-pair
    compliance of both LTCA models (:data:`reducer.compliance.COMPLIANCE_MODELS`; default
    :data:`reducer.compliance.DEFAULT_COMPLIANCE_MODEL`): ``"fe"`` takes the design's committed FE pair law
    (:func:`reducer.fe_law_tables.pair_law_of`; a design without one is refused) and the mesh solves each plate's
    closed contacts together with their coupling (:func:`reducer.ltca.kept_mesh_forces_fe_into`); the other
    models do not use it. ``overrides`` replace any
    :class:`ModelParams` field (tests use them, e.g.
    ``omega_c=0`` or ``c_pb=0``).
    """
    from lumped import stiffness as stiff  # local: stiffness imports this module's names

    pair = InternalPair.from_design(design)
    mesh = design.mesh
    model = stiffness_model or mesh.stiffness_model
    if model not in STIFFNESS_MODELS:
        raise DesignError(f"mesh stiffness model {model!r} is not allowed; one of {tuple(STIFFNESS_MODELS)}")
    compliance_model = check_compliance_model(compliance_model)
    # the FE law only where the tooth pairs are evaluated (its tables read, and checked to exist, only there)
    fe_law = pair_law_of(design, compliance_model) if model in ("ltca", "ltca_linear") else None
    n = design.layout.n_plates
    k_table = np.ones(1)
    n_table = np.ones(1)
    k_mean = mesh.mean_stiffness_N_per_m
    if model == "ishikawa":
        cyc = stiff.ishikawa_mesh_cycle(design)
        if ishikawa_scaling == "mean":
            k_table = cyc.stiffness / cyc.stiffness.mean()
        elif ishikawa_scaling == "none":
            k_table = cyc.stiffness / k_mean
        else:
            raise DesignError(f"ishikawa_scaling {ishikawa_scaling!r} is not allowed; one of ('mean', 'none')")
        n_table = cyc.pairs.astype(float)
    te_table = np.zeros(1)
    beta = 0.0
    if model == "ltca_linear":
        k_mean, k_table, te_table, n_table = ltca_tables(design, case, fe_law=fe_law)
        c_mesh = mesh_damping(design, model=damping_model, mesh_stiffness=k_mean)
    elif model == "ltca":
        # the mean LTCA tangent stiffness at the load (at least 1 N m per plate: the tooth pairs need no load):
        # the modal analysis's and the damping matrix's mesh stiffness
        torque = max(case.load_torque_N_m / n, 1.0)
        k_mean = float(_mesh_cycle(design, [torque], LTCA_POSITIONS, fe_law).k_tangent.mean())
        beta = damping_per_stiffness(design, case, model=damping_model, fe_law=fe_law)
        c_mesh = beta * k_mean  # the damping at that stiffness (modal analysis, damping matrix)
    else:
        c_mesh = mesh_damping(design, model=damping_model)
    # the tooth pairs, only for model 4: their 12 arrays would otherwise ride along in every compiled call of the
    # other models, each paying a reference-count increment and decrement per call (docs/benchmarks.md)
    pair_model = ltca.design_model(design) if model == "ltca" else None
    values = dict(
        n_plates=n,
        m_w=design.output_gear.mass_kg,
        i_w=design.output_gear.inertia_kg_m2,
        m_p=design.plate_gear.mass_kg,
        i_p=design.plate_gear.inertia_kg_m2,
        rb1=pair.base_radius1,
        rb2=pair.base_radius2,
        alpha_w=pair.working_pressure_angle,
        a_w=pair.centre_distance,
        lb=design.layout.bearing_offset_m,
        ratio=kin.speed_ratio(design),
        z1=float(design.output_gear.teeth),
        z2=float(design.plate_gear.teeth),
        k_out=design.output_bearing.count * design.output_bearing.stiffness_N_per_m,
        c_out=design.output_bearing.count * design.output_bearing.damping_N_s_per_m,
        clr_out=design.output_bearing.radial_clearance_m,
        k_pb=design.planetary_bearing.stiffness_N_per_m,
        c_pb=design.planetary_bearing.damping_N_s_per_m,
        clr_pb=design.planetary_bearing.radial_clearance_m,
        k_mesh=k_mean,
        c_mesh=c_mesh,
        b_h=mesh.backlash_m / 2.0,
        stiff_model=STIFFNESS_MODELS[model],
        harmonics=np.asarray(mesh.stiffness_harmonics if model == "harmonic" else (), dtype=float).reshape(-1),
        phi_m=mesh.stiffness_phase_rad,
        k_table=np.ascontiguousarray(k_table, dtype=float),
        n_table=np.ascontiguousarray(n_table, dtype=float),
        te_table=np.ascontiguousarray(te_table, dtype=float),
        pair_geometry=None if pair_model is None else pair_model.geometry,
        pair_compliance=None if pair_model is None else (pair_model.compliance if fe_law is None else fe_law),
        fe_scratch=None if pair_model is None or fe_law is None else ltca.kept_fe_scratch(n, ltca.FE_MAX_CLOSED),
        plate_turn=np.array([kin.plate_tooth_turn(design, i) for i in range(n)]),
        pair_reach=pair.gear2.root_diameter / 2 + pair.centre_distance + 2e-3,
        pair_slack=np.zeros((n, 2, design.output_gear.teeth)),
        pair_state=np.zeros((n, PAIR_STATE_COLUMNS)),
        pair_table=np.zeros((n, PAIR_MAX_CONTACTS if model == "ltca" else 1, PAIR_TABLE_COLUMNS)),
        mesh_beta=beta,
        te_amp=mesh.transmission_error_m,
        te_phase=np.asarray(mesh.transmission_error_phases_rad, dtype=float),
        omega_c=case.input_speed_rad_per_s,
        ramp_time=case.ramp_time_s,
        t_load=case.load_torque_N_m,
        gravity=case.gravity_m_per_s2,
        support_free=_support_flag(support_crank),
        i_s=design.crankshaft.inertia_kg_m2,
        base_t0=0.0,
        base_rate=0.0,
        base_accel=np.zeros((2, 2)),
    )
    return with_overrides(ModelParams(**values), **overrides)


_ARRAY_FIELDS = ("harmonics", "k_table", "n_table", "te_table", "te_phase", "plate_turn")
_OBJECT_FIELDS = ("pair_geometry", "pair_compliance", "fe_scratch")  # numba tuples (or None), kept as they are
# float arrays of that many dimensions (model 4's skipping and kept contacts)
_SCRATCH_FIELDS = {"pair_slack": 3, "pair_state": 2, "pair_table": 3}

LTCA_POSITIONS = 128
"""Mesh positions per cycle of the LTCA tables of ``stiffness_model = "ltca"`` (converged: docs/ltca.md)."""


def _plate_torque(design, case, model: str) -> float:
    torque = case.load_torque_N_m / design.layout.n_plates
    if not torque > 0:
        raise DesignError(f"{case.where}.load_torque: {case.load_torque_N_m!r} N m is not allowed with the "
                          f"{model!r} mesh stiffness model; it linearises the LTCA about the load, which must be > 0")
    return torque


def _mesh_cycle(design, torques, n_positions: int, fe_law):
    if fe_law is None:
        return ltca.mesh_cycle(ltca.design_model(design), torques, n_positions=n_positions)
    return ltca.mesh_cycle(ltca.design_model(design), torques, n_positions=n_positions, compliance_model="fe",
                           fe_law=fe_law)


def ltca_tables(design, case, *, n_positions: int = LTCA_POSITIONS, fe_law=None):
    """(k_mean N/m, k_table (n,) k_t / k_mean, te_table (n,) m, n_table (n,) pairs) over one mesh cycle, uniform in
    the mesh phase, from the LTCA at the case's load per plate (``stiffness_model = "ltca_linear"``; the statics
    of :mod:`comparison.statics` takes its mean stiffness and offset for either LTCA model); ``fe_law`` (a
    :class:`reducer.compliance.FEPairLaw`): the LTCA with the FE pair law, else the potential-energy one."""
    torque = _plate_torque(design, case, "ltca_linear")
    cyc = _mesh_cycle(design, [torque], n_positions, fe_law)
    k_t = cyc.k_tangent[:, 0]
    f_op = torque / cyc.rb1
    te = cyc.te[:, 0] - f_op / k_t
    return float(k_t.mean()), k_t / k_t.mean(), te, cyc.pairs[:, 0].astype(float)
_INT_FIELDS = ("n_plates", "stiff_model", "support_free")
_BASE_FIELD = "base_accel"  # (n_b, 2) float samples of the base excitation


def with_overrides(p: ModelParams, **overrides: object) -> ModelParams:
    """``p`` with fields replaced, every field cast to its numba type (floats, ints, 1-D float arrays).

    Casting keeps one compiled signature per array-length combination (an int where a float belongs would
    trigger another numba compilation).
    """
    unknown = sorted(set(overrides) - set(ModelParams._fields))
    if unknown:
        raise DesignError(f"model parameter override(s) {unknown} not known; allowed: {ModelParams._fields}")
    values = p._asdict()
    values.update(overrides)
    for key in _ARRAY_FIELDS:
        values[key] = np.ascontiguousarray(values[key], dtype=float).reshape(-1)
    for key, ndim in _SCRATCH_FIELDS.items():
        values[key] = np.array(values[key], dtype=float, order="C")  # a copy: each params owns its scratch
        if values[key].ndim != ndim:
            raise DesignError(f"{key}: {values[key].ndim}-D array is not allowed; must be {ndim}-D")
    if values["fe_scratch"] is not None:
        values["fe_scratch"] = tuple(np.array(a, order="C") for a in values["fe_scratch"])  # a copy, as above
    if (values["fe_scratch"] is None) != (values["pair_compliance"] is None
                                          or not isinstance(values["pair_compliance"], FEPairLaw)):
        raise DesignError("fe_scratch: must be given (reducer.ltca.kept_fe_scratch) exactly when pair_compliance is "
                          "a reducer.compliance.FEPairLaw")
    if values["harmonics"].size == 0:
        values["harmonics"] = np.zeros(1)
    values[_BASE_FIELD] = np.ascontiguousarray(values[_BASE_FIELD], dtype=float).reshape(-1, 2)
    if values[_BASE_FIELD].shape[0] < 2:
        raise DesignError(f"base_accel: {values[_BASE_FIELD].shape[0]} sample(s) are not allowed; need two or more")
    for key in ModelParams._fields:
        if key not in _ARRAY_FIELDS and key not in _OBJECT_FIELDS and key not in _SCRATCH_FIELDS \
                and key not in _INT_FIELDS and key != _BASE_FIELD:
            values[key] = float(values[key])
    for key in _INT_FIELDS:
        values[key] = int(values[key])
    if values["support_free"] not in SUPPORT_CRANK_MODES.values():
        raise DesignError(f"support_free: {values['support_free']} is not allowed; one of (0, 1)")
    if values["stiff_model"] == STIFFNESS_LTCA and (values["pair_geometry"] is None
                                                           or values["pair_compliance"] is None):
        raise DesignError(f"stiff_model {STIFFNESS_LTCA} (ltca) needs pair_geometry and pair_compliance (None: these "
                          "params were built for another mesh model); build them with stiffness_model='ltca'")
    if values["te_phase"].size != values["n_plates"]:
        raise DesignError(f"te_phase: {values['te_phase'].size} values; must give one per plate "
                          f"(n_plates = {values['n_plates']})")
    return ModelParams(**values)


# ---------------------------------------------------------------------------------------------------------------
# The one definition of the equations of motion (numpy reference in Python, compiled by numba in lumped.solve)
# ---------------------------------------------------------------------------------------------------------------


# _nrt=False: compiled without numba's reference counting (no allocation, no array returned; the caller owns
# every array for the call): a call that takes the params then costs no increment and decrement per array
@register_jitable(_nrt=False)
def dof_count(p):
    """Number of generalised coordinates: 3 + 3 N, plus 1 for the free support crank."""
    return 3 + 3 * p.n_plates + p.support_free


@register_jitable(_nrt=False)
def ramp3(t, ramp_time):
    """(s, ds/dt, integral of s) of the cubic STEP ramp at time t; equals reducer.kinematics.step_ramp & co."""
    if ramp_time <= 0.0:
        return 1.0, 0.0, t
    if t <= 0.0:
        return 0.0, 0.0, 0.0
    if t >= ramp_time:
        return 1.0, 0.0, t - 0.5 * ramp_time
    u = t / ramp_time
    return u * u * (3.0 - 2.0 * u), 6.0 * u * (1.0 - u) / ramp_time, ramp_time * (u**3 - 0.5 * u**4)


@register_jitable(_nrt=False)
def mesh_stiffness_factor(p, psi):
    """k_i / k_p at mesh phase psi (rad): 1, Eq. 9 corrected (sum_j A_j sin(j psi + phi_m)) or the table."""
    if p.stiff_model == STIFFNESS_HARMONIC:
        f = 1.0
        for j in range(p.harmonics.size):
            f += p.harmonics[j] * math.sin((j + 1) * psi + p.phi_m)
        return f
    if p.stiff_model == STIFFNESS_ISHIKAWA or p.stiff_model == STIFFNESS_LTCA_LINEAR:
        return periodic_table(p.k_table, psi)[0]
    return 1.0


@register_jitable(_nrt=False)
def periodic_table(table, psi):
    """(value, d value / d psi) of a table uniform over one period [0, 2 pi) of psi, linear in between."""
    n_tab = table.size
    s = (psi / (2.0 * math.pi)) % 1.0 * n_tab
    j0 = int(math.floor(s))
    w = s - j0
    j0 = j0 % n_tab
    j1 = (j0 + 1) % n_tab
    return (1.0 - w) * table[j0] + w * table[j1], (table[j1] - table[j0]) * n_tab / (2.0 * math.pi)


@register_jitable(_nrt=False)
def mesh_pairs(p, psi):
    """Number of tooth pairs in contact at mesh phase psi (the Ishikawa or LTCA table; 1 for the other models)."""
    if p.stiff_model == STIFFNESS_ISHIKAWA or p.stiff_model == STIFFNESS_LTCA_LINEAR:
        n_tab = p.n_table.size
        j0 = int(math.floor((psi / (2.0 * math.pi)) % 1.0 * n_tab)) % n_tab
        return p.n_table[j0]
    return 1.0


@register_jitable(_nrt=False)
def _dead_zone(x, half_gap):
    """Eq. 8: (f(x), in_contact). A zero gap is linear and always in contact."""
    if half_gap <= 0.0:
        return x, 1.0
    if x > half_gap:
        return x - half_gap, 1.0
    if x < -half_gap:
        return x + half_gap, 1.0
    return 0.0, 0.0


@register_jitable(_nrt=False)
def _radial_dead_zone(ux, uy, clearance):
    """Radial clearance (Eq. 8 on the magnitude of the 2-D deflection): (fx, fy, in_contact)."""
    if clearance <= 0.0:
        return ux, uy, 1.0
    r = math.sqrt(ux * ux + uy * uy)
    if r <= clearance:
        return 0.0, 0.0, 0.0
    s = (r - clearance) / r
    return s * ux, s * uy, 1.0


def pair_mesh_forces(g, pc, x1, y1, th1, v1x, v1y, w1, x2, y2, th2, v2x, v2y, w2, window, beta, table, out, slack,
                     acc, fs, i):
    """Plate ``i``'s tooth forces when the params carry the tooth pairs (``g`` not None), else nothing: with the
    potential-energy compliance (``pc`` a :class:`reducer.compliance.PairCompliance`)
    :func:`reducer.ltca.kept_mesh_forces`, with the FE pair law (``pc`` a :class:`reducer.compliance.FEPairLaw`)
    :func:`reducer.ltca.kept_mesh_forces_fe_into` with the scratch ``fs`` (``ModelParams.fe_scratch``). Returns the
    contacts kept in ``table``.

    Compiled, the choice is made by type (the stub's :func:`overload`): params built for another mesh model
    (``pair_geometry`` None) compile a call that does nothing, and their compiled code carries none of the
    tooth-pair arrays; the potential-energy params none of the FE law's (``fs`` None)."""
    if g is None:
        return 0
    if isinstance(pc, FEPairLaw):
        return _fe_pair_mesh_forces(g, pc, x1, y1, th1, v1x, v1y, w1, x2, y2, th2, v2x, v2y, w2, window, beta, table,
                                    out, slack, acc, fs, i)
    return kept_mesh_forces(g, pc, x1, y1, th1, v1x, v1y, w1, x2, y2, th2, v2x, v2y, w2, window, beta, table, out,
                            slack, acc)


def _no_pair_mesh_forces(g, pc, x1, y1, th1, v1x, v1y, w1, x2, y2, th2, v2x, v2y, w2, window, beta, table, out,
                         slack, acc, fs, i):
    return 0


def _pe_pair_mesh_forces(g, pc, x1, y1, th1, v1x, v1y, w1, x2, y2, th2, v2x, v2y, w2, window, beta, table, out,
                         slack, acc, fs, i):
    return kept_mesh_forces(g, pc, x1, y1, th1, v1x, v1y, w1, x2, y2, th2, v2x, v2y, w2, window, beta, table, out,
                            slack, acc)


def _fe_pair_mesh_forces(g, pc, x1, y1, th1, v1x, v1y, w1, x2, y2, th2, v2x, v2y, w2, window, beta, table, out,
                         slack, acc, fs, i):
    return _fe_pair_mesh_forces_into(g, pc, x1, y1, th1, v1x, v1y, w1, x2, y2, th2, v2x, v2y, w2, window, beta, table,
                                     out, slack, acc, fs, i)


# _nrt=False: the scratch's views made and passed without reference counting (the dispatcher above keeps it for the
# potential-energy path, whose kept_mesh_forces allocates)
@register_jitable(_nrt=False)
def _fe_pair_mesh_forces_into(g, pc, x1, y1, th1, v1x, v1y, w1, x2, y2, th2, v2x, v2y, w2, window, beta, table, out,
                              slack, acc, fs, i):
    win, vec, ints, ok, K, J, keep, keep_K, keep_LU = kept_fe_views(fs, i)
    return kept_mesh_forces_fe_into(g, pc, x1, y1, th1, v1x, v1y, w1, x2, y2, th2, v2x, v2y, w2, window, beta, table,
                                    out, slack, acc, win, vec, ints, ok, K, J, keep, keep_K, keep_LU)


def _is_fe_law(pc) -> bool:
    return getattr(pc, "instance_class", None) is FEPairLaw


@overload(pair_mesh_forces)
def _pair_mesh_forces_compiled(g, pc, x1, y1, th1, v1x, v1y, w1, x2, y2, th2, v2x, v2y, w2, window, beta, table, out,
                               slack, acc, fs, i):
    if isinstance(g, nb_types.NoneType):
        return _no_pair_mesh_forces
    return _fe_pair_mesh_forces if _is_fe_law(pc) else _pe_pair_mesh_forces


def pair_table_forces(pc, fs, i, table, nc, ref, x1, y1, th1, v1x, v1y, w1, x2, y2, th2, v2x, v2y, w2, beta, out):
    """Plate ``i``'s kept contacts evaluated again near the poses ``ref`` they were found at:
    :func:`reducer.ltca.table_mesh_forces` (potential-energy compliance) or
    :func:`reducer.ltca.table_mesh_forces_fe_into` (the FE pair law, ``fs`` its scratch); chosen by type as
    :func:`pair_mesh_forces`."""
    if isinstance(pc, FEPairLaw):
        return _fe_table_forces(pc, fs, i, table, nc, ref, x1, y1, th1, v1x, v1y, w1, x2, y2, th2, v2x, v2y, w2,
                                beta, out)
    return table_mesh_forces(table, nc, ref, x1, y1, th1, v1x, v1y, w1, x2, y2, th2, v2x, v2y, w2, beta, out)


def _pe_table_forces(pc, fs, i, table, nc, ref, x1, y1, th1, v1x, v1y, w1, x2, y2, th2, v2x, v2y, w2, beta, out):
    return table_mesh_forces(table, nc, ref, x1, y1, th1, v1x, v1y, w1, x2, y2, th2, v2x, v2y, w2, beta, out)


def _fe_table_forces(pc, fs, i, table, nc, ref, x1, y1, th1, v1x, v1y, w1, x2, y2, th2, v2x, v2y, w2, beta, out):
    win, vec, ints, ok, K, J, keep, keep_K, keep_LU = kept_fe_views(fs, i)
    return table_mesh_forces_fe_into(pc, table, nc, ref, x1, y1, th1, v1x, v1y, w1, x2, y2, th2, v2x, v2y, w2, beta,
                                     out, vec, keep, keep_K, keep_LU)


def _no_table_forces(pc, fs, i, table, nc, ref, x1, y1, th1, v1x, v1y, w1, x2, y2, th2, v2x, v2y, w2, beta, out):
    return None


@overload(pair_table_forces, jit_options={"_nrt": False})
def _pair_table_forces_compiled(pc, fs, i, table, nc, ref, x1, y1, th1, v1x, v1y, w1, x2, y2, th2, v2x, v2y, w2,
                                beta, out):
    if isinstance(pc, nb_types.NoneType):  # params of another mesh model: no call at all
        return _no_table_forces
    return _fe_table_forces if _is_fe_law(pc) else _pe_table_forces


@register_jitable
def evaluate(t, q, v, p):
    """Generalised forces and the force elements at time t.

    ``q``, ``v``: (n_dof,) deviations and their rates. Returns ``(gen, mesh_f, mesh_d, bearing, contacts, mesh_w)``:
    ``gen`` (n_dof,) generalised forces (bearings, meshes, load; not the nominal-motion inertia),
    ``mesh_f`` (N,) mesh normal force F_i (N; the sum of the contact normal forces for the tooth-pair mesh),
    ``mesh_d`` (N,) deflection delta_i - e_i (m), ``bearing`` (1 + 2N, 2) force of each bearing on its body
    (world frame, order of :func:`bearing_names`), ``contacts`` (N,) tooth pairs in contact (0 when the backlash
    is open; contacts carrying load for the tooth-pair mesh), ``mesh_w`` (N, 3) each mesh's force on W (x, y; N)
    and torque on W about its axis (N m). With the free support crank ``gen[-1]`` is the torque of the support
    bearings on the support crank.

    The sections: the output bearings and the load (:func:`_output_forces`), then per plate its mesh
    (:func:`_mesh_deflection`, then :func:`_tooth_pair_mesh` or :func:`_line_of_action_mesh`) and its two bearings
    (:func:`_plate_bearings`). Each adds its forces to ``gen`` and writes its own force elements.
    """
    n = p.n_plates
    out = (np.empty(dof_count(p)), np.empty(n), np.empty(n), np.empty((1 + 2 * n, 2)), np.empty(n),
           np.empty((n, 3)), np.empty(6))
    evaluate_into(t, q, v, p, out)
    return out[0], out[1], out[2], out[3], out[4], out[5]


@register_jitable
def evaluate_into(t, q, v, p, out):
    """:func:`evaluate` into the caller's arrays ``out`` = ``(gen, mesh_f, mesh_d, bearing, contacts, mesh_w,
    law)``, the shapes of :func:`evaluate`'s outputs and ``law`` (6,), the tooth-pair mesh's scratch (the integrator
    allocates them once, so that a right-hand side allocates nothing); every element is written (``gen`` zeroed
    first)."""
    gen, mesh_f, mesh_d, bearing, contacts, mesh_w, law = out
    n = p.n_plates
    n_dof = dof_count(p)
    s, ds, si = ramp3(t, p.ramp_time)
    th_c = p.omega_c * si
    w_c = p.omega_c * s
    for k in range(n_dof):
        gen[k] = 0.0
    for k in range(6):
        law[k] = 0.0
    _output_forces(q, v, p, s, gen, bearing)
    for i in range(n):
        phase = 2.0 * math.pi * i / n
        nx, ny, delta, ddelta, e, de, psi = _mesh_deflection(i, q, v, p, th_c, w_c, phase)
        if p.stiff_model == STIFFNESS_LTCA:
            _tooth_pair_mesh(i, q, v, p, th_c, w_c, phase, e, de, law, gen, mesh_f, contacts, mesh_w)
        else:
            _line_of_action_mesh(i, p, nx, ny, delta, ddelta, e, de, psi, gen, mesh_f, contacts, mesh_w)
        mesh_d[i] = delta - e
        _plate_bearings(i, q, v, p, th_c, w_c, phase, gen, bearing)


@register_jitable(_nrt=False)
def _output_forces(q, v, p, s, gen, bearing):
    """The output shaft's bearings on ``(x_w, y_w)`` (``bearing[0]``) and the ramped load torque ``+T s`` on W."""
    fx, fy, on = _radial_dead_zone(q[0], q[1], p.clr_out)
    bx = -p.k_out * fx - on * p.c_out * v[0]
    by = -p.k_out * fy - on * p.c_out * v[1]
    bearing[0, 0] = bx
    bearing[0, 1] = by
    gen[0] += bx
    gen[1] += by
    gen[2] += p.t_load * s


@register_jitable(_nrt=False)
def _mesh_deflection(i, q, v, p, th_c, w_c, phase):
    """Plate i's mesh along its line of action: ``(nx, ny, delta, d delta/dt, e, de/dt, psi)``, the line's
    normal ``n_i``, the compression ``delta_i`` and its rate (with the turning of ``n_i``), the TE excitation
    ``e_i`` of Eq. 7 (plus the loaded TE of the LTCA linearisation) and its rate, and the mesh phase ``psi``."""
    j = 3 + 3 * i
    beta = th_c + phase + math.pi - p.alpha_w
    sb = math.sin(beta)
    cb = math.cos(beta)
    nx = sb
    ny = -cb
    rx = q[j] - q[0]
    ry = q[j + 1] - q[1]
    delta = nx * rx + ny * ry + p.rb1 * q[2] - p.rb2 * q[j + 2]
    # d/dt of delta, including the turning of n_i (dn/dbeta = (cos beta, sin beta), dbeta/dt = omega)
    ddelta = (
        nx * (v[j] - v[0]) + ny * (v[j + 1] - v[1]) + w_c * (cb * rx + sb * ry)
        + p.rb1 * v[2] - p.rb2 * v[j + 2]
    )
    arg = p.z2 * th_c + p.te_phase[i]
    e = p.te_amp * math.sin(arg)
    de = p.te_amp * p.z2 * w_c * math.cos(arg)
    psi = p.z2 * th_c + p.z1 * phase
    if p.stiff_model == STIFFNESS_LTCA_LINEAR:
        e_t, de_t = periodic_table(p.te_table, psi)
        e += e_t
        de += de_t * p.z2 * w_c
    return nx, ny, delta, ddelta, e, de, psi


@register_jitable(_nrt=False)
def _line_of_action_mesh(i, p, nx, ny, delta, ddelta, e, de, psi, gen, mesh_f, contacts, mesh_w):
    """Eq. 6-9: ``F_i = k_i(psi) f_bh(delta_i - e_i) + c_m (d delta_i/dt - d e_i/dt)`` along ``n_i`` (+ on W,
    - on the plate; torques ``-r_b1 F_i`` on W, ``+r_b2 F_i`` on the plate)."""
    j = 3 + 3 * i
    f, on = _dead_zone(delta - e, p.b_h)
    k = p.k_mesh * mesh_stiffness_factor(p, psi)
    force = k * f + on * p.c_mesh * (ddelta - de)
    contacts[i] = on * mesh_pairs(p, psi)
    mesh_f[i] = force
    mesh_w[i, 0], mesh_w[i, 1], mesh_w[i, 2] = force * nx, force * ny, -p.rb1 * force
    gen[0] += force * nx
    gen[1] += force * ny
    gen[2] -= p.rb1 * force
    gen[j] -= force * nx
    gen[j + 1] -= force * ny
    gen[j + 2] += p.rb2 * force


@register_jitable(inline='always')
def _tooth_pair_mesh(i, q, v, p, th_c, w_c, phase, e, de, law, gen, mesh_f, contacts, mesh_w):
    """The LTCA's tooth pairs at the state (reducer.ltca.mesh_forces): exact gaps, pair compliance, damping per
    pair; Eq. 7's TE enters as a turn ``-e / r_b1`` of W. Keeps the exact skipping's state of plate i
    (``pair_state[i]``, ``pair_slack[i]``) and its contacts (``pair_table[i]``): within
    :data:`reducer.ltca.PAIR_REUSE_TRAVEL` of the poses they were found at (the Newton iterations of one stage, the
    finite-difference Jacobian's columns) they are evaluated again with their gaps moved to first order
    (:func:`reducer.ltca.table_mesh_forces`) instead of being found again."""
    j = 3 + 3 * i
    ph = th_c + phase
    cph, sph = math.cos(ph), math.sin(ph)
    th1 = p.ratio * th_c + q[2] - e / p.rb1
    x2, y2, th2 = p.a_w * cph + q[j], p.a_w * sph + q[j + 1], p.plate_turn[i] + q[j + 2]
    st = p.pair_state[i]
    w1 = p.ratio * w_c + v[2] - de / p.rb1
    v2x, v2y = -p.a_w * w_c * sph + v[j], p.a_w * w_c * cph + v[j + 1]
    if st[15] > 0.0 and PAIR_SLACK_SAFETY * mesh_travel(st[8:14], q[0], q[1], th1, x2, y2, th2, p.pair_reach) \
            < PAIR_REUSE_TRAVEL:
        pair_table_forces(p.pair_compliance, p.fe_scratch, i, p.pair_table[i], int(st[14]), st[8:14], q[0], q[1],
                          th1, v[0], v[1], w1, x2, y2, th2, v2x, v2y, v[j + 2], p.mesh_beta, law)
    else:
        _find_pair_contacts(i, q, v, p, th1, x2, y2, th2, w1, v2x, v2y, law)
    mesh_f[i] = law[4]
    contacts[i] = law[5]
    mesh_w[i, 0], mesh_w[i, 1], mesh_w[i, 2] = law[0], law[1], law[2]
    gen[0] += law[0]
    gen[1] += law[1]
    gen[2] += law[2]
    gen[j] -= law[0]
    gen[j + 1] -= law[1]
    gen[j + 2] += law[3]


@register_jitable(inline='always')
def _find_pair_contacts(i, q, v, p, th1, x2, y2, th2, w1, v2x, v2y, law):
    """Plate i's contacts found at the pose (the exact skipping of teeth that cannot touch), their forces into
    ``law`` and the contacts kept with the pose in ``pair_state[i, 8:16]``."""
    j = 3 + 3 * i
    st = p.pair_state[i]
    acc = -1.0
    if st[6] >= 0.0:  # the exact skipping (off when acc < 0)
        if st[7] > 0.0:
            st[6] += PAIR_SLACK_SAFETY * mesh_travel(st, q[0], q[1], th1, x2, y2, th2, p.pair_reach)
        else:  # first call: every tooth examined
            p.pair_slack[i, :, :] = 0.0
            st[6] = 0.0
            st[7] = 1.0
        acc = st[6]
    st[0], st[1], st[2], st[3], st[4], st[5] = q[0], q[1], th1, x2, y2, th2
    nc = pair_mesh_forces(p.pair_geometry, p.pair_compliance, q[0], q[1], th1, v[0], v[1], w1, x2, y2, th2,
                          v2x, v2y, v[j + 2], PAIR_WINDOW_TEETH, p.mesh_beta, p.pair_table[i], law, p.pair_slack[i],
                          acc, p.fe_scratch, i)
    st[8], st[9], st[10], st[11], st[12], st[13] = q[0], q[1], th1, x2, y2, th2
    st[14] = nc
    st[15] = 1.0


@register_jitable(_nrt=False)
def _plate_bearings(i, q, v, p, th_c, w_c, phase, gen, bearing):
    """Plate i's two bearings: the input hole at ``+l_b``, the support hole at ``-l_b`` (its pin displaced by
    ``a_w phi_s (-sin phi_i, cos phi_i)`` with the free support crank, whose coordinate takes the reaction)."""
    j = 3 + 3 * i
    i_s = dof_count(p) - 1  # the support crank's coordinate (used only when p.support_free == 1)
    for side in range(2):
        sgn = 1.0 - 2.0 * side
        dx = q[j]
        dy = q[j + 1] + sgn * p.lb * q[j + 2]
        vx = v[j]
        vy = v[j + 1] + sgn * p.lb * v[j + 2]
        sp = 0.0
        cp = 0.0
        if side == 1 and p.support_free == 1:
            # support pin displaced by a_w phi_s (-sin phi_i, cos phi_i); relative deviation hole - pin
            phi = th_c + phase
            sp = math.sin(phi)
            cp = math.cos(phi)
            dx += p.a_w * q[i_s] * sp
            dy -= p.a_w * q[i_s] * cp
            vx += p.a_w * (v[i_s] * sp + w_c * q[i_s] * cp)
            vy -= p.a_w * (v[i_s] * cp - w_c * q[i_s] * sp)
        fx, fy, on_b = _radial_dead_zone(dx, dy, p.clr_pb)
        bx = -p.k_pb * fx - on_b * p.c_pb * vx
        by = -p.k_pb * fy - on_b * p.c_pb * vy
        bearing[1 + 2 * i + side, 0] = bx
        bearing[1 + 2 * i + side, 1] = by
        gen[j] += bx
        gen[j + 1] += by
        gen[j + 2] += sgn * p.lb * by
        if side == 1 and p.support_free == 1:
            # the reaction -B on the pin, through the pin's virtual displacement a_w (-sin, cos) d phi_s
            gen[i_s] += p.a_w * (bx * sp - by * cp)


@register_jitable
def base_acceleration(p, t):
    """(x, y) of the housing's prescribed acceleration a_b at time t, m/s^2: the samples ``base_accel`` at
    ``base_t0 + k / base_rate``, linear in between, the end samples beyond them; (0, 0) when ``base_rate`` is 0."""
    if p.base_rate <= 0.0:
        return 0.0, 0.0
    last = p.base_accel.shape[0] - 1
    s = (t - p.base_t0) * p.base_rate
    if s <= 0.0:
        return p.base_accel[0, 0], p.base_accel[0, 1]
    if s >= last:
        return p.base_accel[last, 0], p.base_accel[last, 1]
    k = int(s)
    w = s - k
    return ((1.0 - w) * p.base_accel[k, 0] + w * p.base_accel[k + 1, 0],
            (1.0 - w) * p.base_accel[k, 1] + w * p.base_accel[k + 1, 1])


# inline='always': compiled into its caller (rhs), one call that takes the params fewer per right-hand side;
# called from Python it is the plain function
@register_jitable(inline='always')
def acceleration(t, q, v, p):
    """qddot (n_dof,) of the deviations: M^-1 (generalised forces) minus the nominal-motion acceleration and the
    housing's acceleration a_b (the coordinates are relative to the housing: -m a_b on every body, as gravity)."""
    return acceleration_from(t, evaluate(t, q, v, p)[0], p)


@register_jitable(inline='always')
def acceleration_into(t, q, v, p, a, work):
    """:func:`acceleration` into ``a`` (n_dof,), with ``work`` the scratch of :func:`evaluate_into` (its
    ``out``): no allocation (the integrator's Newton iterations and Jacobian columns)."""
    evaluate_into(t, q, v, p, work)
    acceleration_from_into(t, work[0], p, a)


@register_jitable(inline='always')
def acceleration_from(t, gen, p):
    """qddot (n_dof,) from the generalised forces ``gen`` of :func:`evaluate` at time t (with a_b, as above)."""
    a = np.empty(dof_count(p))
    acceleration_from_into(t, gen, p, a)
    return a


@register_jitable(inline='always')
def acceleration_from_into(t, gen, p, a):
    """:func:`acceleration_from` into ``a`` (n_dof,)."""
    n = p.n_plates
    s, ds, si = ramp3(t, p.ramp_time)
    th_c = p.omega_c * si
    w_c = p.omega_c * s
    al_c = p.omega_c * ds
    bx, by = base_acceleration(p, t)
    a[0] = gen[0] / p.m_w - bx
    a[1] = gen[1] / p.m_w - p.gravity - by
    a[2] = gen[2] / p.i_w - p.ratio * al_c
    for i in range(n):
        j = 3 + 3 * i
        phi = th_c + 2.0 * math.pi * i / n
        c = math.cos(phi)
        sn = math.sin(phi)
        # nominal acceleration of the plate centre a_w (cos phi, sin phi) under the ramped crank
        ax_nom = p.a_w * (-w_c * w_c * c - al_c * sn)
        ay_nom = p.a_w * (-w_c * w_c * sn + al_c * c)
        a[j] = gen[j] / p.m_p - ax_nom - bx
        a[j + 1] = gen[j + 1] / p.m_p - ay_nom - p.gravity - by
        a[j + 2] = gen[j + 2] / p.i_p
    if p.support_free == 1:
        # the support crank's absolute angle is theta_c + phi_s: its nominal acceleration is theta_c''
        a[3 + 3 * n] = gen[3 + 3 * n] / p.i_s - al_c


@register_jitable
def rhs(t, y, p):
    """dy/dt for the first-order state y = (q, qdot), shape (2 n_dof,) -> (2 n_dof,)."""
    n_dof = dof_count(p)
    out = np.empty(2 * n_dof)
    rhs_into(t, y, p, out)
    return out


@register_jitable(inline='always')
def rhs_into(t, y, p, out):
    """:func:`rhs` into ``out`` (2 n_dof,) (the scratch of :func:`evaluate_into` allocated here)."""
    n_dof = dof_count(p)
    n = p.n_plates
    work = (np.empty(n_dof), np.empty(n), np.empty(n), np.empty((1 + 2 * n, 2)), np.empty(n), np.empty((n, 3)),
            np.empty(6))
    out[:n_dof] = y[n_dof:]
    acceleration_into(t, y[:n_dof], y[n_dof:], p, out[n_dof:], work)


# ---------------------------------------------------------------------------------------------------------------
# Linearised matrices (Eq. 15)
# ---------------------------------------------------------------------------------------------------------------


def mass_matrix(p: ModelParams) -> np.ndarray:
    """Diagonal mass matrix M, shape (n_dof, n_dof), in the order of :func:`dof_names`."""
    diag = [p.m_w, p.m_w, p.i_w]
    for _ in range(p.n_plates):
        diag += [p.m_p, p.m_p, p.i_p]
    if p.support_free:
        diag.append(p.i_s)
    return np.diag(diag)


def mesh_gradients(p: ModelParams, theta_c: float) -> np.ndarray:
    """d delta_i / d q for every plate at crank angle theta_c: shape (N, n_dof)."""
    n = p.n_plates
    g = np.zeros((n, dof_count(p)))
    for i in range(n):
        beta = theta_c + 2 * math.pi * i / n + math.pi - p.alpha_w
        nx, ny = math.sin(beta), -math.cos(beta)
        j = 3 + 3 * i
        g[i, 0:3] = (-nx, -ny, p.rb1)
        g[i, j : j + 3] = (nx, ny, -p.rb2)
    return g


def bearing_gradients(p: ModelParams, theta_c: float) -> np.ndarray:
    """d (hole - pin deviation) / d q of every plate bearing at crank angle theta_c: shape (2N, 2, n_dof).

    Rows in the order of :func:`bearing_names` without "output" (n1_input, n1_support, ...), then x and y.
    With the free support crank the support pin's deviation ``a_w phi_s (-sin phi_i, cos phi_i)`` enters.
    """
    n = p.n_plates
    m = dof_count(p)
    g = np.zeros((2 * n, 2, m))
    for i in range(n):
        j = 3 + 3 * i
        phi = theta_c + 2 * math.pi * i / n
        for side, sgn in enumerate((1.0, -1.0)):
            r = 2 * i + side
            g[r, 0, j] = 1.0
            g[r, 1, j + 1] = 1.0
            g[r, 1, j + 2] = sgn * p.lb
            if side == 1 and p.support_free:
                g[r, 0, m - 1] = p.a_w * math.sin(phi)
                g[r, 1, m - 1] = -p.a_w * math.cos(phi)
    return g


def _bearing_matrix(p: ModelParams, k_out: float, k_pb: float, theta_c: float) -> np.ndarray:
    m = dof_count(p)
    K = np.zeros((m, m))
    K[0, 0] = K[1, 1] = k_out
    for gb in bearing_gradients(p, theta_c):
        K += k_pb * gb.T @ gb
    return K


def stiffness_matrix(p: ModelParams, *, theta_c: float = 0.0, mesh_stiffness: float | None = None) -> np.ndarray:
    """Linear stiffness K (n_dof, n_dof) at crank angle theta_c: bearings plus meshes of stiffness k_p.

    Clearances and backlash are taken closed (the loaded, linearised state); ``mesh_stiffness`` overrides
    k_p (e.g. the instantaneous value). With the free support crank K is still positive definite for N >= 2
    plates away from the dead points: holding the input holes, a plate's support hole can move only along y,
    while the support pins move along ``(-sin phi_i, cos phi_i)``, so a rotation of the support crank
    strains some bearing unless every ``sin phi_i = 0`` (N = 1 or 2 at theta_c = 0 or pi).
    """
    k_m = p.k_mesh if mesh_stiffness is None else mesh_stiffness
    g = mesh_gradients(p, theta_c)
    return _bearing_matrix(p, p.k_out, p.k_pb, theta_c) + k_m * g.T @ g


def damping_matrix(p: ModelParams, *, theta_c: float = 0.0) -> np.ndarray:
    """Linear damping C (n_dof, n_dof) at crank angle theta_c (bearing and mesh dampers).

    Linearised with the crank held at theta_c: the rate terms of the turning lines of action and support pins
    (proportional to omega) are left out, as they were in the 12-DOF model.
    """
    g = mesh_gradients(p, theta_c)
    return _bearing_matrix(p, p.c_out, p.c_pb, theta_c) + p.c_mesh * g.T @ g


def first_order_matrix(p: ModelParams, *, theta_c: float = 0.0) -> np.ndarray:
    """A (2 n_dof, 2 n_dof) of the linearised y' = A y; its eigenvalues set the explicit-RK stability limit."""
    M = mass_matrix(p)
    n = M.shape[0]
    Minv = np.diag(1.0 / np.diag(M))
    A = np.zeros((2 * n, 2 * n))
    A[:n, n:] = np.eye(n)
    A[n:, :n] = -Minv @ stiffness_matrix(p, theta_c=theta_c)
    A[n:, n:] = -Minv @ damping_matrix(p, theta_c=theta_c)
    return A


def potential_energy(p: ModelParams, q: np.ndarray, *, theta_c: float = 0.0) -> float:
    """Elastic energy 1/2 q^T K q of the linear model (closed clearances), J."""
    return 0.5 * float(q @ stiffness_matrix(p, theta_c=theta_c) @ q)


def kinetic_energy(p: ModelParams, v: np.ndarray) -> float:
    return 0.5 * float(v @ mass_matrix(p) @ v)

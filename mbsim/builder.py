"""The virtual prototype of section 4.3 as a MuJoCo model: ``build_spec(design, case) -> MjSpec``.

The model follows Table 3 of the paper and the frames of :mod:`reducer.frames` (world ``z`` along the
shafts, input crank at ``(+l_b, 0)``, support crank at ``(-l_b, 0)``, plate ``i`` on the eccentrics at
crank angle ``theta_c + 2 pi i / N``). Every body, joint, geom, actuator, sensor and equality is named;
docs/mbsim-model.md lists them all with the design field each one comes from.

Tree (``qpos = 0`` is the nominal assembly at ``theta_c = 0``, teeth in zero-backlash mesh)::

    world
    |- housing                      static, visual only
    |- input_crank   hinge input_crank (driven by actuators input_drive + input_drive_rate)
    |   '- n{i}       plate i: hinge n{i}_input_rot, slides n{i}_input_x / _y  (planetary bearing on the
    |                 input eccentric; the slides' springs are the bushing, in the plate's frame)
    |- support_crank hinge support_crank (free); sites n{i}_support_pin on its eccentrics, joined to the plates'
    |                 support holes by the bushing actuators n{i}_support_x / _y: this closes the loop
    '- output        slides output_x / output_y (output bearings), hinge output (load actuator "load")

Bushings are exact linear springs/dampers (proved by the static-deflection tests in tests/mbsim): slide joints
with joint stiffness and damping where the tree has a joint (the output bearings, each plate's input bearing), and
at the support bearing, which closes the loop, two actuators with site transmission and an affine bias (the pin's
offset from the plate's support hole in the plate's frame). No equality constraint.

Contact: the tooth contact model (``BuildOptions.contact_model``, a name of :mod:`mbsim.contacts.registry`)
says whether MuJoCo collides tooth geoms (``tooth_geoms``). The mesh contact's pieces (convex meshes from
:mod:`mbsim.teeth`) collide only with each other (contype/conaffinity), frictionless (condim 1) unless the case
has friction (condim 3); their direct (negative) solref (:func:`mbsim.params.contact_solref`) is set by the
contact model on the compiled model (:mod:`mbsim.contacts.mesh`). This module builds a spec and nothing else: no
calibration (:mod:`mbsim.calibrate`, a separate step the runner calls) and no compile inside :func:`build_spec`.
``BuildOptions(drawing=False)`` gives the physics-only model (no geom that only draws); runs use it, the viewer
and the pictures the drawing model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from mbsim import contacts, docs_text, mujoco_log, teeth  # noqa: F401 - mujoco_log: warnings to the log
from mbsim.contacts import mesh as mesh_contact
from mbsim.params import (  # noqa: F401 - re-exported: the model's constants live in mbsim.params
    ASSUMED_CONTACTS,
    CCD_TOLERANCE_M,
    COLLISION_GROUP,
    COLLISION_WIDTH_MODULES,
    CONTACT_IMPEDANCE,
    CONTACT_OFFSET_M,
    DEFAULT_INTEGRATOR,
    DEFAULT_TIMESTEP_S,
    DRIVE_FREQUENCY_FRACTION,
    INTEGRATORS,
    SUPPORT_BEARING,
    ContactParams,
    bearing_totals,
    contact_solref,
    default_contact,
)
from reducer.compliance import check_compliance_model
from reducer.errors import DesignError
from reducer.gears import GearGeometry, InternalPair
from reducer.kinematics import crank_phase, plate_tooth_turn
from reducer.resources import data_dir, writable_data_dir

MJCF_DIR = data_dir("mbsim.mjcf")  # models/mjcf/ of the repository, packaged (reducer.resources)

@dataclass(frozen=True, kw_only=True)
class BuildOptions:
    """Options of :func:`build_spec` that are numerics, not design data."""

    timestep_s: float | None = None  # None: the contact model's default_timestep_s (mbsim.contacts)
    teeth: bool = True  # False: the mechanism without gear teeth (bushing tests)
    contact: ContactParams | None = None  # None: mbsim.params.default_contact (the analytic first guess)
    n_slices: int | None = None  # internal-tooth radial slices (None: the fewest meeting the hull tolerance)
    flank_points: int | None = None  # points per flank piece (None: teeth default)
    integrator: str = DEFAULT_INTEGRATOR  # one of INTEGRATORS (mbsim.params); others integrate the support
    # bushings' damping explicitly and need a far smaller step (mbsim.stability)
    multiccd: bool = False  # True only to show why it is off (several contacts per convex pair)
    contact_offset_m: float = CONTACT_OFFSET_M  # collision pieces shrunk by this, margin twice it
    pair_slots: int = 0  # > 0: teeth collide only through this many explicit pairs (mbsim.pruning.PairFilter)
    contact_model: str = contacts.DEFAULT  # a name of mbsim.contacts.registry (its default: the involute contact)
    drawing: bool = True  # False: the physics-only model, without the geoms that only draw (visual gears, shafts,
    # housing, plate bars; their cost: benchmarks/mbsim_speed.py --model both); the runs use it
    tooth_beam_points: int = 400  # involute contact: points of the tooth-compliance tables (reducer.compliance)
    compliance_model: str | None = None  # involute contact: the tooth-pair compliance (reducer.compliance
    # .COMPLIANCE_MODELS; None: DEFAULT_COMPLIANCE_MODEL; "fe": the design's committed FE pair law)
    support_damping: bool = True  # False: the support bushings without their damping (tests of a contact under a
    # continuous-time integrator, which integrates that cross-tree damping explicitly: mbsim.stability)

    def __post_init__(self):
        cls = contacts.get(self.contact_model)  # DesignError naming the allowed models
        if self.compliance_model is not None:
            check_compliance_model(self.compliance_model)
        if self.integrator not in INTEGRATORS:
            raise DesignError(f"integrator = {self.integrator!r} is not allowed; one of {', '.join(INTEGRATORS)}")
        if self.timestep_s is None:
            object.__setattr__(self, "timestep_s", cls.default_timestep_s)
        if (isinstance(self.tooth_beam_points, bool) or not isinstance(self.tooth_beam_points, int)
                or self.tooth_beam_points < 50):
            raise DesignError(f"tooth_beam_points = {self.tooth_beam_points!r} is not allowed; must be an integer "
                              ">= 50")
        for name, low in (("n_slices", 1), ("flank_points", 2)):
            v = getattr(self, name)
            if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < low):
                raise DesignError(f"{name} = {v!r} is not allowed; must be an integer >= {low} (or None: the default)")


def plate_names(design) -> list[str]:
    """The paper's plate names n1..nN."""
    return [f"n{i + 1}" for i in range(design.layout.n_plates)]


def plate_z(design, i: int) -> float:
    """Axial position (m) of plate i's mid-plane: plates centred in equal parts of the output face width."""
    n = design.layout.n_plates
    pitch = max(design.output_gear.face_width_m / n, design.plate_gear.face_width_m)
    return (i - (n - 1) / 2) * pitch


def _quat_z(angle: float) -> list[float]:
    return [math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2)]


def _inertial(body, mass: float, izz: float, pos=(0.0, 0.0, 0.0)) -> None:
    """Explicit inertia: the design's mass and polar inertia; the transverse inertias (irrelevant in this
    planar mechanism) are set to half the polar one (a thin disc)."""
    body.explicitinertial = True
    body.mass = mass
    body.ipos = list(pos)
    body.inertia = [izz / 2, izz / 2, izz]


def _slide(body, name: str, axis, stiffness: float, damping: float):
    return body.add_joint(
        name=name, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=list(axis), stiffness=stiffness, damping=damping
    )


def _hinge(body, name: str, pos=(0.0, 0.0, 0.0)):
    return body.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0.0, 0.0, 1.0], pos=list(pos))


def _skip(body, name: str, **kw) -> None:
    """In place of :func:`_visual` in a physics-only model (``BuildOptions(drawing=False)``): no geom."""


def _visual(body, name: str, **kw):
    """A geom that only draws (no collision, group 1)."""
    kw.setdefault("contype", 0)
    kw.setdefault("conaffinity", 0)
    kw.setdefault("group", 1)
    return body.add_geom(name=name, **kw)


def drive_gains(design, timestep_s: float) -> tuple[float, float]:
    """(kp N m/rad, kv N m s/rad) of the input servo: natural frequency DRIVE_FREQUENCY_FRACTION / dt,
    critically damped, on the input crank's own inertia."""
    inertia = design.crankshaft.inertia_kg_m2
    omega = DRIVE_FREQUENCY_FRACTION / timestep_s
    return inertia * omega**2, 2.0 * inertia * omega


def check_design_for_model(design) -> None:
    """Refuse designs the generated model cannot represent (messages name field, value, range)."""
    for where, b in (("output_bearing", design.output_bearing), ("planetary_bearing", design.planetary_bearing)):
        if b.radial_clearance_m > 0:
            raise DesignError(
                f"{where}.radial_clearance: {b.radial_clearance_m * 1e6:g} um is not allowed in the MuJoCo model; "
                "its bushings are linear (0 um); use the lumped model for the dead zone"
            )
    if design.planetary_bearing.count != 2:
        raise DesignError(
            f"planetary_bearing.count: {design.planetary_bearing.count} is not allowed in the MuJoCo model; "
            "a plate has exactly 2 bearings (input and support eccentric)"
        )


def build_spec(design, case, *, options: BuildOptions | None = None) -> mujoco.MjSpec:
    """The virtual prototype of ``design`` under operating ``case`` as an :class:`mujoco.MjSpec`.

    Pure: builds a new spec from the design and case only. Gravity comes from the case (along -y); the
    drive and the load are set by the runner through the controls: ``input_drive`` (an ``intvelocity``
    servo: its activation integrates the control, the crank speed in rad/s, into the target angle, held by
    stiffness kp), ``input_drive_rate`` (a velocity servo on the same speed: the damping kv) and ``load``
    [N m]. The parts are added in this order (the order of the elements in the model and its MJCF file).
    """
    options = options or BuildOptions()
    check_design_for_model(design)
    spec = _new_spec(design, case, options)
    draw = _visual if options.drawing else _skip  # geoms that only draw
    _add_housing(spec, design, draw)
    cranks = _add_cranks(spec, design, draw)
    _add_output(spec, design, draw)
    _add_plates(spec, design, cranks, options, draw)
    if options.teeth:
        _add_teeth(spec, design, case, options, draw)
    _add_drive_and_load(spec, design, options)
    _add_cameras(spec, design)
    _add_sensors(spec)
    return spec


def _new_spec(design, case, options: BuildOptions) -> mujoco.MjSpec:
    """An empty spec with the model's compiler settings and numerics: integrator, timestep, solver, the case's
    gravity, one contact per convex pair, no automatic reset (a diverged state is kept for the report)."""
    spec = mujoco.MjSpec()
    spec.modelname = f"threering_{design.name}"
    spec.compiler.degree = False
    spec.compiler.autolimits = True
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    opt = spec.option
    opt.timestep = options.timestep_s
    opt.integrator = {
        "discrete": mujoco.mjtIntegrator.mjINT_DISCRETE,
        "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
        "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
        "euler": mujoco.mjtIntegrator.mjINT_EULER,
        "rk4": mujoco.mjtIntegrator.mjINT_RK4,
    }[options.integrator]
    opt.gravity = [0.0, -case.gravity_m_per_s2, 0.0]
    opt.solver = mujoco.mjtSolver.mjSOL_NEWTON
    opt.ccd_tolerance = CCD_TOLERANCE_M  # GJK distances to a small fraction of the micron deflections
    opt.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
    if not options.multiccd:
        opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_MULTICCD)  # one contact per convex pair (default on)
    opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)  # keep a diverged state for the report
    if not contacts.registry.entry(options.contact_model).tooth_geoms:
        # no constraint row can arise (no tooth geoms, no equality, no joint limit: the bushings and the loop closure
        # are joints and actuators), so MuJoCo's constraint stage is skipped (docs/benchmarks.md: about 3% of an
        # involute step under the discrete integrator)
        opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 960
    return spec


def _plate_outer_radius(design) -> float:
    """Outer radius (m) of a ring plate's drawn bars: four modules outside its root circle, and past the cranks."""
    g2 = GearGeometry(design.plate_gear)
    return max(g2.root_diameter / 2 + 4 * g2.m, design.layout.bearing_offset_m + 0.03)


def _shaft_half_length(design) -> float:
    return design.output_gear.face_width_m / 2 + 0.01


def _add_housing(spec, design, draw) -> None:
    """The static housing: its three bores, drawn only."""
    lb = design.layout.bearing_offset_m
    housing = spec.worldbody.add_body(name="housing")
    for name, x in (("housing_input_bore", lb), ("housing_support_bore", -lb), ("housing_output_bore", 0.0)):
        zmax = design.output_gear.face_width_m / 2 + 0.01
        draw(housing, name, type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.02, 0.002],
                pos=[x, 0.0, -zmax - 0.004], rgba=[0.5, 0.5, 0.55, 1])


def _add_cranks(spec, design, draw) -> dict:
    """The input and support crankshafts (hinges at (+-l_b, 0)) with their eccentrics at the plates' phases."""
    n = design.layout.n_plates
    lb = design.layout.bearing_offset_m
    a_w = InternalPair.from_design(design).centre_distance
    half_len = _shaft_half_length(design)
    cranks = {}
    for kind, x in (("input", lb), ("support", -lb)):
        crank = spec.worldbody.add_body(name=f"{kind}_crank", pos=[x, 0.0, 0.0])
        _inertial(crank, design.crankshaft.mass_kg, design.crankshaft.inertia_kg_m2)
        _hinge(crank, f"{kind}_crank")
        draw(crank, f"{kind}_crank_shaft", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.0125, half_len],
                rgba=[0.3, 0.3, 0.35, 1])
        for i in range(n):
            c = crank_phase(i, n)
            draw(crank, f"{kind}_eccentric_n{i + 1}", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                    size=[0.02, design.plate_gear.face_width_m / 2],
                    pos=[a_w * math.cos(c), a_w * math.sin(c), plate_z(design, i)], rgba=[0.35, 0.35, 0.4, 1])
        cranks[kind] = crank
    return cranks


def _add_output(spec, design, draw) -> None:
    """The output gear shaft: slides on its bearings' springs, the hinge ``output`` that the load acts on."""
    output = spec.worldbody.add_body(name="output", pos=[0.0, 0.0, 0.0])
    _inertial(output, design.output_gear.mass_kg, design.output_gear.inertia_kg_m2)
    k_o, c_o = bearing_totals(design)["output"]
    _slide(output, "output_x", [1, 0, 0], k_o, c_o)
    _slide(output, "output_y", [0, 1, 0], k_o, c_o)
    _hinge(output, "output")
    draw(output, "output_shaft", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.02, _shaft_half_length(design) + 0.02],
            rgba=[0.25, 0.3, 0.45, 1])


def _add_plates(spec, design, cranks: dict, options: BuildOptions, draw) -> None:
    """The ring plates on the input crank's eccentrics (their planetary bearings: slide springs in the plate's frame)
    and their support bearings: the bushing actuators that join each plate to the support crank's pin."""
    n = design.layout.n_plates
    lb = design.layout.bearing_offset_m
    a_w = InternalPair.from_design(design).centre_distance
    r_out_plate = _plate_outer_radius(design)
    k_p, c_p = bearing_totals(design)["planetary"]
    for i in range(n):
        name = f"n{i + 1}"
        c = crank_phase(i, n)
        pin = [a_w * math.cos(c), a_w * math.sin(c), plate_z(design, i)]
        # plate body: frame at its input bearing hole, axes parallel to the world at qpos = 0; its mass and polar
        # inertia are the design's, at the plate centre
        plate = cranks["input"].add_body(name=name, pos=pin)
        _hinge(plate, f"{name}_input_rot")
        _slide(plate, f"{name}_input_x", [1, 0, 0], k_p, c_p)
        _slide(plate, f"{name}_input_y", [0, 1, 0], k_p, c_p)
        _inertial(plate, design.plate_gear.mass_kg, design.plate_gear.inertia_kg_m2, pos=(-lb, 0.0, 0.0))
        plate.add_site(name=f"{name}_centre", pos=[-lb, 0.0, 0.0])
        plate.add_site(name=f"{name}_input_hole", pos=[0.0, 0.0, 0.0])
        plate.add_site(name=f"{name}_support_hole", pos=[-2 * lb, 0.0, 0.0])
        draw(plate, f"{name}_plate", type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[lb + 0.03, 0.02, design.plate_gear.face_width_m / 2 * 0.9],
                pos=[-lb, r_out_plate - 0.01, 0.0], rgba=[0.7, 0.55, 0.3, 1])
        draw(plate, f"{name}_plate_lower", type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[lb + 0.03, 0.02, design.plate_gear.face_width_m / 2 * 0.9],
                pos=[-lb, -r_out_plate + 0.01, 0.0], rgba=[0.7, 0.55, 0.3, 1])
        # support bearing: the pin of the support eccentric (a site of the support crank) and the plate's support
        # hole joined by a linear spring-damper on their offset in the plate's frame, one actuator per axis (site
        # transmission with refsite: length = the pin's offset from the hole along x or y of the plate's frame;
        # force = -k length - c velocity, MuJoCo's affine bias; no control). This closes the parallelogram loop
        # without a constraint. The actuators join two kinematic trees (support_crank's, input_crank's), so only
        # the discrete integrator takes their damping into its implicit step (implicit and implicitfast integrate
        # such cross-tree velocity forces explicitly, stable only below about 3e-6 s here: mbsim.stability).
        cranks["support"].add_site(name=f"{name}_support_pin", pos=[a_w * math.cos(c), a_w * math.sin(c),
                                                                    plate_z(design, i)])
        for axis, gear in (("x", [1.0, 0, 0, 0, 0, 0]), ("y", [0, 1.0, 0, 0, 0, 0])):
            bushing = spec.add_actuator(name=f"{name}_support_{axis}", target=f"{name}_support_pin",
                                        refsite=f"{name}_support_hole", trntype=mujoco.mjtTrn.mjTRN_SITE)
            bushing.gear = gear
            bushing.gainprm[0] = 0.0
            bushing.biastype = mujoco.mjtBias.mjBIAS_AFFINE
            bushing.biasprm[:3] = [0.0, -k_p, -c_p if options.support_damping else 0.0]
            bushing.ctrllimited = False


def _add_drive_and_load(spec, design, options: BuildOptions) -> None:
    """The prescribed input crank (an intvelocity servo and a rate servo on the crank speed) and the load motor."""
    kp, kv = drive_gains(design, options.timestep_s)
    drive = spec.add_actuator(name="input_drive", target="input_crank", trntype=mujoco.mjtTrn.mjTRN_JOINT)
    drive.set_to_intvelocity(kp=kp)
    drive.actlimited = False
    rate = spec.add_actuator(name="input_drive_rate", target="input_crank", trntype=mujoco.mjtTrn.mjTRN_JOINT)
    rate.set_to_velocity(kv=kv)
    load = spec.add_actuator(name="load", target="output", trntype=mujoco.mjtTrn.mjTRN_JOINT)
    load.set_to_motor()


def _add_cameras(spec, design) -> None:
    """The views of threering render: the whole mechanism in view (the plates' outer bars, to r_out_plate + 0.01 m,
    plus the eccentricity, with a 25% margin at the 60 deg vertical field of view, and the cranks at +-l_b), and a
    close-up of the top plate's mesh zone."""
    a_w = InternalPair.from_design(design).centre_distance
    reach = max(1.25 * (_plate_outer_radius(design) + 0.01 + a_w), 1.3 * design.layout.bearing_offset_m)
    spec.worldbody.add_camera(name="front", pos=[0.0, 0.0, reach / math.tan(math.radians(30.0))], fovy=60.0)
    spec.worldbody.add_camera(name="mesh_zone", pos=_mesh_zone_camera(design), fovy=20.0)


def _add_sensors(spec) -> None:
    """Joint positions and speeds of the cranks and the output, and the actuator forces of the drive and the load."""
    for sname, stype, obj in (
        ("input_angle", mujoco.mjtSensor.mjSENS_JOINTPOS, "input_crank"),
        ("input_speed", mujoco.mjtSensor.mjSENS_JOINTVEL, "input_crank"),
        ("support_angle", mujoco.mjtSensor.mjSENS_JOINTPOS, "support_crank"),
        ("output_angle", mujoco.mjtSensor.mjSENS_JOINTPOS, "output"),
        ("output_speed", mujoco.mjtSensor.mjSENS_JOINTVEL, "output"),
        ("output_x", mujoco.mjtSensor.mjSENS_JOINTPOS, "output_x"),
        ("output_y", mujoco.mjtSensor.mjSENS_JOINTPOS, "output_y"),
    ):
        spec.add_sensor(name=sname, type=stype, objtype=mujoco.mjtObj.mjOBJ_JOINT, objname=obj)
    for sname, act in (("input_torque_position", "input_drive"), ("input_torque_rate", "input_drive_rate"),
                       ("load_torque", "load")):
        spec.add_sensor(name=sname, type=mujoco.mjtSensor.mjSENS_ACTUATORFRC,
                        objtype=mujoco.mjtObj.mjOBJ_ACTUATOR, objname=act)


def layer_bits(i: int) -> int:
    """Collision bit of plate layer i: the output's layer-i teeth (contype) meet plate i (conaffinity) only."""
    return 1 << i


def collision_width(design) -> float:
    """Axial width (m) of the collision prisms: COLLISION_WIDTH_MODULES modules, at most the plate width.

    A convex-convex contact gives one point whatever the prisms' length, so the width does not change the
    force (the calibrated per-contact stiffness carries the face width); thin prisms have small bounding
    spheres, so far fewer tooth pairs pass the broad phase.
    """
    return min(COLLISION_WIDTH_MODULES * design.output_gear.module_m, design.plate_gear.face_width_m)


def _add_teeth(spec, design, case, options: BuildOptions, draw) -> None:
    """Tooth meshes and geoms: thin convex collision prisms per plate layer (group 3) when the contact model
    collides them in MuJoCo (``tooth_geoms``), and full-width visual gears (group 1, no collision) when the model
    draws (``draw``: :func:`_visual` or :func:`_skip`).

    The prisms' solref is left at MuJoCo's default here: the mesh contact sets it on the compiled model from
    that model's own inverse weights (:func:`mbsim.contacts.mesh.configure`), and the writer in the spec."""
    n = design.layout.n_plates
    lb = design.layout.bearing_offset_m
    collide = contacts.get(options.contact_model).tooth_geoms  # else the contact model computes the forces
    pieces = None  # the convex pieces, for a contact MuJoCo collides only
    if collide:
        pieces = teeth.gear_pieces(design, n_slices=options.n_slices, flank_points=options.flank_points)
    contact = options.contact or default_contact(design)
    d = contact.impedance
    solimp = [d, d, 0.001, 0.5, 2.0]
    condim = 3 if contact.friction > 0 else 1
    friction = [contact.friction, 0.005, 0.0001]
    wc = collision_width(design)
    off = options.contact_offset_m
    for prefix, group in ((("output", pieces.output), ("plate", pieces.plate)) if collide else ()):
        for piece in group:
            # the piece's convex hull (what MuJoCo collides) extruded by trimesh: a watertight convex prism
            mesh = teeth.prism_mesh(teeth.hull_polygon(teeth.shrink(piece.polygon, off)), wc)
            spec.add_mesh(name=f"{prefix}_{piece.name}", uservert=np.asarray(mesh.vertices).ravel().tolist(),
                          userface=np.asarray(mesh.faces).ravel().tolist())
    if options.drawing:
        for vname, (vert, face) in teeth.visual_meshes(design).items():
            spec.add_mesh(name=vname, uservert=vert.ravel().tolist(), userface=face.ravel().tolist())
    output = spec.body("output")
    z1, z2 = design.output_gear.teeth, design.plate_gear.teeth
    common = dict(type=mujoco.mjtGeom.mjGEOM_MESH, condim=condim, solimp=solimp,
                  friction=friction, margin=off, group=COLLISION_GROUP)  # a pair's margin is the sum: 2 off
    blue, amber = [0.35, 0.45, 0.75, 1], [0.8, 0.6, 0.3, 1]
    pairs_mode = options.pair_slots > 0
    bits = (lambda i: 0) if pairs_mode else layer_bits
    for i in range(n if collide else 0):
        zi = plate_z(design, i)
        for j in range(z1):
            for piece in pieces.output:
                output.add_geom(name=f"output_tooth{j:02d}_n{i + 1}", meshname=f"output_{piece.name}",
                                pos=[0.0, 0.0, zi], quat=_quat_z(2 * math.pi * j / z1), contype=bits(i),
                                conaffinity=0, rgba=blue, **common)
    draw(output, "output_gear", type=mujoco.mjtGeom.mjGEOM_MESH, meshname="output_gear_visual", rgba=blue)
    for i in range(n):
        plate = spec.body(f"n{i + 1}")
        gamma = plate_tooth_turn(design, i)
        for k in range(z2 if collide else 0):
            for piece in pieces.plate:
                plate.add_geom(name=f"n{i + 1}_tooth{k:02d}_{piece.name}", meshname=f"plate_{piece.name}",
                               pos=[-lb, 0.0, 0.0], quat=_quat_z(gamma + 2 * math.pi * k / z2),
                               contype=0, conaffinity=bits(i), rgba=amber, **common)
        draw(plate, f"n{i + 1}_ring_gear", type=mujoco.mjtGeom.mjGEOM_MESH, meshname="plate_gear_visual",
                pos=[-lb, 0.0, 0.0], quat=_quat_z(gamma), rgba=amber)
    if pairs_mode and collide:
        housing = spec.body("housing")
        _visual(housing, "pair_dummy_a", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[1e-3], pos=[0.0, 0.0, 1.0],
                group=4)
        dummy = spec.worldbody.add_body(name="pair_dummy", pos=[0.0, 0.0, 2.0])
        _visual(dummy, "pair_dummy_b", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[1e-3], group=4)
        # The first slots pair one output tooth with one piece of each plate-piece kind: MuJoCo computes a mesh's
        # convex hull (the collision graph) only for meshes that can collide at compile time; without it the
        # meshes collide differently (measured: a 1.2 um contact missed). The filter overwrites the slots.
        first = [("output_tooth00_n1", f"n1_tooth00_{piece.name}") for piece in pieces.plate]
        for k in range(options.pair_slots):
            g1, g2 = first[k] if k < len(first) else ("pair_dummy_a", "pair_dummy_b")
            spec.add_pair(name=f"tooth_pair{k:04d}", geomname1=g1, geomname2=g2,
                          condim=condim, solimp=solimp, friction=friction + [friction[1]] * 2,
                          margin=2 * off)


def compile_model(spec: mujoco.MjSpec) -> mujoco.MjModel:
    """Compile, turning MuJoCo's compile errors into DesignError."""
    try:
        return spec.compile()
    except ValueError as exc:
        raise DesignError(f"the generated MuJoCo model does not compile: {exc}") from None


def nominal_qpos(design, theta_c) -> dict[str, float]:
    """Joint positions of the nominal rigid motion at crank angle theta_c (plates not turning)."""
    from reducer.kinematics import nominal_output_angle

    out = {"input_crank": float(theta_c), "support_crank": float(theta_c),
           "output": float(nominal_output_angle(design, theta_c))}
    for i in range(design.layout.n_plates):
        out[f"n{i + 1}_input_rot"] = -float(theta_c)
    return out


def support_bushings(model) -> np.ndarray:
    """Actuator ids of the support bushings (``n{i}_support_x`` / ``_y``): their ``actuator_biasprm[:, 1]`` is minus
    the stiffness, ``[:, 2]`` minus the damping (the other bushings are slide joints: ``jnt_stiffness``,
    ``dof_damping``)."""
    names = [model.actuator(a).name for a in range(model.nu)]
    return np.array([a for a, name in enumerate(names) if name.endswith(("_support_x", "_support_y"))], dtype=int)


def set_qpos(model, data, values: dict[str, float]) -> None:
    for name, value in values.items():
        data.qpos[model.joint(name).qposadr[0]] = value


def timestep_limit(design, *, mesh_stiffness_N_per_m: float | None = None) -> dict[str, float]:
    """Natural frequencies (rad/s) of the stiffest local modes, for the timestep check of the runner.

    Each entry is sqrt(k / m) of a body on its springs (bearing bushings, mesh), the bodies as rigid.
    """
    km = mesh_stiffness_N_per_m or design.mesh.mean_stiffness_N_per_m
    n = design.layout.n_plates
    pair = InternalPair.from_design(design)
    k_o, _ = bearing_totals(design)["output"]
    k_p, _ = bearing_totals(design)["planetary"]
    lb = design.layout.bearing_offset_m
    m1, i1 = design.output_gear.mass_kg, design.output_gear.inertia_kg_m2
    m2, i2 = design.plate_gear.mass_kg, design.plate_gear.inertia_kg_m2
    return {
        "output translation": math.sqrt((k_o + n * km) / m1),
        "output rotation": math.sqrt(n * km * pair.base_radius1**2 / i1),
        "plate translation": math.sqrt((2 * k_p + km) / m2),
        "plate rotation": math.sqrt((2 * k_p * lb**2 + km * pair.base_radius2**2) / i2),
    }




# ---------------------------------------------------------------------------------------------------------------
# Writing the model (MuJoCo Menagerie layout)
# ---------------------------------------------------------------------------------------------------------------

MODEL_FILE = "three_ring_reducer.xml"
VERTEX_FORMAT = "{:.10f}"  # metres: 0.1 nm, far below the micron-scale deflections


def _obj_text(vertices, faces=None) -> str:
    lines = ["# generated by mbsim.builder.write_model; metres"]
    lines += ["v " + " ".join(VERTEX_FORMAT.format(c + 0.0) for c in v) for v in vertices]
    if faces is not None:
        lines += ["f " + " ".join(str(int(i) + 1) for i in f) for f in faces]
    return "\n".join(lines) + "\n"


def _scene_text(model_name: str, design) -> str:
    lb = design.layout.bearing_offset_m
    floor_y = -(GearGeometry(design.plate_gear).root_diameter / 2 + 0.06)
    return f"""<mujoco model="{model_name} scene">
  <!-- Scene for viewing: includes the model, adds lights, a floor (no collision) and a skybox. -->
  <include file="{MODEL_FILE}"/>
  <statistic center="0 0 0" extent="{2.5 * lb:.4f}"/>
  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="90" elevation="-20"/>
  </visual>
  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="512" height="3072"/>
    <texture type="2d" name="groundplane" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4" rgb2="0.1 0.2 0.3"
      markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5" reflectance="0.2"/>
  </asset>
  <worldbody>
    <light name="key" pos="0 0.3 0.6" dir="0 -0.4 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" pos="0 {floor_y:.4f} 0" zaxis="0 1 0" material="groundplane"
      contype="0" conaffinity="0"/>
  </worldbody>
</mujoco>
"""


def model_files(design, case, *, options: BuildOptions | None = None) -> dict[str, bytes]:
    """The Menagerie-layout files of the model: ``{relative path: content}`` (pure, deterministic).

    MuJoCo's XML writer keeps about 6 significant digits (about 0.06 um on the gear radius); the meshes
    are written to ``assets/`` at 0.1 nm. Runs use :func:`build_spec` in memory at full precision; the files
    are the inspectable, viewer-ready copy (docs/mbsim-model.md).
    """
    options = options or BuildOptions()
    spec = build_spec(design, case, options=options)
    if contacts.get(options.contact_model).tooth_geoms:
        if options.contact is None:
            raise DesignError("model_files: options.contact is None; the MJCF of a model whose teeth MuJoCo "
                              "collides needs the calibrated contact (mbsim.calibrate.contact_for)")
        mesh_contact.configure_spec(spec, compile_model(spec), options.contact)  # solref from its inverse weights
    files: dict[str, bytes] = {}
    spec.meshdir = "assets"
    assets = {}
    for mesh in spec.meshes:
        vert = np.asarray(mesh.uservert, dtype=float).reshape(-1, 3)
        faces = np.asarray(mesh.userface, dtype=int).reshape(-1, 3) if len(mesh.userface) else None
        fname = f"{mesh.name}.obj"
        files[f"assets/{fname}"] = _obj_text(vert, faces).encode()
        assets[fname] = files[f"assets/{fname}"]
        mesh.file = fname
        mesh.uservert = []
        mesh.userface = []
    spec.assets = assets
    xml = spec.to_xml()
    files[MODEL_FILE] = xml.encode()
    files["scene.xml"] = _scene_text(spec.modelname, design).encode()
    files["README.md"] = docs_text.model_readme(design, case, spec).encode()
    return files


def _mesh_zone_camera(design) -> list[float]:
    """A close-up camera above the top plate's (n{N}) loaded contact zone at theta_c = 0: half a radian past its
    pitch point towards N1 (reducer.frames), 35 mm above that plate's layer."""
    pair = InternalPair.from_design(design)
    n = design.layout.n_plates
    r = pair.gear1.tip_diameter / 2
    a = 2 * math.pi * (n - 1) / n + math.pi - 0.5
    return [r * math.cos(a), r * math.sin(a), plate_z(design, n - 1) + 0.035]


def write_model(design, case, out_dir=None, *, options: BuildOptions | None = None) -> list:
    """Write the model files under ``out_dir`` (default models/mjcf/<design name>/), each atomically."""
    from reducer.io import safe_join, write_bytes_atomic

    if out_dir is None:
        out = safe_join(writable_data_dir("mbsim.mjcf", "writing the committed model"), design.name, field="name")
    else:
        out = Path(out_dir)
    files = model_files(design, case, options=options)
    written = []
    for rel, content in sorted(files.items()):
        written.append(write_bytes_atomic(out / rel, content))
    for stale in sorted((out / "assets").glob("*.obj")):
        if f"assets/{stale.name}" not in files:
            stale.unlink()  # a mesh the model no longer has (e.g. fewer slices)
    return written


def model_case(design):
    """The case the committed model is generated for: ``vp360`` when the design has it, else its first."""
    return design.case("vp360") if "vp360" in design.cases else next(iter(design.cases.values()))

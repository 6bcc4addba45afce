"""The generated MuJoCo model: compiles, steps without warnings, deterministic, named, committed files current."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from mbsim import builder, calibrate
from mbsim.builder import BuildOptions
from mbsim.run import Prototype
from tests.mbsim.conftest import short_case


def _prototype(design):
    case = short_case(design, duration=0.01)
    return Prototype(design, case, options=BuildOptions(contact_model="mesh", contact=calibrate.contact_for(
        design, case, options=calibrate.calibration_options("mesh"))))


def test_compiles_and_steps_without_warnings(any_design):
    proto = _prototype(any_design)
    proto.step(400)
    warnings = {w: proto.data.warning[w].number for w in range(mujoco.mjtWarning.mjNWARNING)}
    assert not any(warnings.values()), warnings
    assert proto.data.ncon > 0  # the teeth are in mesh from the first step


def test_deterministic(design):
    states = []
    for _ in range(2):
        proto = _prototype(design)
        proto.step(300)
        states.append((proto.data.qpos.copy(), proto.data.qvel.copy(), proto.data.efc_force[: proto.data.nefc].copy()))
    for a, b in zip(states[0], states[1], strict=True):
        np.testing.assert_array_equal(a, b)


def test_every_element_named(design):
    model = builder.compile_model(builder.build_spec(design, builder.model_case(design),
                                                     options=BuildOptions(contact_model="mesh")))
    for kind, count in (("body", model.nbody), ("joint", model.njnt), ("geom", model.ngeom),
                        ("actuator", model.nu), ("sensor", model.nsensor), ("equality", model.neq)):
        names = [getattr(model, kind)(i).name for i in range(count)]
        unnamed = [i for i, nm in enumerate(names) if not nm and not (kind == "body" and i == 0)]
        assert not unnamed, f"unnamed {kind}s: {unnamed}"
        assert len(set(names)) == len(names), f"duplicate {kind} names"


def _committed_options(design) -> BuildOptions:
    """The options the committed model is written with (python -m mbsim.calibrate): its calibrated contact."""
    return BuildOptions(contact_model="mesh", contact=calibrate.contact_for(design, builder.model_case(design),
                                                                        options=calibrate.calibration_options("mesh")))


def test_compiler_radian_and_multiccd_off(design):
    files = builder.model_files(design, builder.model_case(design), options=_committed_options(design))
    xml = files[builder.MODEL_FILE].decode()
    assert '<compiler angle="radian"' in xml
    model = builder.compile_model(builder.build_spec(design, builder.model_case(design),
                                                     options=BuildOptions(contact_model="mesh")))
    assert model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_MULTICCD


def test_regenerated_model_equals_committed(any_design):
    """python -m mbsim.calibrate regenerates models/mjcf/<design>/; the committed files must be current."""
    files = builder.model_files(any_design, builder.model_case(any_design), options=_committed_options(any_design))
    root = builder.MJCF_DIR / any_design.name
    for rel, content in files.items():
        path = root / rel
        assert path.is_file(), f"{path} is not committed; run python -m mbsim.calibrate"
        assert path.read_bytes() == content, f"{path} differs from the regenerated file; run python -m mbsim.calibrate"
    committed = {str(p.relative_to(root)) for p in root.rglob("*") if p.is_file()
                 and not p.name.startswith("calibration_")}
    assert committed == set(files), f"stale files: {sorted(committed - set(files))}"


def test_committed_scene_opens_and_matches(design):
    """The committed scene.xml opens in MuJoCo and holds the same mechanism as the in-memory spec."""
    root = builder.MJCF_DIR / design.name
    model = mujoco.MjModel.from_xml_path(str(root / "scene.xml"))
    ref = Prototype(design, builder.model_case(design), options=_committed_options(design)).model  # solref set
    assert model.nbody == ref.nbody and model.njnt == ref.njnt and model.nu == ref.nu
    assert model.ngeom == ref.ngeom + 1  # the floor
    np.testing.assert_allclose(model.body_mass, ref.body_mass, rtol=1e-5)
    g = ref.geom("n1_tooth00_slice0").id
    np.testing.assert_allclose(model.geom_solref[model.geom("n1_tooth00_slice0").id], ref.geom_solref[g], rtol=1e-5)
    # contact depths at the nominal pose agree to 0.1 um (the XML carries about 6 significant digits)
    d1, d2 = mujoco.MjData(model), mujoco.MjData(ref)
    mujoco.mj_forward(model, d1)
    mujoco.mj_forward(ref, d2)
    assert d1.ncon == d2.ncon
    np.testing.assert_allclose(np.sort(d1.contact.dist), np.sort(d2.contact.dist), atol=1e-7)


def test_timestep_too_large_is_refused(design, caplog):
    """Refused above omega_max dt = OMEGA_DT_REFUSE (the message names the step); each contact's default step is
    accepted without a warning."""
    from mbsim import contacts
    from mbsim.run import OMEGA_DT_REFUSE, check_timestep
    from reducer.errors import SolverError

    with pytest.raises(SolverError, match="timestep: 0.0001 s"):
        check_timestep(design, 1e-4)
    case = builder.model_case(design)
    for name in contacts.names():
        cls = contacts.get(name)
        bound = cls.stiffness_bound(design, case)
        with caplog.at_level("WARNING", logger="mbsim.run"):
            omega = max(check_timestep(design, cls.default_timestep_s, mesh_stiffness_N_per_m=bound).values())
        assert not caplog.records, name
        assert omega * cls.default_timestep_s < OMEGA_DT_REFUSE
        with pytest.raises(SolverError, match="not allowed"):
            check_timestep(design, 1.01 * OMEGA_DT_REFUSE / omega, mesh_stiffness_N_per_m=bound)


@pytest.mark.slow
def test_the_refusal_keeps_a_margin_to_the_measured_instability(design):
    """The thresholds rest on the measured limit (docs/mbsim-convergence.md): the involute contact at 5e-5 s
    (omega_max dt about 2.1, above the refusal of 1.2) runs the ramp and the loaded mesh without losing it, and
    its mean mesh torque carries the load within 0.1%."""
    from mbsim import run as vp

    case = builder.model_case(design).with_changes(duration_s=0.16)
    ds = vp.run(design, case, case_name="x", timestep=5e-5, check=False, contact_model="involute")
    steady = ds.time > 0.12
    torque = ds["mesh_torque"].sel(time=steady).sum("plate").mean()
    assert abs(float(torque) + case.load_torque_N_m) < 1e-3 * case.load_torque_N_m


def test_bad_design_for_model_refused(design):
    import dataclasses

    from reducer.errors import DesignError

    bad = dataclasses.replace(design, planetary_bearing=dataclasses.replace(
        design.planetary_bearing, radial_clearance_m=5e-6))
    with pytest.raises(DesignError, match="radial_clearance"):
        builder.build_spec(bad, builder.model_case(design))


def test_hull_error_within_tolerance(any_design):
    from mbsim import teeth

    pieces = teeth.gear_pieces(any_design)
    assert pieces.plate_hull_error_m <= teeth.HULL_TOLERANCE_M
    assert pieces.output_hull_error_m < 1e-9  # the external piece is convex: its own hull
    assert pieces.output_flank_error_m <= teeth.HULL_TOLERANCE_M


def test_slice_end_chords_stay_out_of_reach(any_design):
    """A plate slice is its two flank chords (4 points): its outer end is a chord, not the arc. For the last slice
    that chord must stay beyond the farthest reach of the output tips (r_a1 + a_w), else it would be a false surface."""
    from shapely.geometry import LineString, Point

    from mbsim import teeth
    from reducer.gears import GearGeometry, InternalPair

    pieces = teeth.gear_pieces(any_design)
    last = pieces.plate[-1].polygon
    assert len(last) == 4
    pair = InternalPair.from_design(any_design)
    reach = GearGeometry(any_design.output_gear).tip_diameter / 2 + pair.centre_distance
    outer = LineString([last[1], last[2]])  # right flank's outer end -> left flank's outer end
    assert outer.distance(Point(0.0, 0.0)) > reach




@pytest.mark.slow
def test_a_run_that_loses_the_mesh_stops_and_says_when(design):
    """At dt = 8e-5 s (refused by the check, forced here; the involute contact is unstable from about 6e-5 s) the
    teeth skip during the ramp: SolverError with the time."""
    from mbsim import run as vp
    from reducer.errors import SolverError

    case = builder.model_case(design).with_changes(duration_s=0.12)
    with pytest.raises(SolverError, match=r"lost the mesh at t = "):
        vp.run(design, case, case_name="x", timestep=8e-5, check=False, contact_model="involute")


def test_friction_and_gravity_from_the_case(design):
    """friction_coefficient > 0 gives condim-3 tooth contacts with that coefficient; gravity acts along -y."""
    case = short_case(design, duration=0.006).with_changes(friction_coefficient=0.1, gravity_m_per_s2=9.81)
    contact = calibrate.contact_for(design, builder.model_case(design), options=calibrate.calibration_options("mesh"))
    from dataclasses import replace

    proto = Prototype(design, case, options=BuildOptions(contact_model="mesh", contact=replace(contact, friction=0.1)))
    np.testing.assert_allclose(proto.model.opt.gravity, [0.0, -9.81, 0.0])
    proto.step(300)
    d = proto.data
    assert d.ncon > 0
    assert np.all(d.contact.dim[: d.ncon] == 3)
    np.testing.assert_allclose(d.contact.friction[: d.ncon, 0], 0.1)
    assert not any(d.warning[w].number for w in range(mujoco.mjtWarning.mjNWARNING))


@pytest.mark.slow
@pytest.mark.parametrize("video_suffix", [".gif", ".mp4"])
def test_render_picture_and_video(design, tmp_path, video_suffix):
    """threering render writes a non-blank picture and a video (own process: MUJOCO_GL is read at import), with
    the involute contact's force arrows and with the mesh contact's collision pieces.

    The .mp4 goes through the ffmpeg binary of imageio-ffmpeg when none is on PATH, and is skipped without either
    (the [video] extra is not part of [test])."""
    import importlib.util
    import os
    import shutil
    import subprocess
    import sys

    if video_suffix == ".mp4" and shutil.which("ffmpeg") is None and importlib.util.find_spec("imageio_ffmpeg") is None:
        pytest.skip("an .mp4 needs ffmpeg: the [video] extra (pip install -e \".[video]\") or an ffmpeg on PATH")
    out, video = tmp_path / "r.png", tmp_path / f"r{video_suffix}"
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    contact = ["--contact", "mesh"] if video_suffix == ".gif" else []  # both pictures: the default is involute
    proc = subprocess.run([sys.executable, "-m", "cli", "render", "--out", str(out), "--video",
                           str(video), "--video-duration", "0.002", *contact], env=env, capture_output=True,
                          text=True, timeout=300)
    if proc.returncode != 0 and "OpenGL" in proc.stderr:  # pragma: no cover - a machine without offscreen GL
        pytest.skip(f"no offscreen OpenGL context: {proc.stderr[-300:]}")
    assert proc.returncode == 0, proc.stderr[-2000:]
    import matplotlib.pyplot as plt

    image = plt.imread(out)
    assert image.shape[0] > 100 and image.std() > 0.02
    assert video.stat().st_size > 1000


def test_contact_damping_follows_the_design_damping_model(design):
    """The contact damping is the design's mesh damping shared like the stiffness, from its damping model:
    with ``damping_model = "ratio"`` Eq. 14 (reducer.mesh), not the table value (set absurd here)."""
    import dataclasses

    from mbsim import builder as b
    from reducer.mesh import mesh_damping

    ratio = dataclasses.replace(design, mesh=dataclasses.replace(design.mesh, damping_model="ratio",
                                                                 damping_N_s_per_m=1.0))
    c = b.default_contact(ratio).damping_N_s_per_m
    assert c == pytest.approx(mesh_damping(ratio, model="ratio") / b.ASSUMED_CONTACTS, rel=1e-12)
    assert c * b.ASSUMED_CONTACTS > 100.0  # Eq. 14 gives kN s/m for this design, far from the 1 N s/m table value
    table = b.default_contact(design)
    assert table.damping_N_s_per_m == pytest.approx(design.mesh.damping_N_s_per_m / b.ASSUMED_CONTACTS, rel=1e-12)


@pytest.mark.parametrize("contact_model", ["mesh", "planar"])
def test_physics_only_model_has_no_drawing_geoms_and_the_same_dynamics(design, contact_model):
    """``BuildOptions(drawing=False)``: no geom that only draws (the planar contact's model has no geom at all;
    the mesh contact's only its collision prisms and the pair slots' dummy spheres), the drawing model has the
    visual gears; 40 loaded records of each give the same states within 1e-12 (measured: identical)."""
    case = short_case(design, duration=0.004)
    contact = calibrate.contact_for(design, builder.model_case(design), options=calibrate.calibration_options("mesh"))
    protos = {}
    for drawing in (False, True):
        opts = BuildOptions(contact=contact, contact_model=contact_model, drawing=drawing)
        protos[drawing] = Prototype(design, case, options=opts, prune=True)
    physics, drawn = protos[False].model, protos[True].model
    groups = {int(g) for g in physics.geom_group}
    if contact_model == "planar":
        assert physics.ngeom == 0
    else:
        assert groups <= {builder.COLLISION_GROUP, 4}  # collision prisms, pair dummies (group 4)
    assert drawn.geom("output_gear").id >= 0 and drawn.ngeom > physics.ngeom
    assert not any(physics.mesh(k).name.endswith("_visual") for k in range(physics.nmesh))
    for proto in protos.values():
        proto.begin()
        for _ in range(40):
            proto.advance(5)
    a, b = protos[False].data, protos[True].data
    np.testing.assert_allclose(a.qpos, b.qpos, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(a.qvel, b.qvel, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("contact_model", ["involute", "planar"])
def test_a_body_force_contact_model_skips_the_constraint_stage_and_steps_the_same(design, contact_model):
    """The body-force contacts' models have no constraint row (no tooth geoms, no equality, no limit), so the
    builder disables MuJoCo's constraint stage; the run is the same to the bit with the stage on."""
    from mbsim.run import prototype_for_run

    case = builder.model_case(design).with_changes(duration_s=0.02, ramp_time_s=0.01)
    contact = (calibrate.contact_for(design, case, options=calibrate.calibration_options(contact_model))
               if contact_model == "planar" else None)
    rows = []
    for stage_on in (False, True):
        proto = prototype_for_run(design, case, contact_model=contact_model, contact=contact)
        m = proto.model
        assert m.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
        if stage_on:
            m.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
        proto.begin()
        proto.forward()
        out, times = np.zeros((200, proto.layout.width)), np.zeros(200)
        assert proto.advance_records(out, times, 1, 200, proto.record_plan(2, 1.0)) == 200
        assert proto.data.nefc == 0
        rows.append(out)
    np.testing.assert_array_equal(rows[0], rows[1])

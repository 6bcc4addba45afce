"""The shaker test (issue 21, docs/shaker.md): base excitation in both solvers against closed forms, the random
response at a low level with load against the linear prediction, the rattle statistics' bookkeeping.

Short records (0.1-0.3 s after a 0.02 s ramp); the long records are the measured rows of docs/shaker.md."""

from __future__ import annotations

import math

import numpy as np
import pytest

from comparison import shaker
from reducer import asd
from reducer.design import DEFAULT_DESIGN, load_design

RAMP_S = 0.02


@pytest.fixture(scope="module")
def design():
    return load_design(DEFAULT_DESIGN)


def _case(design, torque=1100.0):
    return design.case("paper").with_changes(ramp_time_s=RAMP_S, load_torque_N_m=torque)


def _total_mass(design):
    from lumped import model

    p = model.build_params(design, design.case("paper"))
    return p.m_w + p.n_plates * p.m_p


@pytest.mark.parametrize("solver", shaker.SOLVERS)
def test_constant_base_acceleration_loads_the_bearings_with_the_whole_mass(design, solver):
    """A constant a_b: the bearings (the only supports) carry the reducer's whole mass times a_b, Newton's law
    for the whole body, whatever the stiffnesses; measured as the change of the mean total bearing force."""
    case, a = _case(design), 100.0
    mean = {}
    for motion in (None, ("constant", a)):
        seg = shaker.Segment(solver=solver, drive=None, first_sample=0, record_s=0.1, settle_s=0.03, motion=motion)
        mean[motion is None] = shaker.run_segment(design, case, seg).mean_bearing_force()
    change = mean[False] - mean[True]
    expected = _total_mass(design) * a  # 7.0 kg x 100 m/s^2 = 700 N along x
    assert change[0] == pytest.approx(expected, rel=0.01)
    assert abs(change[1]) < 0.01 * expected


@pytest.mark.parametrize("solver", shaker.SOLVERS)
def test_low_frequency_base_motion_is_transmitted_one_to_one(design, solver):
    """A harmonic a_b at 40 Hz, 20 times below the first translational mode (~2 kHz): every body follows the
    housing, transmissibility 1 (1 + (f/f_n)^2 = 1.0004 for a single mode; a wrong sign of -m a_b gives 2 or 0)."""
    seg = shaker.Segment(solver=solver, drive=None, first_sample=0, record_s=0.1, settle_s=0.03,
                         motion=("harmonic", 20.0, 40.0), axis="y", background=True)
    rec = shaker.run_segment(design, _case(design), seg)
    n = design.layout.n_plates
    transmissibility = np.sqrt(rec.random_sq[: 1 + n] / rec.drive_sq)
    assert transmissibility == pytest.approx(np.ones(1 + n), abs=0.01)


def test_low_level_random_response_with_load_matches_the_linear_prediction(design):
    """-20 dB of the workmanship profile under 1100 N m (the teeth never separate): the response grms of both
    solvers against H S H^H of the linearised lumped model within 10% (issue 21). The accelerations against the
    prediction of the design's (Table-2) mesh; the mesh force of each solver against the prediction with its own
    mesh stiffness: the lumped run's Table-2 k_m (3.59e8 N/m), MuJoCo's involute contact against the mean
    stiffness of the tooth-pair model it shares with the lumped LTCA mesh (5.51e8 N/m; docs/shaker.md)."""
    drive = asd.Drive(asd.workmanship(), level_db=-20.0, seed=3)
    case = _case(design)
    recs = {s: shaker.run_segment(design, case, shaker.segments(s, drive, 0.25, background=True)[0])
            for s in shaker.SOLVERS}
    out = shaker.summarise(design, case, drive, recs)
    n = design.layout.n_plates
    for s in shaker.SOLVERS:
        assert out["separation_fraction"][s] == [0.0] * n
        got = out["solvers"][s]["random_response_grms"]
        for c in ["W", *[f"n{i + 1}" for i in range(n)]]:
            assert got[c] == pytest.approx(out["linear_grms"][c], rel=shaker.LINEAR_RTOL), (s, c)
    # the mesh force: the plates' mean square (a record shorter than a crank revolution sees each plate's line of
    # action at a part of the angles the prediction averages over; the three plates together see three phases)
    mesh = [f"mesh_n{i + 1}" for i in range(n)]
    f = np.array(out["frequency_hz"])
    table = drive.scaled_table()
    ltca = shaker.linear_prediction(design, case, table, "x", f, stiffness_model="ltca")
    expected = {"lumped": out["linear_grms"]["mesh_n1"],
                "mbsim": float(asd.band_rms(f, ltca, table.f_min, table.f_max)[1 + n])}
    assert expected["mbsim"] > 1.15 * expected["lumped"]  # the two stiffnesses give distinguishable predictions
    for s in shaker.SOLVERS:
        got = out["solvers"][s]["random_response_grms"]
        mean_sq = np.mean([got[c] ** 2 for c in mesh])
        assert math.sqrt(mean_sq) == pytest.approx(expected[s], rel=shaker.LINEAR_RTOL), s


def test_recorder_counts_separation_back_flank_and_peaks():
    """Synthetic records: plate 1 out of contact 3 records of 10 in two losses, plate 2 on its back flank for 4."""
    rec = shaker.Recorder(1000.0, 8, 2)
    n = 10
    ch = np.zeros((n, 5))
    ch[:, 3] = 100.0
    ch[:, 4] = 50.0
    ch[2:6, 4] = -80.0
    active = np.ones((n, 2))
    active[[1, 2, 7], 0] = 0
    rec.feed(ch[:5], active[:5], np.zeros(5))
    rec.feed(ch[5:], active[5:], np.zeros(5))  # two chunks: a loss across the seam counts once
    r = rec.rattle()
    assert r["separation_fraction"] == [0.3, 0.0]
    assert r["separations"] == [2, 0]
    assert r["back_flank_fraction"] == [0.0, 0.4]
    assert r["impact_force_peak_N"] == [100.0, 80.0]


def test_segments_follow_each_other_in_one_drive():
    drive = asd.Drive(asd.workmanship(), seed=1)
    segs = shaker.segments("lumped", drive, 0.5, segment_s=0.2)
    h = 1.0 / drive.sample_rate_hz
    assert [s.first_sample for s in segs] == [0, 5000, 10000]
    assert sum(round(s.record_s / h) for s in segs) == 12500
    assert math.isclose(segs[-1].record_s, 0.1)


def test_no_load_rattle_agrees_between_the_solvers_and_under_half_the_timestep(design):
    """No load, the full workmanship level: the teeth rattle (the tooth-pair model's exact gaps open). Separation
    and back-flank fractions within 0.02 and impact peaks within 10% (issue 21): each solver at dt against dt/2,
    and the lumped tooth-pair mesh against MuJoCo's involute contact. A 0.1 s record (the measured 1 s rows are in
    docs/shaker.md)."""
    drive = asd.Drive(asd.workmanship(), seed=4)
    case = _case(design, torque=0.0)
    stats = {}
    for solver, steps in (("lumped", (2e-5, 1e-5)), ("mbsim", (2e-5, 1e-5))):
        for dt in steps:
            seg = shaker.segments(solver, drive, 0.1, settle_s=0.03, timestep=dt,
                                  options={"stiffness_model": "ltca"} if solver == "lumped" else {})[0]
            rec = shaker.run_segment(design, case, seg)
            assert rec.info["timestep_s"] == pytest.approx(dt)
            stats[solver, dt] = rec.rattle()
    ref = stats["mbsim", 1e-5]
    assert min(ref["separation_fraction"]) > 0.05  # the regime is rattle, not a loaded mesh
    assert min(ref["back_flank_fraction"]) > 0.05
    for key in stats:
        for name in ("separation_fraction", "back_flank_fraction"):
            np.testing.assert_allclose(stats[key][name], ref[name], atol=shaker.RATTLE_SEPARATION_ATOL,
                                       err_msg=str(key))
        np.testing.assert_allclose(stats[key]["impact_force_peak_N"], ref["impact_force_peak_N"],
                                   rtol=shaker.RATTLE_PEAK_RTOL, err_msg=str(key))

"""ASD tables, the synthesised drive and the controller's check (issue 21, docs/shaker.md)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from reducer import asd
from reducer.errors import DesignError

FS = asd.DEFAULT_SAMPLE_RATE_HZ


def test_workmanship_profile_is_nasa_std_7001a():
    """NASA-STD-7001A's minimum workmanship level: breakpoints, +-3 dB/octave slopes and its 6.8 grms (the
    standard's rounded value; the exact log-log integral is 6.78)."""
    t = asd.workmanship()
    assert t.frequency_hz == (20.0, 80.0, 500.0, 2000.0)
    assert t.slopes_db_per_octave() == pytest.approx([3.01, 0.0, -3.01], abs=0.01)
    assert t.grms() == pytest.approx(6.8, abs=0.05)


def test_table_integral_is_exact_for_power_law_segments():
    """The log-log integral against a fine trapezoid of the interpolated table (1e-5)."""
    t = asd.ASDTable((10.0, 35.0, 700.0, 2000.0), (0.002, 0.05, 0.05, 0.003))
    f = np.geomspace(10.0, 2000.0, 200001)
    assert t.power() == pytest.approx(np.trapezoid(t.at(f), f), rel=1e-5)
    assert t.scaled(-6.0).grms() == pytest.approx(t.grms() * 10 ** (-6 / 20), rel=1e-12)


@pytest.mark.parametrize("seed", [0, 7])
def test_drive_passes_the_controller_check(seed):
    """16 s of drive: Welch PSD within +-1.5 dB of the table in every resolved 1/6-octave band, grms within 3%."""
    table = asd.workmanship()
    drive = asd.Drive(table, seed=seed)
    x = drive.samples(0, int(16 * FS))
    check = asd.controller_check(x, FS, table)
    assert check["pass"], check["worst_band_deviation_db"]
    assert len(check["bands"]) >= 35  # 20-2000 Hz: 40 bands of which the lowest edges hold too few lines
    assert abs(check["grms_relative_error"]) <= asd.GRMS_TOLERANCE
    assert check["worst_band_deviation_db"] <= asd.TOLERANCE_DB


def test_controller_check_fails_a_drive_off_the_table():
    """The check can fail: the drive of a table with one band raised 3 dB, judged against the original table."""
    table = asd.workmanship()
    raised = asd.ASDTable((20.0, 80.0, 200.0, 201.0, 300.0, 301.0, 500.0, 2000.0),
                          (0.01, 0.04, 0.04, 0.08, 0.08, 0.04, 0.04, 0.01))
    x = asd.Drive(raised, seed=1).samples(0, int(16 * FS))
    check = asd.controller_check(x, FS, table)
    assert not check["pass"]
    assert check["worst_band_deviation_db"] > asd.TOLERANCE_DB


def test_drive_is_gaussian_and_the_same_in_pieces():
    drive = asd.Drive(asd.workmanship(), level_db=-3.0, seed=2)
    whole = drive.samples(0, 120000)
    pieces = np.concatenate([drive.samples(0, 33333), drive.samples(33333, 90001), drive.samples(90001, 120000)])
    np.testing.assert_array_equal(whole, pieces)
    z = whole / whole.std()
    assert abs(np.mean(z**4) - 3.0) < 0.15  # kurtosis of a Gaussian
    assert whole.std() == pytest.approx(drive.rms_m_per_s2, rel=0.03)


def test_streamed_welch_equals_scipy_and_merges():
    rng = np.random.default_rng(5)
    x = rng.standard_normal((20000, 2))
    acc = asd.WelchAccumulator(1000.0, 256, 2)
    for chunk in np.array_split(x, 13):
        acc.feed(chunk)
    f, p = acc.psd()
    f2, p2 = scipy.signal.welch(x, 1000.0, nperseg=256, axis=0)
    np.testing.assert_allclose(f, f2)
    np.testing.assert_allclose(p, p2, rtol=1e-10)
    a, b = asd.WelchAccumulator(1000.0, 256, 2), asd.WelchAccumulator(1000.0, 256, 2)
    a.feed(x[:10000])
    b.feed(x[10000:])
    a.merge(b)
    ref = asd.WelchAccumulator(1000.0, 256, 2)
    ref.feed(x[:10000])
    ref2 = asd.WelchAccumulator(1000.0, 256, 2)
    ref2.feed(x[10000:])
    np.testing.assert_allclose(a.sum, ref.sum + ref2.sum)


def test_bad_tables_are_refused_naming_the_value(tmp_path):
    with pytest.raises(DesignError, match="frequency 10 Hz .* does not exceed"):
        asd.ASDTable((20.0, 10.0), (0.01, 0.01))
    with pytest.raises(DesignError, match="ASD 0.0"):
        asd.ASDTable((20.0, 30.0), (0.01, 0.0))
    path = tmp_path / "t.csv"
    path.write_text("f,asd\n20,0.01\n2000,x\n")
    with pytest.raises(DesignError, match="is not two numbers"):
        asd.read_asd_csv(path)
    path.write_text("# a table\nfrequency_hz,asd_g2_per_hz\n20,0.01\n80,0.04\n500,0.04\n2000,0.01\n")
    assert asd.read_asd_csv(path).grms() == pytest.approx(asd.workmanship().grms())

"""Quantities with units at the edge: parsed into SI, refused with the field named."""

from __future__ import annotations

import math

import pytest

from reducer.errors import DesignError
from reducer.units import parse_positive_list, parse_quantity, rad_per_s_to_rpm, rpm_to_rad_per_s


@pytest.mark.parametrize(
    ("text", "dim", "si"),
    [
        ("2 mm", "length", 2e-3),
        ("107mm", "length", 0.107),
        ("3 um", "length", 3e-6),
        ("4.4e8 N/m", "stiffness", 4.4e8),
        ("2.3e5 N s/m", "damping", 2.3e5),
        ("0.006 kg m^2", "inertia", 0.006),
        ("20 deg", "angle", math.pi / 9),
        ("360 rpm", "angular_speed", 12 * math.pi),
        ("1100 N m", "torque", 1100.0),
        ("206 GPa", "pressure", 206e9),
        ("-0.5 s", "time", -0.5),
    ],
)
def test_parse(text, dim, si):
    assert parse_quantity("f", text, dim) == pytest.approx(si, rel=1e-15)


@pytest.mark.parametrize(
    ("value", "fragment"),
    [(2, "expected a string"), ("2", "not a length unit"), ("2 furlongs", "furlongs"), ("mm", "cannot read"),
     (True, "expected a string"), ("1e999 mm", "finite")],
)
def test_refused(value, fragment):
    with pytest.raises(DesignError, match=f"field.x.*{fragment}|{fragment}"):
        parse_quantity("field.x", value, "length")


def test_rpm_round_trip():
    assert rad_per_s_to_rpm(rpm_to_rad_per_s(164.75)) == pytest.approx(164.75, rel=1e-15)


def test_positive_list_reads_numbers_and_refuses_the_rest():
    """One parser for the command lines' torque lists (threering ltca, python -m fe ltca): the values in order;
    an empty item, a word, zero, a negative or a non-finite value refused with the text and the unit named."""
    assert parse_positive_list("275, 550,1100", "N m") == [275.0, 550.0, 1100.0]
    for text, words in (("1100,,550", "empty item"), (",1100", "empty item"), ("11OO", "not a comma-separated"),
                        ("0", "> 0"), ("-5,10", "> 0"), ("inf", "> 0"), ("nan", "> 0")):
        with pytest.raises(ValueError, match=words) as info:
            parse_positive_list(text, "N m")
        assert repr(text) in str(info.value) and "N m" in str(info.value)

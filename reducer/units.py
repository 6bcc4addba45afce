"""Parsing of quantities with units at the user's edge (design files, command line).

Inside the suite every quantity is SI (m, kg, s, N, rad). Design files write dimensional values as
strings such as ``"2 mm"``, ``"4.4e8 N/m"`` or ``"164.75 rpm"``; :func:`parse_quantity` turns them
into SI floats for one expected dimension and refuses anything else with a message naming the
field, the value and the units allowed.
"""

from __future__ import annotations

import math
import re

from reducer.errors import DesignError

# dimension -> {unit spelling: factor to SI}
UNITS: dict[str, dict[str, float]] = {
    "length": {"m": 1.0, "mm": 1e-3, "um": 1e-6, "µm": 1e-6, "cm": 1e-2},
    "mass": {"kg": 1.0, "g": 1e-3},
    "inertia": {"kg m^2": 1.0, "kg*m^2": 1.0, "kg m2": 1.0, "g mm^2": 1e-9, "kg mm^2": 1e-6},
    "stiffness": {"N/m": 1.0, "N/mm": 1e3, "N/um": 1e6},
    "damping": {"N s/m": 1.0, "N*s/m": 1.0, "Ns/m": 1.0},
    "angle": {"rad": 1.0, "deg": math.pi / 180.0},
    "angular_speed": {"rad/s": 1.0, "rpm": 2.0 * math.pi / 60.0, "r/min": 2.0 * math.pi / 60.0},
    "torque": {"N m": 1.0, "N*m": 1.0, "Nm": 1.0},
    "time": {"s": 1.0, "ms": 1e-3},
    "pressure": {"Pa": 1.0, "MPa": 1e6, "GPa": 1e9},
    "acceleration": {"m/s^2": 1.0},
    "density": {"kg/m^3": 1.0},
}

_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_QUANTITY = re.compile(rf"^\s*({_NUMBER})\s*(.*?)\s*$")


def parse_quantity(field: str, value: object, dimension: str) -> float:
    """Return ``value`` (a string ``"<number> <unit>"``) in SI units of ``dimension``.

    Raises :class:`DesignError` naming ``field`` when the value is not a string with a number and
    one of the units of ``UNITS[dimension]``.
    """
    allowed = UNITS[dimension]
    spelled = ", ".join(f"'{u}'" for u in allowed)
    if isinstance(value, bool) or not isinstance(value, str):
        raise DesignError(
            f"{field}: got {value!r} ({type(value).__name__}); expected a string '<number> <unit>' "
            f"with a {dimension} unit, one of {spelled}"
        )
    match = _QUANTITY.match(value)
    if match is None:
        raise DesignError(f"{field}: cannot read {value!r} as '<number> <unit>' (units: {spelled})")
    number, unit = match.groups()
    unit = re.sub(r"\s+", " ", unit)
    if unit not in allowed:
        raise DesignError(f"{field}: unit {unit!r} in {value!r} is not a {dimension} unit; allowed: {spelled}")
    result = float(number) * allowed[unit]
    if not math.isfinite(result):
        raise DesignError(f"{field}: {value!r} is not a finite number")
    return result


def rpm_to_rad_per_s(rpm: float) -> float:
    """Revolutions per minute to rad/s (user's edge only)."""
    return rpm * 2.0 * math.pi / 60.0


def rad_per_s_to_rpm(omega: float) -> float:
    """rad/s to revolutions per minute (user's edge only)."""
    return omega * 60.0 / (2.0 * math.pi)


def parse_positive_list(text: str, unit: str) -> list[float]:
    """The comma-separated finite numbers > 0 in ``text`` (a command-line list such as ``"550,1100"``, in ``unit``).

    Raises ValueError naming the text and what is allowed: an empty item (``"1100,,550"``) is a typo, not nothing."""
    items = text.split(",")
    if any(not v.strip() for v in items):
        raise ValueError(f"{text!r} has an empty item; a comma-separated list of numbers ({unit}), e.g. 550,1100")
    try:
        values = [float(v) for v in items]
    except ValueError:
        raise ValueError(f"{text!r} is not a comma-separated list of numbers ({unit})") from None
    if any(not math.isfinite(v) or v <= 0 for v in values):
        raise ValueError(f"{text!r}: every value must be a finite number > 0 ({unit})")
    return values

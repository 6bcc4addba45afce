"""Kinematics of the double-crank three-ring reducer. Frames and signs: :mod:`reducer.frames`."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba.extending import register_jitable

from reducer.gears import InternalPair


def speed_ratio(design) -> float:
    """omega_output / omega_crank = -(z2 - z1) / z1."""
    z1, z2 = design.output_gear.teeth, design.plate_gear.teeth
    return -(z2 - z1) / z1


def crank_frequency_hz(omega_c: float) -> float:
    return omega_c / (2 * math.pi)


def mesh_frequency_hz(design, omega_c: float) -> float:
    """f_m = z2 omega_c / (2 pi)."""
    return design.plate_gear.teeth * omega_c / (2 * math.pi)


def crank_phase(i: int, n_plates: int) -> float:
    """Phase of plate i's eccentrics relative to plate 0: 2 pi i / N."""
    return 2 * math.pi * i / n_plates


def plate_crank_angle(theta_c, i: int, n_plates: int):
    """phi_i = theta_c + 2 pi i / N (scalar or array)."""
    return np.asarray(theta_c) + crank_phase(i, n_plates)


def plate_centre(design, theta_c, i: int) -> np.ndarray:
    """Nominal centre of plate i, world frame: a_w (cos phi_i, sin phi_i); shape (..., 2)."""
    a_w = InternalPair.from_design(design).centre_distance
    phi = plate_crank_angle(theta_c, i, design.layout.n_plates)
    return np.stack([a_w * np.cos(phi), a_w * np.sin(phi)], axis=-1)


def crank_axes(design) -> dict[str, np.ndarray]:
    """World (x, y) of the crankshaft axes: input at (+l_b, 0), support at (-l_b, 0)."""
    lb = design.layout.bearing_offset_m
    return {"input": np.array([lb, 0.0]), "support": np.array([-lb, 0.0])}


def bearing_holes(design, theta_c, i: int) -> dict[str, np.ndarray]:
    """Nominal centres of plate i's bearing holes (= crank pins), world frame, shape (..., 2)."""
    centre = plate_centre(design, theta_c, i)
    lb = design.layout.bearing_offset_m
    offset = np.array([lb, 0.0])
    return {"input": centre + offset, "support": centre - offset}


def nominal_output_angle(design, theta_c):
    """theta_w = speed_ratio * theta_c (zero when the crank angle is zero)."""
    return speed_ratio(design) * np.asarray(theta_c)


def plate_tooth_turn(design, i: int) -> float:
    """Angle gamma_i (rad) by which plate i's teeth are turned relative to its bearing holes.

    gamma_i = frac((z2 - z1) (i / N + 1/2) + 1/2) 2 pi / z2 (see reducer.frames, "Tooth indexing"): the
    half-pitch term puts a tooth space of W opposite a plate tooth at the pitch point (it vanishes for odd
    z2 - z1, e.g. 64 - 63; for an even tooth difference the plate's teeth are turned by half a pitch).
    """
    z1, z2, n = design.output_gear.teeth, design.plate_gear.teeth, design.layout.n_plates
    dz = z2 - z1
    fraction = ((dz * (2 * i + n) + n) % (2 * n)) / (2 * n)
    return fraction * 2 * math.pi / z2


def mesh_phase(design, theta_c, i: int):
    """Mesh-cycle phase (rad, in [0, 2 pi)) of plate i: z2 theta_c + z1 2 pi i / N (mod 2 pi)."""
    z1, z2, n = design.output_gear.teeth, design.plate_gear.teeth, design.layout.n_plates
    return np.mod(z2 * np.asarray(theta_c) + z1 * 2 * math.pi * i / n, 2 * math.pi)


@dataclass(frozen=True)
class LineOfAction:
    """Line of action of plate i's mesh at one crank angle (world frame, metres).

    ``normal`` is the unit direction of the contact force on the output gear; ``n1`` and ``pitch_point``
    are points on the line; ``arm_output`` = -r_b1 and ``arm_plate`` = -r_b2 are the moment arms
    (force on the output is ``+F normal``, on the plate ``-F normal``).
    """

    psi: float
    beta: float
    normal: np.ndarray
    n1: np.ndarray
    pitch_point: np.ndarray
    arm_output: float
    arm_plate: float


def line_of_action(design, theta_c: float, i: int) -> LineOfAction:
    pair = InternalPair.from_design(design)
    phi = float(plate_crank_angle(theta_c, i, design.layout.n_plates))
    psi = phi + math.pi
    beta = psi - pair.working_pressure_angle
    normal = np.array([math.sin(beta), -math.cos(beta)])
    n1 = pair.base_radius1 * np.array([math.cos(beta), math.sin(beta)])
    pitch = pair.working_pitch_radius1 * np.array([math.cos(psi), math.sin(psi)])
    return LineOfAction(psi, beta, normal, n1, pitch, -pair.base_radius1, -pair.base_radius2)


def mesh_normals(design, theta_c) -> np.ndarray:
    """Unit force directions on the output for all plates; theta_c shape (n,) -> (n, N, 2)."""
    pair = InternalPair.from_design(design)
    n = design.layout.n_plates
    theta_c = np.atleast_1d(np.asarray(theta_c, dtype=float))
    phases = np.array([crank_phase(i, n) for i in range(n)])
    beta = theta_c[:, None] + phases[None, :] + math.pi - pair.working_pressure_angle
    return np.stack([np.sin(beta), -np.cos(beta)], axis=-1)


def step_ramp(t, ramp_time: float):
    """Smooth ramp from 0 to 1 over [0, ramp_time] like ADAMS STEP: 3 u^2 - 2 u^3, u = t / ramp_time.

    Returns 1 everywhere when ``ramp_time`` is 0. Scalar or array.
    """
    t = np.asarray(t, dtype=float)
    if ramp_time <= 0:
        out = np.ones_like(t)
    else:
        u = np.clip(t / ramp_time, 0.0, 1.0)
        out = u * u * (3.0 - 2.0 * u)
    return float(out) if out.ndim == 0 else out


@register_jitable
def step_ramp_jit(t: float, ramp_time: float) -> float:
    """:func:`step_ramp` of a scalar ``t``, callable from compiled (numba) code: the same arithmetic, so the same
    bits (tests/reducer/test_kinematics.py); a compiled records loop sets the drive with it
    (:func:`mbsim.measures.set_drive`)."""
    if ramp_time <= 0:
        return 1.0
    u = min(max(t / ramp_time, 0.0), 1.0)
    return u * u * (3.0 - 2.0 * u)


def step_ramp_rate(t, ramp_time: float):
    """d/dt of :func:`step_ramp`: 6 u (1 - u) / ramp_time inside the ramp, 0 outside."""
    t = np.asarray(t, dtype=float)
    if ramp_time <= 0:
        out = np.zeros_like(t)
    else:
        u = np.clip(t / ramp_time, 0.0, 1.0)
        out = 6.0 * u * (1.0 - u) / ramp_time
    return float(out) if out.ndim == 0 else out


def step_ramp_integral(t, ramp_time: float):
    """Integral of :func:`step_ramp` from 0 to t: T (u^3 - u^4 / 2) inside, t - T / 2 after.

    The crank angle under a ramped speed omega is ``omega * step_ramp_integral(t, T)``.
    """
    t = np.asarray(t, dtype=float)
    if ramp_time <= 0:
        out = t.copy()
    else:
        u = np.clip(t / ramp_time, 0.0, 1.0)
        out = np.where(t <= ramp_time, ramp_time * (u**3 - u**4 / 2.0), t - ramp_time / 2.0)
    return float(out) if out.ndim == 0 else out

"""Tooth-pair compliance: potential-energy method on the actual tooth, fillet foundation, contact term.

Tooth (each gear; Yang and Lin 1987, Tian 2004, Chaari et al. 2009; here on the exact profile)
    A tooth is a cantilever of face width ``b`` along its centre line, clamped at the chord between its two
    root-fillet ends on the root circle (``xi = 0``), of half thickness ``y(xi)`` read off the tooth outline of
    :mod:`reducer.profiles` (root fillet and involute; the profile shift and tip shortening enter there). A unit
    force with components ``f_b`` across and ``f_a`` along the centre line, at ``(xi_p, y_p)`` in the tooth
    frame, stores the energy of bending ``M^2 / (2 E I)``, shear ``1.2 f_b^2 / (2 G A)`` and axial compression
    ``f_a^2 / (2 E A)`` with ``M(xi) = (xi_p - xi) f_b - y_p f_a``, ``I = b (2 y)^3 / 12``, ``A = 2 b y``,
    ``G = E / (2 (1 + nu))``, integrated from the root to ``xi_p``. The compliance along the force is twice that
    energy. The integrals ``int xi^n / I`` (n = 0, 1, 2) and ``int 1 / A`` are tabulated cumulatively once per
    gear, so a contact costs a few interpolations (:func:`tooth_compliance`). Plane stress (``E``, not
    ``E / (1 - nu^2)``): the face width (8 mm) is only 2-3 tooth thicknesses (docs/ltca.md).

Fillet foundation (Sainsot, Velex and Duverger 2004, J. Mech. Des. 126(4), 748-752)
    ``delta_f = cos^2(alpha_m) / (E b) [L* (u_f / S_f)^2 + M* (u_f / S_f) + P* (1 + Q* tan^2(alpha_m))]``, with
    ``alpha_m`` the angle of the force to the normal of the centre line, ``u_f`` the distance from the root
    circle to the point where the force's line crosses the centre line, ``S_f = 2 r_f theta_f`` the root
    thickness, ``theta_f`` the tooth's half angle on the root circle, and each of ``L*, M*, P*, Q*`` the fit
    ``A / theta_f^2 + B h^2 + C h / theta_f + D / theta_f + E h + F`` in ``h = h_fi`` (coefficients below, from
    the paper's table). External gear: ``h_fi = r_f / r_body`` (``body_radius`` = the bore). The fit was made for
    external gear bodies; for the ring plate we take the mirror ratio ``h_fi = r_body / r_f`` (``body_radius`` =
    the outer extent of the ring body), an extrapolation stated in docs/ltca.md.

Contact
    The load-independent line-contact compliance ``4 (1 - nu^2) / (pi E b)`` of the potential-energy literature
    (Yang and Lin 1987). The internal pair is near-conformal: its relative radius of curvature
    ``rho_1 rho_2 / (rho_2 - rho_1)`` is metres (``rho_2 - rho_1 = a_w sin(alpha_w)`` is about 1 mm), so a Hertzian
    half width at the operating load exceeds the tooth height and Hertz's half-space formula (and Weber's
    logarithmic approach built on it) does not apply; docs/ltca.md gives the numbers.

Pair
    ``lambda = lambda_1 + lambda_2 + lambda_f1 + lambda_f2 + lambda_h`` along the contact force, for any contact
    point and direction (flank to flank on the line of action, or a tip edge off it).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba.extending import register_jitable

from reducer import profiles
from reducer.errors import DesignError
from reducer.gears import GearGeometry

# Sainsot et al. (2004), Table 1: rows A..F for L*, M*, P*, Q*
SAINSOT_COEFFICIENTS = np.array([
    # L*          M*           P*           Q*
    [-5.574e-5, 60.111e-5, -50.952e-5, -6.2042e-5],  # A / theta_f^2
    [-1.9986e-3, 28.100e-3, 185.50e-3, 9.0889e-3],  # B h^2
    [-2.3015e-4, -83.431e-4, 0.0538e-4, -4.0964e-4],  # C h / theta_f
    [4.7702e-3, -9.9256e-3, 53.300e-3, 7.8297e-3],  # D / theta_f
    [0.0271, 0.1624, 0.2895, -0.1472],  # E h
    [6.8045, 0.9086, 0.9236, 0.6904],  # F
])
SHEAR_FACTOR = 1.2  # rectangular section


class ToothBeam(NamedTuple):
    """Cumulative section integrals of one gear's tooth and its root data (SI; numba-compatible)."""

    internal: int  # 1 for the ring's tooth (centre line pointing to the gear centre)
    x_root: float  # centre-line coordinate (gear frame, from the gear centre) of the root chord, m
    xi: np.ndarray  # (n,) distance from the root chord along the centre line, m
    k0: np.ndarray  # (n,) int_0^xi 1 / I, 1/m^3
    k1: np.ndarray  # int xi / I
    k2: np.ndarray  # int xi^2 / I
    a0: np.ndarray  # int 1 / A, 1/m
    r_f: float  # root radius, m
    theta_f: float  # half angle of the tooth on the root circle, rad
    l_s: float  # Sainsot's L*, M*, P*, Q* for this tooth
    m_s: float
    p_s: float
    q_s: float


class PairCompliance(NamedTuple):
    """What a contact's compliance needs (SI; numba-compatible). Built by :func:`pair_compliance_model`."""

    beam1: ToothBeam
    beam2: ToothBeam
    youngs: float
    shear_modulus: float
    width: float  # face width carrying the pair (the smaller one), m
    contact: float  # the contact term, m/N
    foundation: int  # 1: include the fillet-foundation term


def _half_thickness_curve(spec, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(x, y) of the left flank and fillet of tooth 0 (gear frame), from the root chord to the tip, y > 0."""
    g = GearGeometry(spec)
    r_a, r_F = g.tip_diameter / 2, g.form_diameter / 2
    lo, hi = (r_a, r_F) if g.internal else (r_F, r_a)
    flank = profiles.flank_points(g, lo, hi, n, "left")  # increasing radius
    fillet = profiles.fillet_points(g, "left", n)  # form point -> root
    if g.internal:  # from the root (outside) inwards to the tip
        pts = np.concatenate([fillet[::-1], flank[::-1][1:]])
    else:
        pts = np.concatenate([fillet[::-1], flank[1:]])
    return pts[:, 0], pts[:, 1]


def sainsot_factors(theta_f: float, h_fi: float) -> tuple[float, float, float, float]:
    """(L*, M*, P*, Q*) of Sainsot et al. (2004) at root half angle ``theta_f`` (rad) and ratio ``h_fi``."""
    v = np.array([1 / theta_f**2, h_fi**2, h_fi / theta_f, 1 / theta_f, h_fi, 1.0])
    out = v @ SAINSOT_COEFFICIENTS
    return float(out[0]), float(out[1]), float(out[2]), float(out[3])


def tooth_beam(spec, *, n: int = 400) -> ToothBeam:
    """Tabulate the tooth of ``spec`` (a GearSpec) for :func:`tooth_compliance`."""
    g = GearGeometry(spec)
    where = getattr(spec, "where", "gear")
    x, y = _half_thickness_curve(spec, n)
    sign = -1.0 if g.internal else 1.0
    # near the root circle the fillet runs almost along it, so its projection on the centre line is not monotone
    # for a few micrometres: the beam starts at the extreme projection (the chord there)
    start = int(np.argmin(sign * x))
    x, y = x[start:], y[start:]
    x_root = x[0]
    xi = sign * (x - x_root)
    if np.any(np.diff(xi) <= 0) or np.any(y <= 0):
        raise DesignError(f"{where}: the tooth outline is not a single-valued beam along its centre line")
    b = 1.0  # per unit width here; the width divides at evaluation
    inv_i = 12.0 / (b * (2.0 * y) ** 3)
    inv_a = 1.0 / (2.0 * b * y)

    def cumtrapz(f):
        return np.concatenate([[0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(xi))])

    r_f = g.root_diameter / 2
    theta_f = math.atan2(y[0], x[0])
    if spec.body_radius_m <= 0:
        raise DesignError(f"{where}.body_radius: not given (0); the LTCA's fillet-foundation term needs it "
                          "(the bore of an external gear, the outer extent of an internal gear's body)")
    h_fi = r_f / spec.body_radius_m if not g.internal else spec.body_radius_m / r_f
    if h_fi <= 1.0:
        raise DesignError(f"{where}.body_radius: {spec.body_radius_m * 1e3:g} mm is not allowed; must be "
                          f"{'below' if not g.internal else 'above'} the root radius {r_f * 1e3:.3f} mm")
    l_s, m_s, p_s, q_s = sainsot_factors(theta_f, h_fi)
    return ToothBeam(internal=int(g.internal), x_root=float(x_root), xi=np.ascontiguousarray(xi),
                     k0=cumtrapz(inv_i), k1=cumtrapz(xi * inv_i), k2=cumtrapz(xi * xi * inv_i), a0=cumtrapz(inv_a),
                     r_f=r_f, theta_f=theta_f, l_s=l_s, m_s=m_s, p_s=p_s, q_s=q_s)


def pair_compliance_model(design, *, n: int = 400, foundation: bool = True) -> PairCompliance:
    """The :class:`PairCompliance` of ``design`` (material, face widths, both teeth)."""
    E, nu = design.material.youngs_modulus_Pa, design.material.poisson_ratio
    b = min(design.output_gear.face_width_m, design.plate_gear.face_width_m)
    return PairCompliance(beam1=tooth_beam(design.output_gear, n=n), beam2=tooth_beam(design.plate_gear, n=n),
                          youngs=E, shear_modulus=E / (2.0 * (1.0 + nu)), width=b,
                          contact=contact_compliance(E, nu, b), foundation=int(foundation))


def contact_compliance(youngs: float, poisson: float, width: float) -> float:
    """Load-independent line-contact compliance 4 (1 - nu^2) / (pi E b), m/N (Yang and Lin 1987)."""
    return 4.0 * (1.0 - poisson * poisson) / (math.pi * youngs * width)


# _nrt=False: compiled without numba's reference counting (no allocation, no array returned; the caller owns
# every array for the call): 5x cheaper calls of these hot helpers (docs/reliability.md, docs/benchmarks.md)
@register_jitable(_nrt=False)
def _bracket(x, xs):
    """(lo, w): ``x`` lies at the fraction ``w`` between ``xs[lo]`` and ``xs[lo + 1]`` (clamped to the ends)."""
    n = xs.size
    if x <= xs[0]:
        return 0, 0.0
    if x >= xs[n - 1]:
        return n - 2, 1.0
    lo, hi = 0, n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if xs[mid] <= x:
            lo = mid
        else:
            hi = mid
    return lo, (x - xs[lo]) / (xs[hi] - xs[lo])


@register_jitable(_nrt=False)
def tooth_compliance(beam, youngs, shear, width, foundation, ox, oy, phi, px, py, fx, fy):
    """Compliance (m/N) along the unit force ``f`` on a tooth centred on polar angle ``phi`` of the gear at
    ``(ox, oy)``, at the world point ``p``: bending + shear + axial (+ Sainsot's foundation when ``foundation``)."""
    c, s = math.cos(phi), math.sin(phi)
    sg = -1.0 if beam.internal == 1 else 1.0
    uax, uay = sg * c, sg * s  # centre line, root -> tip
    upx, upy = -uay, uax  # z x u_ax
    rx, ry = px - ox, py - oy
    xi_p = rx * uax + ry * uay - sg * beam.x_root
    y_p = rx * upx + ry * upy
    fa = fx * uax + fy * uay
    fb = fx * upx + fy * upy
    xmax = beam.xi[beam.xi.size - 1]
    xq = min(max(xi_p, 0.0), xmax)
    lo, w = _bracket(xq, beam.xi)  # the four tables share the grid: one search
    k0 = (1.0 - w) * beam.k0[lo] + w * beam.k0[lo + 1]
    k1 = (1.0 - w) * beam.k1[lo] + w * beam.k1[lo + 1]
    k2 = (1.0 - w) * beam.k2[lo] + w * beam.k2[lo + 1]
    a0 = (1.0 - w) * beam.a0[lo] + w * beam.a0[lo + 1]
    m0 = xq * fb - y_p * fa
    lam = (m0 * m0 * k0 - 2.0 * m0 * fb * k1 + fb * fb * k2) / youngs
    lam += (1.2 * fb * fb / shear + fa * fa / youngs) * a0
    lam /= width
    if foundation == 1 and abs(fb) > 1e-12:
        # from the root circle, which crosses the centre line r_f (1 - cos theta_f) beyond the root chord: towards the
        # tip of an external tooth, away from the tip of an internal one
        u_f = xi_p - y_p * fa / fb - sg * beam.r_f * (1.0 - math.cos(beam.theta_f))
        s_f = 2.0 * beam.r_f * beam.theta_f
        t = u_f / s_f
        tan_a = fa / fb
        lam += fb * fb / (youngs * width) * (beam.l_s * t * t + beam.m_s * t
                                             + beam.p_s * (1.0 + beam.q_s * tan_a * tan_a))
    return lam


@register_jitable(_nrt=False)
def pair_compliance(pc, x1, y1, phi1, x2, y2, phi2, px, py, fx, fy):
    """Compliance (m/N) of one tooth pair along its contact force: ``f`` on W's tooth (angle ``phi1``), ``-f`` on
    the plate's (angle ``phi2``), at the point ``p`` (world)."""
    lam = pc.contact
    lam += tooth_compliance(pc.beam1, pc.youngs, pc.shear_modulus, pc.width, pc.foundation, x1, y1, phi1,
                            px, py, fx, fy)
    lam += tooth_compliance(pc.beam2, pc.youngs, pc.shear_modulus, pc.width, pc.foundation, x2, y2, phi2,
                            px, py, -fx, -fy)
    return lam


def iso6336_single_stiffness(design) -> dict:
    """ISO 6336-1:2006 method B single stiffness of the pair, ``c' = c'_th C_M C_R C_B cos(beta)`` (spur: 1).

    ``1 / c'_th = q' = C1 + C2 / z_n1 + C3 / z_n2 + C4 x1 + C5 x1 / z_n1 + C6 x2 + C7 x2 / z_n2 + C8 x1^2 +
    C9 x2^2`` (mm um / N). The formula is the standard's for external gears; for the internal gear ``z_n2 -> inf``
    (its terms in ``1 / z_n2`` vanish). ``C_M = 0.8`` (solid disc gears), ``C_R = 1`` (no rim), ``C_B`` the mean of
    the two gears' ``(1 + 0.5 (1.2 - h_fP / m)) (1 - 0.02 (20 deg - alpha))`` with ``h_fP / m = h_a* + c*``.
    Returns ``c_prime_N_per_mm_um`` and ``single_stiffness_N_per_m`` (times the pair's face width) and factors.
    """
    c = (0.04723, 0.15551, 0.25791, -0.00635, -0.11654, -0.00193, -0.24188, 0.00529, 0.00182)
    g1, g2 = design.output_gear, design.plate_gear
    x1, x2, z1 = g1.shift, g2.shift, g1.teeth
    q = c[0] + c[1] / z1 + c[3] * x1 + c[4] * x1 / z1 + c[5] * x2 + c[7] * x1**2 + c[8] * x2**2
    c_th = 1.0 / q
    alpha_deg = math.degrees(g1.pressure_angle_rad)
    c_b = 0.5 * sum((1 + 0.5 * (1.2 - (g.addendum_coefficient + g.clearance_coefficient)))
                    * (1 - 0.02 * (20.0 - alpha_deg)) for g in (g1, g2))
    c_prime = c_th * 0.8 * 1.0 * c_b
    b = min(g1.face_width_m, g2.face_width_m)
    return {"q_prime_mm_um_per_N": q, "c_th_N_per_mm_um": c_th, "C_M": 0.8, "C_R": 1.0, "C_B": c_b,
            "c_prime_N_per_mm_um": c_prime, "face_width_mm": b * 1e3,
            "single_stiffness_N_per_m": c_prime * b * 1e3 * 1e6}


# ---------------------------------------------------------------------------------------------------------------
# The FE-informed pair law (compliance_model = "fe"): tables computed by the caller (fe.pairlaw), handed as data
# ---------------------------------------------------------------------------------------------------------------

# the names (numba-free, for the command line's parsers): reducer.compliance_models
from reducer.compliance_models import (  # noqa: E402, F401 (re-exported)
    COMPLIANCE_MODELS,
    DEFAULT_COMPLIANCE_MODEL,
    check_compliance_model,
)


class FEPairLaw(NamedTuple):
    """The FE-informed tooth-pair law of one design (SI; numba-compatible). Built by :func:`fe_pair_law` from the
    arrays that ``fe.pairlaw`` computes; ``reducer`` never imports ``fe``.

    Positions: a contact of W's tooth ``j`` is at ``p = wrap(phi_j - psi) / pitch1`` (:func:`pair_position`: W
    pitches from the direction ``psi`` from the plate's gear centre to W's centre); all teeth of one pose share the
    fractional part of ``p``. Drive contacts load at ``p`` in about ``[-10, 0]``, coast ones at the mirror image
    ``-p`` (the pair is mirror-symmetric about the line of centres).

    * ``loads`` (n_f,) N and ``approach`` (n_p, n_f) m: the approach (minus the exact rigid gap of the contact at
      the pose) of one pair loaded alone, at the positions ``q = q0 + i dq`` (``q = side p``) and pair loads
      ``loads`` (FE contact of the pair on both FE bodies, everything else unloaded). Its inverse is the pair law
      ``F = Phi(q, approach)``: linear from zero to the first load, beyond the last with the last slope.
    * ``coupling`` (2, 2, n_phase, n_m, n_m) m/N: the approach of contact ``c`` per unit load at contact ``d`` of
      another tooth (the FE bodies' far field: rim, body torsion), ``[side row c, side row d, phase, m_c, m_d]``
      with ``p = m0 + m + phase / n_phase`` (side row 0 drive, 1 coast); zero on the diagonal (the pair law holds
      it).
    """

    q0: float
    dq: float
    loads: np.ndarray
    approach: np.ndarray
    m0: int
    n_phase: int
    coupling: np.ndarray


def fe_pair_law(data: dict) -> FEPairLaw:
    """The :class:`FEPairLaw` of the arrays ``data`` (``q0``, ``dq``, ``loads``, ``approach``, ``m0``, ``n_phase``,
    ``coupling``), checked: a bad table is refused with the name of the entry at fault."""
    try:
        loads = np.ascontiguousarray(data["loads"], dtype=float)
        approach = np.ascontiguousarray(data["approach"], dtype=float)
        coupling = np.ascontiguousarray(data["coupling"], dtype=float)
        q0, dq = float(data["q0"]), float(data["dq"])
        m0, n_phase = int(data["m0"]), int(data["n_phase"])
    except (KeyError, TypeError, ValueError) as exc:
        raise DesignError(f"compliance_model 'fe': the FE pair-law tables are incomplete ({exc!r})") from None
    if loads.ndim != 1 or loads.size < 2 or not np.all(np.diff(loads) > 0) or loads[0] <= 0:
        raise DesignError(f"FE pair law: loads {loads.tolist()} are not allowed; must be >= 2 increasing values > 0 N")
    if approach.ndim != 2 or approach.shape[1] != loads.size or approach.shape[0] < 2:
        raise DesignError(f"FE pair law: approach of shape {approach.shape} is not allowed; must be (n_p >= 2, "
                          f"{loads.size})")
    if not np.all(np.isfinite(approach)) or not np.all(np.diff(approach, axis=1) > 0) or np.any(approach[:, 0] <= 0):
        raise DesignError("FE pair law: approach must be finite, > 0 and increasing with the load at every position")
    if not (math.isfinite(dq) and dq > 0 and math.isfinite(q0)):
        raise DesignError(f"FE pair law: dq {dq!r} is not allowed; must be a finite number > 0")
    if n_phase < 2 or coupling.ndim != 5 or coupling.shape[:3] != (2, 2, n_phase) or \
            coupling.shape[3] != coupling.shape[4] or not np.all(np.isfinite(coupling)):
        raise DesignError(f"FE pair law: coupling of shape {coupling.shape} is not allowed; must be finite, "
                          f"(2, 2, {n_phase}, n_m, n_m)")
    return FEPairLaw(q0=q0, dq=dq, loads=loads, approach=approach, m0=m0, n_phase=n_phase, coupling=coupling)


@register_jitable(_nrt=False)
def pair_position(pitch1, th1, dev_j, j, x1, y1, x2, y2):
    """Position ``p`` (W pitches) of W's tooth ``j`` (W turned by ``th1``, its deviation ``dev_j`` rad) from the
    direction from the plate's gear centre ``(x2, y2)`` to W's centre ``(x1, y1)``, wrapped to ``(-z1/2, z1/2]``."""
    psi = math.atan2(y1 - y2, x1 - x2)
    a = th1 + j * pitch1 + dev_j - psi
    a = a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi))
    return a / pitch1


@register_jitable(_nrt=False)
def law_segment(law, i, delta):
    """The piece of the tabulated law's position row ``i`` that holds the approach ``delta``: ``(lo, hi, F, s, a,
    k)``, the load ``F + s (d - a)`` with the slope ``k`` for every ``d`` in the open interval ``(lo, hi)`` (its
    ends excluded: there the lookup may take the other branch). :func:`_law_row` is this piece at ``delta``; the
    involute LTCA (``reducer.ltca._fe_law_line_into``) keeps it as a line within a Newton solve."""
    ap = law.approach
    fl = law.loads
    n = fl.size
    if delta <= 0.0:
        return -np.inf, 0.0, 0.0, 0.0, 0.0, fl[0] / ap[i, 0]
    if delta <= ap[i, 0]:
        s = fl[0] / ap[i, 0]
        return 0.0, ap[i, 0], 0.0, s, 0.0, s
    if delta >= ap[i, n - 1]:
        s = (fl[n - 1] - fl[n - 2]) / (ap[i, n - 1] - ap[i, n - 2])
        return ap[i, n - 1], np.inf, fl[n - 1], s, ap[i, n - 1], s
    lo, hi = 0, n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if ap[i, mid] <= delta:
            lo = mid
        else:
            hi = mid
    s = (fl[hi] - fl[lo]) / (ap[i, hi] - ap[i, lo])
    return ap[i, lo], ap[i, hi], fl[lo], s, ap[i, lo], s


@register_jitable(_nrt=False)
def _law_row(law, i, delta):
    """(load, slope) of the tabulated pair law at position row ``i`` for the approach ``delta`` (m): its piece
    (:func:`law_segment`) at ``delta``. Below the first tabulated load the piece is ``0 + s (delta - 0)``, which is
    ``s delta`` bit for bit (and 0 for ``delta <= 0``)."""
    lo, hi, f, s, a, k = law_segment(law, i, delta)
    return f + s * (delta - a), k


@register_jitable(_nrt=False)
def law_rows(law, q):
    """The two tabulated position rows around the mirrored position ``q`` and the weight of the second: ``(i0, i1,
    w)``; at or beyond the table's ends one row (``i0 == i1``, ``w = 0``)."""
    x = (q - law.q0) / law.dq
    n_p = law.approach.shape[0]
    if x <= 0.0:
        return 0, 0, 0.0
    if x >= n_p - 1:
        return n_p - 1, n_p - 1, 0.0
    i = int(math.floor(x))
    return i, i + 1, x - i


@register_jitable(_nrt=False)
def pair_law_load(law, q, delta):
    """(load N, stiffness dF/d(approach) N/m) of one pair at mirrored position ``q`` (``side p``) with the approach
    ``delta`` (m): the FE single-pair law, linear in ``q`` between the tabulated positions (clamped at the ends)."""
    i0, i1, w = law_rows(law, q)
    if i0 == i1:
        return _law_row(law, i0, delta)
    f0, s0 = _law_row(law, i0, delta)
    f1, s1 = _law_row(law, i1, delta)
    return (1.0 - w) * f0 + w * f1, (1.0 - w) * s0 + w * s1


@register_jitable(_nrt=False)
def pair_coupling(law, side_c, p_c, side_d, p_d):
    """The FE coupling (m/N): approach of the contact at ``(side_c, p_c)`` per unit load of the contact at
    ``(side_d, p_d)`` on another tooth (``p`` unmirrored, :func:`pair_position`; 0 outside the table), linear in
    the common phase between its samples."""
    n_m = law.coupling.shape[3]
    fc = p_c - law.m0
    mc = int(math.floor(fc))
    x = (fc - mc) * law.n_phase
    i = int(math.floor(x))
    if i >= law.n_phase:
        i = law.n_phase - 1
    w = x - i
    md = mc + int(round(p_d - p_c))
    rc = 0 if side_c > 0 else 1
    rd = 0 if side_d > 0 else 1
    v = 0.0
    if 0 <= mc < n_m and 0 <= md < n_m:
        v += (1.0 - w) * law.coupling[rc, rd, i, mc, md]
    # the next phase sample; past the last one it is phase 0 of the next tooth offsets
    i1, mc1, md1 = i + 1, mc, md
    if i1 == law.n_phase:
        i1, mc1, md1 = 0, mc + 1, md + 1
    if 0 <= mc1 < n_m and 0 <= md1 < n_m:
        v += w * law.coupling[rc, rd, i1, mc1, md1]
    return v

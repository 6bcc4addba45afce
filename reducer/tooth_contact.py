"""Exact tooth-pair gaps of the internal pair: flank to flank, tip edge to flank and edge to edge, in closed form.

One physical model of the tooth pair, shared by the quasi-static LTCA (:mod:`reducer.ltca`) and the MuJoCo
prototype's involute contact: every function here is plain Python over floats and numpy arrays, decorated with
``numba.extending.register_jitable``, so it runs as numpy reference code from Python and compiles unchanged
inside ``numba.njit`` loops (the same arrangement as :mod:`lumped.model`).

Pose (world frame of :mod:`reducer.frames`, metres and radians)
    Gear 1 (the output gear W, external) has its centre at ``(x1, y1)`` and tooth 0 on the polar angle ``th1``;
    gear 2 (one ring plate's internal gear) has its centre at ``(x2, y2)`` and its tooth 0 on ``th2`` (for plate
    ``i`` of the reducer: ``th2 = gamma_i`` plus the plate's rotation). Tooth ``j`` of W is centred on
    ``phi_j = th1 + 2 pi j / z1 + d1_j``, tooth ``k`` of the plate on ``phi_k = th2 + 2 pi k / z2 + d2_k``
    (``d`` the pitch deviations as angles, :mod:`reducer.tooth_errors`).

Involutes (``e(t) = (cos t, sin t)``, ``e'(t) = (-sin t, cos t)``; the roll parameter ``u = tan(alpha_r)``)
    W, left flank (the CCW face of the tooth, the *drive* flank): ``O1 + r_b1 (e(tau) + u e'(tau))``,
    ``tau = phi_j + psi_b1 - u``; right flank (coast): ``O1 + r_b1 (e(tau) - u e'(tau))``,
    ``tau = phi_j - psi_b1 + u``. Plate, right flank (drive): ``O2 + r_b2 (e(tau) + u e'(tau))``,
    ``tau = phi_k - psi_b2 - u``; left flank (coast): ``O2 + r_b2 (e(tau) - u e'(tau))``,
    ``tau = phi_k + psi_b2 + u``. ``psi_b`` is the tooth's half angle on its base circle
    (:func:`reducer.profiles.half_thickness_angle` at ``r_b``). Each involute's normal at the point of parameter
    ``tau`` is ``+-e'(tau)``: the line through ``tau``'s point of the base circle, tangent to it.

Flank to flank
    The involutes of one base circle are parallel curves, and the two gears' flanks can only share a normal on a
    line tangent to both base circles: the line of action. For the actual centres ``C = O2 - O1 = a e(phi_c)``
    its direction angles satisfy ``e(tau) . C = r_b1 - r_b2``: ``tau_d = phi_c + pi - alpha'`` (drive) and
    ``tau_c = phi_c - pi + alpha'`` (coast), ``cos(alpha') = (r_b2 - r_b1) / a``. Along the drive line, with the
    coordinate ``s`` measured from gear 1's tangent point along ``e'(tau_d)``, W's flank crosses at
    ``s1 = r_b1 u1`` (``u1 = phi_j + psi_b1 - tau_d``) and the plate's at ``s2 = C . e'(tau_d) + r_b2 u2``
    (``u2 = phi_k - psi_b2 - tau_d``); the signed gap (positive: apart) is ``s2 - s1``: a difference of roll
    lengths. On the coast line ``gap = -r_b1 u1 - C . e'(tau_c) + r_b2 u2`` with ``u1 = tau_c - phi_j + psi_b1``,
    ``u2 = tau_c - phi_k - psi_b2``. A pair counts when both crossings lie on the active flanks (between the
    form and tip circles): ``u1`` in ``[u_F1, u_a1]``, ``u2`` in ``[u_a2, u_F2]``.

Tip edge to flank (off the line of action)
    The tip edge is the arc of radius ``rho`` (``tip_rounding_radius``; 0 = sharp) tangent to the flank and to the
    tip circle; its centre ``Q`` lies on the flank's inner offset curve, itself an involute of the same base
    circle. The distance from ``Q`` to the other gear's involute is measured along the tangent from ``Q`` to that
    gear's base circle (the involute's normal through ``Q``): with ``w = sqrt(|Q - O|^2 - r_b^2)`` the roll
    length of ``Q`` on that tangent, the gap is the difference of ``w`` and the involute's roll length on it,
    less ``rho``. It counts when the foot lies on the active flank and the normal lies in the edge's normal cone
    (between the flank normal and the tip-circle normal at the edge); otherwise the flank itself or nothing is
    the nearest feature. Edge to edge: the distance of the two edge centres less both radii, when the line
    between them lies in both cones. Tip lands cannot meet a flank along a common normal: a normal of a tip circle
    passes through that gear's centre, which lies inside the other gear's base circle.

Candidates and sign conventions
    For each tooth and feature the partner tooth is the one whose gap lies within half a base pitch (the flanks
    of one side cross a line of action every base pitch). Contacts are returned with their signed gap ``g`` (m),
    a point on the line of the contact force, the unit direction ``f`` of the contact force *on W* (it pushes
    into W's tooth), the torques per unit force on W about ``O1`` and on the plate about ``O2``, the teeth, the
    kind (0 flank-flank, 1 W edge on plate flank, 2 plate edge on W flank, 3 edge-edge), the flank side (+1
    drive, -1 coast) and the roll lengths on each tooth. Profile modifications (:mod:`reducer.tooth_errors`) add
    material on the flanks and so reduce the gap.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba.extending import register_jitable

from reducer import profiles
from reducer.errors import DesignError
from reducer.gears import InternalPair
from reducer.tooth_errors import tooth_position_deviations

KIND_NAMES = ("flank-flank", "W edge-plate flank", "plate edge-W flank", "edge-edge")
"""Names of the contact kinds 0..3 of the ``kind`` column."""

# columns of the contact table written by :func:`mesh_contacts`
C_GAP, C_PX, C_PY, C_FX, C_FY, C_ARM1, C_ARM2, C_J, C_K, C_KIND, C_SIDE, C_RHO1, C_RHO2 = range(13)
N_COLUMNS = 13
COLUMN_NAMES = ("gap", "px", "py", "fx", "fy", "arm1", "arm2", "j", "k", "kind", "side", "rho1", "rho2")


class PairGeometry(NamedTuple):
    """Numbers of the pair for the kernels (SI; a numba-compatible named tuple). Built by :func:`pair_geometry`."""

    z1: int
    z2: int
    rb1: float
    rb2: float
    psib1: float  # half angle of W's tooth on its base circle, rad
    psib2: float  # of the plate's tooth on its base circle (may be negative)
    uF1: float  # roll parameter tan(alpha_r) of W's form circle (active flank starts)
    ua1: float  # of W's tip circle
    ua2: float  # of the plate's tip circle (smaller radius)
    uF2: float  # of the plate's form circle
    rho1: float  # W's tip rounding radius, m
    rho2: float  # the plate's tip rounding radius, m
    uc1: float  # roll parameter of the point where W's tip rounding meets the flank (= ua1 when sharp)
    uc2: float  # the same for the plate
    w1: float  # roll length of the centre of W's tip rounding on its offset involute: r_b1 uc1 - rho1
    w2: float  # the plate's: r_b2 uc2 + rho2
    pitch1: float  # 2 pi / z1
    pitch2: float
    base_pitch: float  # p_b = 2 pi r_b / z, the same on both gears
    dev1: np.ndarray  # (z1,) W's tooth position deviations as angles, rad
    dev2: np.ndarray  # (z2,)
    slope: float  # profile slope deviation f_Halpha, m (both gears)
    relief1: float  # W's tip relief C_a, m
    relief_len1: float  # its roll length from the tip, m
    relief2: float
    relief_len2: float


def pair_geometry(design) -> PairGeometry:
    """The :class:`PairGeometry` of ``design`` (its tooth errors included)."""
    pair = InternalPair.from_design(design)
    g1, g2 = pair.gear1, pair.gear2
    rb1, rb2 = pair.base_radius1, pair.base_radius2
    ra1, ra2 = g1.tip_diameter / 2, g2.tip_diameter / 2
    rF1, rF2 = g1.form_diameter / 2, g2.form_diameter / 2
    rho1, rho2 = design.output_gear.tip_rounding_radius_m, design.plate_gear.tip_rounding_radius_m

    def roll(r, rb):
        return math.sqrt(max(r * r / (rb * rb) - 1.0, 0.0))

    # W: the rounding centre lies rho inside the tip circle and on the involute offset by rho into the tooth
    w1 = math.sqrt((ra1 - rho1) ** 2 - rb1**2)
    uc1 = (w1 + rho1) / rb1
    # plate: the centre lies rho outside its tip circle (in the ring's material), offset by rho into the tooth
    w2 = math.sqrt((ra2 + rho2) ** 2 - rb2**2)
    uc2 = (w2 - rho2) / rb2
    if uc1 <= roll(rF1, rb1) or uc2 >= roll(rF2, rb2):
        raise DesignError("tip_rounding_radius: the tip rounding takes the whole active flank; make it smaller")
    d1, d2 = tooth_position_deviations(design)
    te = design.tooth_errors
    return PairGeometry(
        z1=g1.z, z2=g2.z, rb1=rb1, rb2=rb2,
        psib1=float(profiles.half_thickness_angle(g1, rb1)), psib2=float(profiles.half_thickness_angle(g2, rb2)),
        uF1=roll(rF1, rb1), ua1=roll(ra1, rb1), ua2=roll(ra2, rb2), uF2=roll(rF2, rb2),
        rho1=rho1, rho2=rho2, uc1=uc1, uc2=uc2, w1=w1, w2=w2,
        pitch1=2 * math.pi / g1.z, pitch2=2 * math.pi / g2.z, base_pitch=g1.base_pitch,
        dev1=np.ascontiguousarray(d1 / (g1.reference_diameter / 2)),
        dev2=np.ascontiguousarray(d2 / (g2.reference_diameter / 2)),
        slope=te.profile_slope_deviation_m,
        relief1=te.output_tip_relief_m, relief_len1=te.output_tip_relief_length_m,
        relief2=te.plate_tip_relief_m, relief_len2=te.plate_tip_relief_length_m,
    )


# ---------------------------------------------------------------------------------------------------------------
# Scalar kernels (numpy reference in Python, compiled inside numba loops)
# ---------------------------------------------------------------------------------------------------------------


# _nrt=False: compiled without numba's reference counting (no allocation, no array returned; the caller owns
# every array for the call): 5x cheaper calls of these hot helpers (docs/reliability.md, docs/benchmarks.md)
@register_jitable(_nrt=False)
def _wrap(a):
    """Angle in (-pi, pi]."""
    return a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi))


@register_jitable(_nrt=False)
def _round_half(g, p):
    """Integer n with g - n p in [-p/2, p/2)."""
    return int(math.floor(g / p + 0.5))


@register_jitable(_nrt=False)
def _modification(rho, rho_form, rho_tip, slope, relief, relief_len):
    """Material added (m) at roll length rho of a flank from rho_form to rho_tip (reducer.tooth_errors)."""
    span = rho_tip - rho_form
    u = (rho - rho_form) / span
    out = slope * (u - 0.5)
    if relief > 0.0 and relief_len > 0.0:
        w = 1.0 - (1.0 - u) * abs(span) / relief_len
        if w > 0.0:
            out -= relief * w
    return out


@register_jitable(_nrt=False)
def _mods(g, rho1, rho2):
    """Material added on both flanks at roll lengths rho1 (W) and rho2 (plate)."""
    m1 = _modification(rho1, g.rb1 * g.uF1, g.rb1 * g.ua1, g.slope, g.relief1, g.relief_len1)
    m2 = _modification(rho2, g.rb2 * g.uF2, g.rb2 * g.ua2, g.slope, g.relief2, g.relief_len2)
    return m1 + m2


@register_jitable(_nrt=False)
def _in_cone(ax, ay, bx, by, nx, ny):
    """Whether direction n lies in the cone spanned by the unit directions a and b (less than pi apart)."""
    c_ab = ax * by - ay * bx
    c_an = ax * ny - ay * nx
    c_nb = nx * by - ny * bx
    tol = 1e-12
    if c_ab >= 0.0:
        return c_an >= -tol and c_nb >= -tol
    return c_an <= tol and c_nb <= tol


@register_jitable(_nrt=False)
def _put(out, n, gap, px, py, fx, fy, x1, y1, x2, y2, j, k, kind, side, rho1, rho2):
    out[n, C_GAP] = gap
    out[n, C_PX] = px
    out[n, C_PY] = py
    out[n, C_FX] = fx
    out[n, C_FY] = fy
    out[n, C_ARM1] = (px - x1) * fy - (py - y1) * fx  # torque on W per unit force
    out[n, C_ARM2] = -((px - x2) * fy - (py - y2) * fx)  # torque on the plate per unit force (-f acts there)
    out[n, C_J] = j
    out[n, C_K] = k
    out[n, C_KIND] = kind
    out[n, C_SIDE] = side
    out[n, C_RHO1] = rho1
    out[n, C_RHO2] = rho2


@register_jitable(_nrt=False)
def _foot(dx, dy, rb, w, side, rq2):
    """``(cos t, sin t)`` of the base-circle angle ``t`` whose involute normal line through a point at ``(dx, dy)``
    from the gear centre has the roll length ``w = sqrt(rq2 - rb^2)`` (``rq2 = dx^2 + dy^2``): ``t = angle(d) -
    angle(rb, w)`` for ``side > 0`` (the point ``rb e(t) + w e'(t)``), ``angle(d) + angle(rb, w)`` otherwise
    (``rb e(t) - w e'(t)``). By the angle-difference and angle-sum formulas, with ``|(rb, w)| = |d|``: no
    trigonometric call."""
    if side > 0:
        return (dx * rb + dy * w) / rq2, (dy * rb - dx * w) / rq2
    return (dx * rb - dy * w) / rq2, (dy * rb + dx * w) / rq2


@register_jitable(_nrt=False)
def _w_edge(g, x1, y1, phi, side):
    """Centre of W's tip edge on tooth angle phi: (qx, qy, flank normal (out of W), tip normal (out of W))."""
    if side > 0:  # left flank: centre r_b1 e(tau) + w1 e'(tau), tau = phi + psib1 - uc1
        tau = phi + g.psib1 - g.uc1
        c, s = math.cos(tau), math.sin(tau)
        qx = x1 + g.rb1 * c - g.w1 * s
        qy = y1 + g.rb1 * s + g.w1 * c
        nfx, nfy = -s, c
    else:  # right flank: r_b1 e(tau) - w1 e'(tau), tau = phi - psib1 + uc1
        tau = phi - g.psib1 + g.uc1
        c, s = math.cos(tau), math.sin(tau)
        qx = x1 + g.rb1 * c + g.w1 * s
        qy = y1 + g.rb1 * s - g.w1 * c
        nfx, nfy = s, -c
    r = math.sqrt(g.rb1 * g.rb1 + g.w1 * g.w1)  # |r_b1 e + w1 e'|: e and e' are orthonormal
    return qx, qy, nfx, nfy, (qx - x1) / r, (qy - y1) / r


@register_jitable(_nrt=False)
def _p_edge(g, x2, y2, phi, side):
    """Centre of the plate's tip edge on tooth angle phi (side +1: its right flank, the drive side)."""
    if side > 0:  # right flank: centre r_b2 e(tau) + w2 e'(tau), tau = phi - psib2 - uc2; normal out: -e'
        tau = phi - g.psib2 - g.uc2
        c, s = math.cos(tau), math.sin(tau)
        qx = x2 + g.rb2 * c - g.w2 * s
        qy = y2 + g.rb2 * s + g.w2 * c
        nfx, nfy = s, -c
    else:  # left flank: r_b2 e(tau) - w2 e'(tau), tau = phi + psib2 + uc2; normal out: +e'
        tau = phi + g.psib2 + g.uc2
        c, s = math.cos(tau), math.sin(tau)
        qx = x2 + g.rb2 * c + g.w2 * s
        qy = y2 + g.rb2 * s - g.w2 * c
        nfx, nfy = -s, c
    r = math.sqrt(g.rb2 * g.rb2 + g.w2 * g.w2)
    return qx, qy, nfx, nfy, -(qx - x2) / r, -(qy - y2) / r  # the ring's tip land faces its centre


@register_jitable(_nrt=False)
def _plate_edge_on_w(g, x1, y1, th1, x2, y2, th2, side, k, j_want):
    """The plate tooth ``k``'s tip edge on this side against W's flank: (valid, partner, gap, px, py, fx, fy, rho1);
    valid only when its partner (the W tooth whose flank it faces) is ``j_want``."""
    phi2 = th2 + k * g.pitch2 + g.dev2[k]
    qx, qy, mfx, mfy, mtx, mty = _p_edge(g, x2, y2, phi2, side)
    dx, dy = qx - x1, qy - y1
    rq2 = dx * dx + dy * dy
    if rq2 <= g.rb1 * g.rb1:
        return False, -1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    w = math.sqrt(rq2 - g.rb1 * g.rb1)
    ct, st = _foot(dx, dy, g.rb1, w, side, rq2)
    t = math.atan2(st, ct)
    if side > 0:  # W left flank family: r_b1 e(t) + w e'(t)
        u1_0 = _wrap(th1 + g.psib1 - t)
        gap0 = w - g.rho2 - g.rb1 * u1_0
    else:  # W right flank family: r_b1 e(t) - w e'(t)
        u1_0 = _wrap(t - th1 + g.psib1)
        gap0 = -g.rb1 * u1_0 + w - g.rho2
    m = _round_half(gap0, g.base_pitch)
    j = m % g.z1 if side > 0 else (-m) % g.z1
    if j != j_want:
        return False, j, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    if side > 0:
        u1 = _wrap(th1 + j * g.pitch1 + g.dev1[j] + g.psib1 - t)
        gap = w - g.rho2 - g.rb1 * u1
        nx, ny = st, -ct  # the plate's outward normal at the contact: -e'(t)
    else:
        u1 = _wrap(t - th1 - j * g.pitch1 - g.dev1[j] + g.psib1)
        gap = -g.rb1 * u1 + w - g.rho2
        nx, ny = -st, ct  # +e'(t)
    if not (g.uF1 <= u1 <= g.uc1 and _in_cone(mfx, mfy, mtx, mty, nx, ny)):
        return False, j, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    gap -= _mods(g, g.rb1 * u1, g.rb2 * g.uc2)
    # the force on W acts along the plate's outward normal
    return True, j, gap, qx + g.rho2 * nx, qy + g.rho2 * ny, nx, ny, g.rb1 * u1


@register_jitable(_nrt=False)
def mesh_contacts(g, x1, y1, th1, x2, y2, th2, win, gap_max, out, slack, acc):
    """Contacts of W and one plate with gap <= ``gap_max`` (m), written to rows of ``out`` (n_max, N_COLUMNS).

    ``win`` (2, 2) int: per flank side (row 0 drive, row 1 coast) the W teeth ``j_lo..j_hi`` (inclusive, taken
    modulo z1) whose features are examined: :func:`all_teeth` for all, a window around the mesh zone for speed.
    The features of W tooth ``j`` are all those of its flank on that side: flank to flank with the plate tooth
    across the space, its tip edge on the plate's flank, edge to edge, and the tip edges of that plate tooth and
    its two neighbours on W's flank. Returns the number of rows.

    Skipping teeth that cannot touch (exact; ``acc < 0`` turns it off): ``slack`` (2, z1) keeps, per side and W
    tooth, the smallest gap of all its features when they were last computed, stored as ``gap + acc``; ``acc`` is
    the caller's running sum of a bound on the relative travel of the two gears' points (m). That smallest gap is
    the distance between the tooth's active flank and edge and the plate's, which no relative motion changes faster
    than the travel: a tooth whose stored value exceeds the current ``acc`` is still apart and is skipped. A tooth
    without any valid feature gets no bound (examined again at the next call).
    """
    n = 0
    n_max = out.shape[0]
    skip = acc >= 0.0
    cx = x2 - x1
    cy = y2 - y1
    a = math.hypot(cx, cy)
    ca = (g.rb2 - g.rb1) / a
    if ca >= 1.0:
        return 0  # the base circles do not cross: no line of action exists
    alpha = math.acos(ca)
    phic = math.atan2(cy, cx)
    pb = g.base_pitch
    for row in range(2):
        side = 1 if row == 0 else -1
        tau = phic + math.pi - alpha if side > 0 else phic - math.pi + alpha
        ct, st = math.cos(tau), math.sin(tau)
        c_e = -cx * st + cy * ct  # C . e'(tau)
        if side > 0:
            u2_0 = _wrap(th2 - g.psib2 - tau)  # the plate's tooth 0 on this line; others by whole base pitches
        else:
            u2_0 = _wrap(tau - th2 - g.psib2)
        for jj in range(win[row, 0], win[row, 1] + 1):
            j = jj % g.z1
            if skip and slack[row, j] > acc:
                continue
            low = 1e300
            phi1 = th1 + j * g.pitch1 + g.dev1[j]
            # --- flank to flank on this side's line of action, with the plate tooth across the space
            if side > 0:
                u1 = _wrap(phi1 + g.psib1 - tau)
                gap0 = c_e + g.rb2 * u2_0 - g.rb1 * u1
            else:
                u1 = _wrap(tau - phi1 + g.psib1)
                gap0 = -g.rb1 * u1 - c_e + g.rb2 * u2_0
            m = _round_half(gap0, pb)
            kf = (-m) % g.z2 if side > 0 else m % g.z2
            if g.uF1 <= u1 <= g.uc1:
                k = kf
                if side > 0:
                    u2 = _wrap(th2 + k * g.pitch2 + g.dev2[k] - g.psib2 - tau)
                    gap = c_e + g.rb2 * u2 - g.rb1 * u1
                else:
                    u2 = _wrap(tau - th2 - k * g.pitch2 - g.dev2[k] - g.psib2)
                    gap = -g.rb1 * u1 - c_e + g.rb2 * u2
                if g.uc2 <= u2 <= g.uF2:
                    gap -= _mods(g, g.rb1 * u1, g.rb2 * u2)
                    low = min(low, gap)
                    if gap <= gap_max and n < n_max:
                        s1 = g.rb1 * u1 if side > 0 else -g.rb1 * u1
                        px = x1 + g.rb1 * ct - s1 * st
                        py = y1 + g.rb1 * st + s1 * ct
                        # force on W pushes into its flank: -e'(tau) on the drive side, +e'(tau) on the coast side
                        _put(out, n, gap, px, py, side * st, -side * ct, x1, y1, x2, y2, j, k, 0, side,
                             g.rb1 * u1, g.rb2 * u2)
                        n += 1
            # --- W's tip edge on this side against the plate's flank of the same side
            qx, qy, nfx, nfy, ntx, nty = _w_edge(g, x1, y1, phi1, side)
            dx, dy = qx - x2, qy - y2
            rq2 = dx * dx + dy * dy
            if rq2 > g.rb2 * g.rb2:
                w = math.sqrt(rq2 - g.rb2 * g.rb2)
                ct2, st2 = _foot(dx, dy, g.rb2, w, side, rq2)
                t = math.atan2(st2, ct2)
                if side > 0:  # plate right flank family: normal line r_b2 e(t) + w e'(t), w > 0
                    v2_0 = _wrap(th2 - g.psib2 - t)
                    gap0 = g.rb2 * v2_0 - w - g.rho1
                else:  # plate left flank family: r_b2 e(t) - w e'(t)
                    v2_0 = _wrap(t - th2 - g.psib2)
                    gap0 = -w - g.rho1 + g.rb2 * v2_0
                m = _round_half(gap0, pb)
                k = (-m) % g.z2 if side > 0 else m % g.z2
                if side > 0:
                    u2 = _wrap(th2 + k * g.pitch2 + g.dev2[k] - g.psib2 - t)
                    gap = g.rb2 * u2 - w - g.rho1
                    nx, ny = -st2, ct2  # W's outward normal at the contact: +e'(t)
                else:
                    u2 = _wrap(t - th2 - k * g.pitch2 - g.dev2[k] - g.psib2)
                    gap = -w - g.rho1 + g.rb2 * u2
                    nx, ny = st2, -ct2  # -e'(t)
                if g.uc2 <= u2 <= g.uF2 and _in_cone(nfx, nfy, ntx, nty, nx, ny):
                    gap -= _mods(g, g.rb1 * g.uc1, g.rb2 * u2)
                    low = min(low, gap)
                    if gap <= gap_max and n < n_max:
                        _put(out, n, gap, qx + g.rho1 * nx, qy + g.rho1 * ny, -nx, -ny, x1, y1, x2, y2, j, k, 1,
                             side, g.rb1 * g.uc1, g.rb2 * u2)
                        n += 1
                # --- edge to edge: where the foot on the plate's flank runs past its tip end, the plate tooth's edge
                # is the nearest plate feature (continuous with the edge-to-flank gap at the end of the flank)
                if u2 < g.uc2:
                    for dk in (-1, 0, 1):
                        k2 = (k + dk) % g.z2
                        phi2 = th2 + k2 * g.pitch2 + g.dev2[k2]
                        px2, py2, mfx, mfy, mtx, mty = _p_edge(g, x2, y2, phi2, side)
                        ex, ey = px2 - qx, py2 - qy
                        d = math.hypot(ex, ey)
                        if d <= 0.0:
                            continue
                        ex /= d
                        ey /= d  # W's outward normal towards the plate edge
                        if _in_cone(nfx, nfy, ntx, nty, ex, ey) and _in_cone(mfx, mfy, mtx, mty, -ex, -ey):
                            gap = d - g.rho1 - g.rho2 - _mods(g, g.rb1 * g.uc1, g.rb2 * g.uc2)
                            low = min(low, gap)
                            if gap <= gap_max and n < n_max:
                                _put(out, n, gap, qx + g.rho1 * ex, qy + g.rho1 * ey, -ex, -ey, x1, y1, x2, y2, j,
                                     k2, 3, side, g.rb1 * g.uc1, g.rb2 * g.uc2)
                                n += 1
            # --- the tip edge of the plate tooth across the space on this flank of W (its neighbours' only when
            # that edge's partner is another W tooth: a few-tooth-difference mesh far from the zone)
            for dk in (0, -1, 1):
                k2 = (kf + dk) % g.z2
                ok, partner, gap, px, py, fx, fy, r1 = _plate_edge_on_w(g, x1, y1, th1, x2, y2, th2, side, k2, j)
                if ok:
                    low = min(low, gap)
                    if gap <= gap_max and n < n_max:
                        _put(out, n, gap, px, py, fx, fy, x1, y1, x2, y2, j, k2, 2, side, r1, g.rb2 * g.uc2)
                        n += 1
                if dk == 0 and partner == j:
                    break
            if skip:
                slack[row, j] = low + acc if low < 1e300 else acc
    return n


def all_teeth(g: PairGeometry) -> np.ndarray:
    """The ``win`` argument of :func:`mesh_contacts` that examines every tooth on both sides."""
    return np.array([[0, g.z1 - 1]] * 2, dtype=np.int64)


def contacts(g: PairGeometry, pose, *, gap_max: float = 1e-3, n_max: int = 2048) -> np.ndarray:
    """Contact table (n, N_COLUMNS) of W and one plate at ``pose = (x1, y1, th1, x2, y2, th2)``, all teeth.

    Rows with ``gap <= gap_max`` (m); columns :data:`COLUMN_NAMES`.
    """
    out = np.empty((n_max, N_COLUMNS))
    x1, y1, th1, x2, y2, th2 = (float(v) for v in pose)
    n = mesh_contacts(g, x1, y1, th1, x2, y2, th2, all_teeth(g), gap_max, out, np.zeros((2, 1)), -1.0)
    return out[:n].copy()

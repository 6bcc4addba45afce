"""Quasi-static loaded tooth contact analysis (LTCA) of the internal pair: W against one ring plate.

Model
    The plate is held at its nominal pose for crank angle ``theta_c`` (plate 0; every plate has the same mesh at
    the same mesh phase, :mod:`reducer.frames`); W stands at its nominal angle plus a rotation ``dtheta``. Every
    potential contact ``c`` near the mesh (flank to flank and tip edge to flank, both flank sides:
    :mod:`reducer.tooth_contact`) has the exact rigid gap ``g_c``; W's rotation changes it at the rate
    ``arm_c`` (the torque on W of a unit contact force: ``g_c(dtheta) = g_c + arm_c dtheta``). Each contact carries
    ``F_c = max(0, -g_c(dtheta)) / lambda_c`` with ``lambda_c`` the pair compliance at that point along that force
    (:mod:`reducer.compliance`): gap plus compliance times load equals the common approach, loads non-negative.
    Teeth are independent springs on rigid rims (no coupling between neighbouring teeth). The load torque ``T``
    on W (per plate) is balanced: ``sum_c arm_c F_c + T = 0``. ``sum arm F`` is piecewise linear and monotone in
    ``dtheta``, so the non-negative solution is found exactly: bracketed, bisected to its active set, and that set's
    linear equation solved; the exact gaps are then re-evaluated at the solved pose and the solution repeated until
    ``dtheta`` changes by less than 1e-12 rad.

Outputs per position
    ``dtheta``; the loaded transmission error ``TE = r_b1 dtheta`` (m along the line of action; perfect rigid
    involutes have none); the tangent mesh stiffness ``k_t = sum_active arm_c^2 / lambda_c / r_b1^2`` (N/m along the
    line of action); the secant stiffness ``k_s = (T / r_b1) / (TE - TE_0)`` with ``TE_0`` the no-load TE (first
    contact); the pairs in contact and each contact's load.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from types import SimpleNamespace
from typing import NamedTuple

import numpy as np
from numba import njit
from numba.extending import register_jitable

from reducer import jitcache
from reducer import kinematics as kin
from reducer.compliance import (
    COMPLIANCE_MODELS,
    FEPairLaw,
    PairCompliance,
    law_rows,
    law_segment,
    pair_compliance,
    pair_compliance_model,
    pair_law_load,
)
from reducer.errors import DesignError
from reducer.gears import InternalPair
from reducer.tooth_contact import (
    C_ARM1,
    C_ARM2,
    C_FX,
    C_FY,
    C_GAP,
    C_J,
    C_K,
    C_KIND,
    C_PX,
    C_PY,
    C_SIDE,
    N_COLUMNS,
    PairGeometry,
    mesh_contacts,
    pair_geometry,
)

jitcache.install()  # before the cache=True decorators: the suite's cache stamp (reducer/jitcache.py)

GAP_WINDOW_M = 300e-6
"""Contacts whose rigid gap exceeds this are not examined (the largest mesh approach is tens of micrometres)."""
MAX_CONTACTS = 512


class LTCAModel(NamedTuple):
    geometry: PairGeometry
    compliance: PairCompliance
    rb1: float
    z1: int
    z2: int
    ratio: float  # output / crank angle
    a_w: float
    gamma0: float  # plate 0's tooth turn


def ltca_model(design, *, beam_points: int = 400, foundation: bool = True) -> LTCAModel:
    """Everything the LTCA needs of ``design`` (its tooth errors included)."""
    pair = InternalPair.from_design(design)
    return LTCAModel(geometry=pair_geometry(design), compliance=pair_compliance_model(design, n=beam_points,
                                                                                       foundation=foundation),
                     rb1=pair.base_radius1, z1=pair.gear1.z, z2=pair.gear2.z, ratio=kin.speed_ratio(design),
                     a_w=pair.centre_distance, gamma0=kin.plate_tooth_turn(design, 0))


@njit(cache=True)
def _table(m, theta_c, dtheta, gap_max, out, pose):
    """The contacts and compliances with W turned by ``dtheta`` and the plate's centre displaced by ``pose[0]``
    along the line of action's normal ``n``, ``pose[1]`` along ``t`` and turned by ``pose[2]`` (:class:`MeshLaw`;
    zeros: the LTCA's nominal plate)."""
    g = m.geometry
    beta = theta_c + math.pi - math.acos((g.rb2 - g.rb1) / m.a_w)
    sb, cb = math.sin(beta), math.cos(beta)
    x2 = m.a_w * math.cos(theta_c) + pose[0] * sb + pose[1] * cb
    y2 = m.a_w * math.sin(theta_c) - pose[0] * cb + pose[1] * sb
    th1 = m.ratio * theta_c + dtheta
    gamma = m.gamma0 + pose[2]
    win = np.empty((2, 2), dtype=np.int64)
    for r in range(2):
        win[r, 0], win[r, 1] = 0, g.z1 - 1
    n = mesh_contacts(g, 0.0, 0.0, th1, x2, y2, gamma, win, gap_max, out, np.zeros((2, 1)), -1.0)
    lam = np.empty(n)
    for c in range(n):
        j = int(out[c, C_J])
        k = int(out[c, C_K])
        phi1 = th1 + j * g.pitch1 + g.dev1[j]
        phi2 = gamma + k * g.pitch2 + g.dev2[k]
        lam[c] = pair_compliance(m.compliance, 0.0, 0.0, phi1, x2, y2, phi2, out[c, C_PX], out[c, C_PY],
                                 out[c, C_FX], out[c, C_FY])
    return n, lam


@njit(cache=True)
def _h(gap, arm, lam, torque, d):
    h = torque
    for c in range(gap.size):
        s = -(gap[c] + arm[c] * d)
        if s > 0.0:
            h += arm[c] * s / lam[c]
    return h


@njit(cache=True)
def _balance(gap, arm, lam, torque):
    """dtheta with ``sum_c arm_c max(0, -(gap_c + arm_c dtheta)) / lam_c + torque = 0`` for ``torque > 0``.

    ``h(d)`` is piecewise linear and non-increasing: bracket the root, bisect to the active set, then solve that
    set's linear equation exactly. NaN when no contact can carry the torque.
    """
    lo, hi = 0.0, 1e-6
    while _h(gap, arm, lam, torque, hi) > 0.0:
        lo = hi
        hi *= 2.0
        if hi > 0.1:
            return np.nan
    if _h(gap, arm, lam, torque, lo) <= 0.0:  # loaded at d = 0 already (negative gaps): search below
        hi = lo
        lo = -1e-6
        while _h(gap, arm, lam, torque, lo) <= 0.0:
            lo *= 2.0
            if lo < -0.1:
                return np.nan
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi:
            break
        if _h(gap, arm, lam, torque, mid) > 0.0:
            lo = mid
        else:
            hi = mid
    d = 0.5 * (lo + hi)
    num = torque
    den = 0.0
    for c in range(gap.size):
        if -(gap[c] + arm[c] * d) > 0.0:
            num -= arm[c] * gap[c] / lam[c]
            den += arm[c] * arm[c] / lam[c]
    if den <= 0.0:
        return d
    return num / den


@njit(cache=True)
def _solve(m, theta_c, torque, gap_max, out, pose):
    d = 0.0
    for _ in range(8):
        n, lam = _table(m, theta_c, d, gap_max, out, pose)
        gap = out[:n, C_GAP].copy()
        arm = out[:n, C_ARM1].copy()
        dd = _balance(gap, arm, lam, torque)
        if not np.isfinite(dd):
            return np.nan, n, lam
        d += dd
        if abs(dd) < 1e-12:
            break
    n, lam = _table(m, theta_c, d, gap_max, out, pose)
    return d, n, lam


@dataclass(frozen=True)
class PositionSolution:
    """One LTCA position: ``theta_c`` (rad), ``torque`` per plate (N m), ``dtheta`` (rad), ``te`` (m),
    ``contacts`` (n, N_COLUMNS) at the solved pose (columns of :data:`reducer.tooth_contact.COLUMN_NAMES`),
    ``compliance`` (n,) m/N, ``load`` (n,) N."""

    theta_c: float
    torque: float
    dtheta: float
    te: float
    contacts: np.ndarray
    compliance: np.ndarray
    load: np.ndarray
    stiffness_tangent: float

    @property
    def pairs(self) -> int:
        """Tooth pairs carrying load."""
        on = self.load > 0
        return len({(int(j), int(k)) for j, k in zip(self.contacts[on, C_J], self.contacts[on, C_K], strict=True)})


def solve_position(model: LTCAModel, theta_c: float, torque: float, *, pose=(0.0, 0.0, 0.0)) -> PositionSolution:
    """LTCA at crank angle ``theta_c`` (rad) with ``torque`` (N m) on W from this plate's mesh; ``pose``: the
    plate displaced from nominal (along ``n`` m, along ``t`` m, turned rad; :class:`MeshLaw`)."""
    out = np.empty((MAX_CONTACTS, N_COLUMNS))
    d, n, lam = _solve(model, float(theta_c), float(torque), GAP_WINDOW_M, out, np.asarray(pose, dtype=float))
    if not np.isfinite(d):
        raise DesignError(f"LTCA: no tooth pair can carry {torque:g} N m at crank angle {theta_c:g} rad")
    table = out[:n].copy()
    load = np.maximum(0.0, -table[:, C_GAP]) / lam
    on = load > 0
    k_t = float(np.sum(table[on, C_ARM1] ** 2 / lam[on])) / model.rb1**2
    return PositionSolution(theta_c=float(theta_c), torque=float(torque), dtheta=float(d), te=model.rb1 * d,
                            contacts=table, compliance=lam, load=load, stiffness_tangent=k_t)


@njit(cache=True)
def _cycle(m, thetas, torques, gap_max):
    n_p, n_t = thetas.size, torques.size
    te = np.empty((n_p, n_t))
    kt = np.empty((n_p, n_t))
    pairs = np.empty((n_p, n_t))
    share = np.empty((n_p, n_t))
    out = np.empty((MAX_CONTACTS, N_COLUMNS))
    for a in range(n_p):
        for b in range(n_t):
            d, n, lam = _solve(m, thetas[a], torques[b], gap_max, out, np.zeros(3))
            te[a, b] = m.rb1 * d
            k = 0.0
            total = 0.0
            biggest = 0.0
            count = 0
            for c in range(n):
                f = -out[c, C_GAP] / lam[c]
                if f > 0.0:
                    k += out[c, C_ARM1] ** 2 / lam[c]
                    total += f * abs(out[c, C_ARM1])
                    biggest = max(biggest, f * abs(out[c, C_ARM1]))
                    seen = False
                    for c2 in range(c):
                        if (-out[c2, C_GAP] > 0.0 and out[c2, C_J] == out[c, C_J] and out[c2, C_K] == out[c, C_K]):
                            seen = True
                    if not seen:
                        count += 1
            kt[a, b] = k / m.rb1**2
            pairs[a, b] = count
            share[a, b] = biggest / total if total > 0 else np.nan
    return te, kt, pairs, share


@dataclass(frozen=True)
class MeshCycleLTCA:
    """The LTCA over one mesh cycle of plate 0 at several loads.

    ``phase`` (n_p,) mesh phase (rad, ``z2 theta_c``); ``theta_c`` (n_p,); ``torque`` (n_t,) per plate, N m;
    ``te`` (n_p, n_t) loaded TE (m); ``te0`` (n_p,) no-load TE (m, first contact); ``k_tangent`` (n_p, n_t) N/m;
    ``pairs`` (n_p, n_t) tooth pairs carrying load;
    ``share_max`` (n_p, n_t) the largest contact's share of the torque; ``rb1`` m.
    """

    phase: np.ndarray
    theta_c: np.ndarray
    torque: np.ndarray
    te: np.ndarray
    te0: np.ndarray
    k_tangent: np.ndarray
    pairs: np.ndarray
    share_max: np.ndarray
    rb1: float

    @property
    def k_secant(self) -> np.ndarray:
        """(n_p, n_t) secant stiffness (T / r_b1) / (TE - TE_0), N/m along the line of action."""
        return (self.torque[None, :] / self.rb1) / (self.te - self.te0[:, None])


def mesh_cycle(model: LTCAModel, torques, *, n_positions: int = 64, compliance_model: str = "potential_energy",
               fe_law: FEPairLaw | None = None) -> MeshCycleLTCA:
    """LTCA at ``n_positions`` crank angles uniform over one mesh cycle (``2 pi / z2``) and each per-plate torque.

    ``compliance_model``: ``"potential_energy"`` (independent teeth, :mod:`reducer.compliance`; the default) or
    ``"fe"`` (the FE-informed pair law ``fe_law``, a :class:`reducer.compliance.FEPairLaw` that the caller computes
    with ``fe.pairlaw`` and passes as data)."""
    _check_compliance(compliance_model, fe_law)
    torques = np.atleast_1d(np.asarray(torques, dtype=float))
    if n_positions < 2:
        raise DesignError(f"n_positions: {n_positions} is not allowed; must be >= 2")
    if not np.all(np.isfinite(torques)) or np.any(torques <= 0):
        raise DesignError(f"torque: {torques.tolist()} is not allowed; every value must be finite and > 0")
    thetas = np.arange(n_positions) / n_positions * 2 * math.pi / model.z2
    if compliance_model == "fe":
        te, kt, pairs, share = _cycle_fe(model, fe_law, thetas, torques, GAP_WINDOW_M)
    else:
        te, kt, pairs, share = _cycle(model, thetas, torques, GAP_WINDOW_M)
    if not np.all(np.isfinite(te)):
        raise DesignError("LTCA: the mesh cannot carry the torque at some positions (no contact in the window)")
    # no-load TE: the first contact (a vanishing torque)
    te0 = _cycle(model, thetas, np.array([1e-9]), GAP_WINDOW_M)[0][:, 0]
    return MeshCycleLTCA(phase=thetas * model.z2, theta_c=thetas, torque=torques, te=te, te0=te0, k_tangent=kt,
                         pairs=pairs, share_max=share, rb1=model.rb1)


# ---------------------------------------------------------------------------------------------------------------
# The LTCA with the FE-informed pair law (compliance_model = "fe": reducer.compliance.FEPairLaw)
# ---------------------------------------------------------------------------------------------------------------

@njit(cache=True)
def _fe_rows(m, law, theta_c, dtheta, n, out, pose):
    """Per contact of the table ``out[:n]``: mirrored position ``q``, unmirrored ``p``, and whether it is the
    contact of its (tooth, side) that the pair law loads (the smallest gap of that tooth's flank)."""
    g = m.geometry
    beta = theta_c + math.pi - math.acos((g.rb2 - g.rb1) / m.a_w)
    sb, cb = math.sin(beta), math.cos(beta)
    x2 = m.a_w * math.cos(theta_c) + pose[0] * sb + pose[1] * cb
    y2 = m.a_w * math.sin(theta_c) - pose[0] * cb + pose[1] * sb
    return _fe_rows_at(g, n, out, m.ratio * theta_c + dtheta, x2, y2)


@register_jitable
def _fe_rows_at(g, n, out, th1, x2, y2):
    q = np.empty(n)
    p = np.empty(n)
    ok = np.ones(n, dtype=np.bool_)
    _fe_rows_into(g, n, out, th1, x2, y2, q, p, ok)
    return q, p, ok


@register_jitable(_nrt=False)
def _fe_rows_into(g, n, out, th1, x2, y2, q, p, ok):
    """:func:`_fe_rows_at` into the caller's ``q``, ``p``, ``ok`` (at least ``n`` long; no allocation)."""
    psi = math.atan2(-y2, -x2)  # pair_position's direction, once for every contact
    for c in range(n):
        ok[c] = True
    for c in range(n):
        j = int(out[c, C_J])
        a = th1 + j * g.pitch1 + g.dev1[j] - psi
        p[c] = (a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi))) / g.pitch1
        q[c] = out[c, C_SIDE] * p[c]
    for c in range(n):
        for d in range(n):
            if d != c and out[d, C_J] == out[c, C_J] and out[d, C_SIDE] == out[c, C_SIDE] and (
                    out[d, C_GAP] < out[c, C_GAP] or (out[d, C_GAP] == out[c, C_GAP] and d < c)):
                ok[c] = False


@register_jitable
def _fe_h(law, q, gap, arm, ok, torque, d, loads, slopes):
    h = torque
    for c in range(gap.size):
        loads[c] = 0.0
        slopes[c] = 0.0
        if ok[c]:
            f, s = pair_law_load(law, q[c], -(gap[c] + arm[c] * d))
            if f > 0.0:
                loads[c] = f
                slopes[c] = s
                h += arm[c] * f
    return h


@register_jitable
def _fe_balance(law, q, gap, arm, ok, torque, loads, slopes):
    """dtheta with ``torque + sum_c arm_c Phi_c(-(gap_c + arm_c dtheta)) = 0`` (``gap`` the effective gaps, the
    coupling included); ``loads``, ``slopes`` at the solution. NaN when no contact can carry the torque."""
    lo, hi = 0.0, 1e-6
    while _fe_h(law, q, gap, arm, ok, torque, hi, loads, slopes) > 0.0:
        lo = hi
        hi *= 2.0
        if hi > 0.1:
            return np.nan
    if _fe_h(law, q, gap, arm, ok, torque, lo, loads, slopes) <= 0.0:
        hi = lo
        lo = -1e-6
        while _fe_h(law, q, gap, arm, ok, torque, lo, loads, slopes) <= 0.0:
            lo *= 2.0
            if lo < -0.1:
                return np.nan
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi:
            break
        if _fe_h(law, q, gap, arm, ok, torque, mid, loads, slopes) > 0.0:
            lo = mid
        else:
            hi = mid
    d = 0.5 * (lo + hi)
    _fe_h(law, q, gap, arm, ok, torque, d, loads, slopes)
    return d


@register_jitable
def _fe_coupling_matrix(law, out, n, p, ok):
    """(n, n) coupling of the contacts (:func:`reducer.compliance.pair_coupling`, its phase lookup done once per
    contact rather than once per pair)."""
    K = np.zeros((n, n))
    mcs = np.empty(n, dtype=np.int64)
    ws = np.empty(n)
    iis = np.empty(n, dtype=np.int64)
    _fe_coupling_into(law, out, n, p, ok, K, mcs, ws, iis)
    return K


@register_jitable(_nrt=False)
def _fe_coupling_into(law, out, n, p, ok, K, mcs, ws, iis):
    """:func:`_fe_coupling_matrix` into the caller's ``K`` (its first ``n`` x ``n`` block), with the scratch ``mcs``,
    ``iis`` (int64) and ``ws`` (no allocation)."""
    n_m = law.coupling.shape[3]
    for c in range(n):
        for d in range(n):
            K[c, d] = 0.0
    for c in range(n):
        fc = p[c] - law.m0
        mc = int(math.floor(fc))
        x = (fc - mc) * law.n_phase
        i = int(math.floor(x))
        if i >= law.n_phase:
            i = law.n_phase - 1
        mcs[c], iis[c], ws[c] = mc, i, x - i
    for c in range(n):
        if not ok[c]:
            continue
        rc = 0 if out[c, C_SIDE] > 0 else 1
        mc, i, w = mcs[c], iis[c], ws[c]
        i1, sh = i + 1, 0
        if i1 == law.n_phase:
            i1, sh = 0, 1
        for d in range(n):
            if d == c or not ok[d]:
                continue
            rd = 0 if out[d, C_SIDE] > 0 else 1
            md = mc + int(round(p[d] - p[c]))
            v = 0.0
            if 0 <= mc < n_m and 0 <= md < n_m:
                v += (1.0 - w) * law.coupling[rc, rd, i, mc, md]
            if 0 <= mc + sh < n_m and 0 <= md + sh < n_m:
                v += w * law.coupling[rc, rd, i1, mc + sh, md + sh]
            K[c, d] = v


@register_jitable
def _fe_coupled(law, q, K, gap, arm, ok, torque, loads, slopes):
    """The coupled contacts: ``F_c = Phi_c(-(gap_c + arm_c dtheta + sum_d K_cd F_d))``, torque balanced. Newton's
    method on the loads and the turn (the law is piecewise linear: exact in a few iterations) from the uncoupled
    balance; should it not settle, a fixed point over the coupling (a contraction: the far field is a fraction of
    a pair's own compliance)."""
    n = gap.size
    d = _fe_balance(law, q, gap, arm, ok, torque, loads, slopes)
    if not np.isfinite(d):
        return d
    F = loads.copy()
    A = np.zeros((n + 1, n + 1))
    r = np.zeros(n + 1)
    for _ in range(40):
        worst = 0.0
        scale = 0.0
        r[n] = torque
        for c in range(n):
            r[n] += arm[c] * F[c]
            A[n, c] = arm[c]
            A[c, n] = 0.0
            delta = -(gap[c] + arm[c] * d)
            for e in range(n):
                delta -= K[c, e] * F[e]
            fc, sc = (0.0, 0.0)
            if ok[c]:
                fc, sc = pair_law_load(law, q[c], delta)
            on = fc > 0.0
            loads[c] = fc if on else 0.0
            slopes[c] = sc if on else 0.0
            r[c] = F[c] - loads[c]
            for e in range(n):
                A[c, e] = (slopes[c] * K[c, e]) + (1.0 if e == c else 0.0)
            A[c, n] = slopes[c] * arm[c]
            worst = max(worst, abs(r[c]))
            scale = max(scale, abs(F[c]))
        A[n, n] = 0.0
        if worst <= 1e-12 * scale and abs(r[n]) <= 1e-12 * abs(torque):
            return d
        active = 0
        for c in range(n):
            if slopes[c] > 0.0:
                active += 1
        if active == 0:  # no contact loaded at this iterate: Newton's matrix is singular
            break
        x = np.linalg.solve(A, r)
        for c in range(n):
            F[c] -= x[c]
        d -= x[n]
    return _fe_fixed_point(law, q, K, gap, arm, ok, torque, loads, slopes)


@register_jitable
def _fe_fixed_point(law, q, K, gap, arm, ok, torque, loads, slopes):
    n = gap.size
    geff = gap.copy()
    prev = np.zeros(n)
    d = np.nan
    for _ in range(500):
        d = _fe_balance(law, q, geff, arm, ok, torque, loads, slopes)
        if not np.isfinite(d):
            return d
        change = 0.0
        scale = 0.0
        for c in range(n):
            change = max(change, abs(loads[c] - prev[c]))
            scale = max(scale, abs(loads[c]))
            prev[c] = loads[c]
        if change <= 1e-12 * scale:
            break
        for c in range(n):
            geff[c] = gap[c]
            for e in range(n):
                geff[c] += K[c, e] * prev[e]
    return d


@njit(cache=True)
def _fe_increment(m, law, theta_c, d, torque, gap_max, out, pose):
    """At W's extra turn ``d``: the contacts' table, their coupled loads under ``torque`` and the turn increment
    that balances it: ``(n, K, arm, loads, slopes, dd)``."""
    n, _lam = _table(m, theta_c, d, gap_max, out, pose)
    q, p, ok = _fe_rows(m, law, theta_c, d, n, out, pose)
    K = _fe_coupling_matrix(law, out, n, p, ok)
    gap = out[:n, C_GAP].copy()
    arm = out[:n, C_ARM1].copy()
    loads = np.zeros(n)
    slopes = np.zeros(n)
    dd = _fe_coupled(law, q, K, gap, arm, ok, torque, loads, slopes)
    return n, K, arm, loads, slopes, dd


@njit(cache=True)
def _solve_fe(m, law, theta_c, torque, gap_max, out, pose):
    d = 0.0
    for _ in range(8):
        n, K, arm, loads, slopes, dd = _fe_increment(m, law, theta_c, d, torque, gap_max, out, pose)
        if not np.isfinite(dd):
            return np.nan, n, loads, np.nan
        d += dd
        if abs(dd) < 1e-12:
            break
    # the contacts and loads at the final turn (the loop's last table was made before its increment)
    n, K, arm, loads, slopes, dd = _fe_increment(m, law, theta_c, d, torque, gap_max, out, pose)
    d += dd
    # tangent: d torque / d dtheta with the loaded set held, (I + S K) dF = -S a ddtheta
    idx = np.nonzero(loads > 0.0)[0]
    k = idx.size
    A = np.eye(k)
    b = np.empty(k)
    for r in range(k):
        b[r] = slopes[idx[r]] * arm[idx[r]]
        for c in range(k):
            A[r, c] += slopes[idx[r]] * K[idx[r], idx[c]]
    x = np.linalg.solve(A, b)
    dtdd = 0.0
    for r in range(k):
        dtdd += arm[idx[r]] * x[r]
    return d, n, loads, dtdd / m.rb1**2


@njit(cache=True)
def _cycle_fe(m, law, thetas, torques, gap_max):
    n_p, n_t = thetas.size, torques.size
    te = np.empty((n_p, n_t))
    kt = np.empty((n_p, n_t))
    pairs = np.empty((n_p, n_t))
    share = np.empty((n_p, n_t))
    out = np.empty((MAX_CONTACTS, N_COLUMNS))
    for a in range(n_p):
        for b in range(n_t):
            d, n, loads, k = _solve_fe(m, law, thetas[a], torques[b], gap_max, out, np.zeros(3))
            te[a, b] = m.rb1 * d
            kt[a, b] = k
            total = 0.0
            biggest = 0.0
            count = 0
            for c in range(n):
                if loads[c] > 0.0:
                    total += loads[c] * abs(out[c, C_ARM1])
                    biggest = max(biggest, loads[c] * abs(out[c, C_ARM1]))
                    seen = False
                    for c2 in range(c):
                        if loads[c2] > 0.0 and out[c2, C_J] == out[c, C_J] and out[c2, C_K] == out[c, C_K]:
                            seen = True
                    if not seen:
                        count += 1
            pairs[a, b] = count
            share[a, b] = biggest / total if total > 0 else np.nan
    return te, kt, pairs, share


def _check_compliance(compliance_model: str, fe_law) -> None:
    if compliance_model not in COMPLIANCE_MODELS:
        raise DesignError(f"compliance_model: {compliance_model!r} is not allowed; must be one of {COMPLIANCE_MODELS}")
    if compliance_model == "fe" and not isinstance(fe_law, FEPairLaw):
        raise DesignError("compliance_model: 'fe' needs the FE pair-law tables (fe_law, a "
                          "reducer.compliance.FEPairLaw computed by fe.pairlaw and passed by the caller); got "
                          f"{type(fe_law).__name__}")


def solve_position_fe(model: LTCAModel, fe_law: FEPairLaw, theta_c: float, torque: float, *,
                      pose=(0.0, 0.0, 0.0)) -> PositionSolution:
    """:func:`solve_position` with the FE-informed pair law (``compliance`` holds each loaded contact's secant
    compliance, approach / load; NaN where unloaded)."""
    _check_compliance("fe", fe_law)
    out = np.empty((MAX_CONTACTS, N_COLUMNS))
    d, n, loads, k_t = _solve_fe(model, fe_law, float(theta_c), float(torque), GAP_WINDOW_M, out,
                                 np.asarray(pose, dtype=float))
    if not np.isfinite(d):
        raise DesignError(f"LTCA: no tooth pair can carry {torque:g} N m at crank angle {theta_c:g} rad")
    table = out[:n].copy()
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = np.where(loads > 0, -table[:, C_GAP] / loads, np.nan)
    return PositionSolution(theta_c=float(theta_c), torque=float(torque), dtheta=float(d), te=model.rb1 * d,
                            contacts=table, compliance=lam, load=loads, stiffness_tangent=float(k_t))


@lru_cache(maxsize=16)
def _cached_model(layout, output_gear, plate_gear, material, tooth_errors) -> LTCAModel:
    return ltca_model(SimpleNamespace(layout=layout, output_gear=output_gear, plate_gear=plate_gear,
                                      material=material, tooth_errors=tooth_errors))


def design_model(design) -> LTCAModel:
    """:func:`ltca_model` of ``design``, memoised per process on the parts it reads (layout, both gears, material,
    tooth errors: frozen, hashable specs; the design itself holds a dict of cases and is not hashable)."""
    return _cached_model(design.layout, design.output_gear, design.plate_gear, design.material, design.tooth_errors)


def single_pair_stiffness(model: LTCAModel, *, roll_fraction: float = 0.5) -> float:
    """Stiffness (N/m) of one tooth pair touching on the line of action, at ``roll_fraction`` of the path of
    contact (0: its start at the plate's tip, 1: its end at W's tip); plate 0 at crank angle 0.

    The working pitch point of a few-tooth-difference pair lies outside both gears (``r_w1 = r_b1 / cos(alpha_w)``,
    88 mm for the shipped design against a tip radius of 63.7 mm), so no pair can touch there: the middle of the
    path of contact stands in for it.
    """
    g = model.geometry
    x2, y2 = model.a_w, 0.0
    alpha = math.acos((g.rb2 - g.rb1) / model.a_w)
    tau = math.pi - alpha  # the drive line for phi_c = 0
    ct, st = math.cos(tau), math.sin(tau)
    c_e = -x2 * st + y2 * ct
    # the path of contact in W's roll length: from the plate's tip (u2 = uc2) to W's tip (u1 = uc1)
    rho_start = c_e + g.rb2 * g.uc2
    rho_end = g.rb1 * g.uc1
    rho1 = rho_start + roll_fraction * (rho_end - rho_start)
    px, py = g.rb1 * ct - rho1 * st, g.rb1 * st + rho1 * ct
    phi1 = tau + rho1 / g.rb1 - g.psib1
    u2 = (rho1 - c_e) / g.rb2
    phi2 = tau + u2 + g.psib2
    lam = pair_compliance(model.compliance, 0.0, 0.0, phi1, x2, y2, phi2, px, py, st, -ct)
    return 1.0 / lam


def load_share_points(model: LTCAModel, torque: float, *, n_positions: int = 64) -> dict[str, np.ndarray]:
    """Every loaded contact over one mesh cycle: ``position_pitch`` (W tooth's angle from the mesh point, in angular
    pitches of W), ``share`` (its part of the torque), ``kind``, ``pair`` (W tooth minus the tooth on the line at
    crank angle 0, a label that follows one pair through the cycle), ``theta_c``."""
    thetas = np.arange(n_positions) / n_positions * 2 * math.pi / model.z2
    rows = {"position_pitch": [], "share": [], "kind": [], "pair": [], "theta_c": []}
    ref = None
    for th in thetas:
        sol = solve_position(model, th, torque)
        on = sol.load > 0
        t = sol.contacts[on]
        th1 = model.ratio * th + sol.dtheta
        j = t[:, C_J]
        phi = th1 + j * model.geometry.pitch1
        rel = (phi - (th + math.pi) + math.pi) % (2 * math.pi) - math.pi
        if ref is None:
            ref = int(j[np.argmin(np.abs(rel))])
        rows["position_pitch"].append(rel / model.geometry.pitch1)
        rows["share"].append(sol.load[on] * np.abs(t[:, C_ARM1]) / torque)
        rows["kind"].append(t[:, C_KIND].astype(int))
        rows["pair"].append(((j - ref + model.z1 // 2) % model.z1 - model.z1 // 2).astype(int))
        rows["theta_c"].append(np.full(on.sum(), th))
    return {k: np.concatenate(v) for k, v in rows.items()}


# ---------------------------------------------------------------------------------------------------------------
# The LTCA's pair law at a moving state (lumped.model, stiffness_model = "ltca")
# ---------------------------------------------------------------------------------------------------------------

PAIR_WINDOW_TEETH = 14
"""Teeth examined before the pitch-point direction for the drive flanks (after it for the coast flanks) by
:func:`mesh_forces`: at 2.7x the shipped load the loaded teeth lie 1-9 pitches before it (both designs)."""
PAIR_MAX_CONTACTS = 256
PAIR_SLACK_SAFETY = 2.0  # factor on the travel bound between two calls of the lumped mesh (mesh_travel)


# _nrt=False: compiled without numba's reference counting (no allocation, no array returned; the caller owns
# every array for the call): 5x cheaper calls of these hot helpers (docs/reliability.md, docs/benchmarks.md)
@register_jitable(_nrt=False)
def mesh_travel(prev, x1, y1, th1, x2, y2, th2, reach):
    """A bound (m) on how far any point of the plate's gear within ``reach`` of W's centre moved relative to W since
    the poses ``prev`` (6,: x1, y1, th1, x2, y2, th2), to first order: the plate's material point at W's centre
    relative to W's centre, plus the relative turn times ``reach``. :func:`mesh_forces`'s callers add
    ``PAIR_SLACK_SAFETY`` times it to their ``acc`` at each call (any order of states: the sum bounds the
    travel between any two of them)."""
    d2 = th2 - prev[5]
    ux = (x2 - prev[3]) - d2 * (y1 - y2) - (x1 - prev[0])
    uy = (y2 - prev[4]) + d2 * (x1 - x2) - (y1 - prev[1])
    return math.sqrt(ux * ux + uy * uy) + abs(d2 - (th1 - prev[2])) * reach


@register_jitable(_nrt=False)
def mesh_window(g, x1, y1, th1, x2, y2, window, win):
    """The teeth of W examined for one plate, into ``win`` (2, 2): ``window`` teeth before the pitch-point
    direction (from the plate's gear centre towards W's) for the drive flanks, after it for the coast flanks."""
    psi = math.atan2(y1 - y2, x1 - x2)
    jc = int(math.floor((psi - th1) / g.pitch1 + 0.5))
    win[0, 0], win[0, 1] = jc - window, jc + 1
    win[1, 0], win[1, 1] = jc - 1, jc + window


@register_jitable(_nrt=False)
def contact_load(g, pc, table, c, x1, y1, th1, x2, y2, th2, closing, beta):
    """The pair law of contact ``c`` of a :func:`reducer.tooth_contact.mesh_contacts` table (W at ``(x1, y1)``
    turned by ``th1``, the plate's gear at ``(x2, y2)`` turned by ``th2``), closing at ``closing`` (m/s):
    ``F = (-gap + beta closing) / lambda`` (N along the contact normal; not clipped: callers keep ``F > 0`` of the
    contacts with ``gap < 0``), ``lambda`` the pair compliance at the point. The one law of the lumped tooth-pair
    mesh (:func:`mesh_forces`) and the involute contact (:mod:`mbsim.contacts.involute_kernel`)."""
    j = int(table[c, C_J])
    k = int(table[c, C_K])
    lam = pair_compliance(pc, x1, y1, th1 + j * g.pitch1 + g.dev1[j], x2, y2, th2 + k * g.pitch2 + g.dev2[k],
                          table[c, C_PX], table[c, C_PY], table[c, C_FX], table[c, C_FY])
    return (-table[c, C_GAP] + beta * closing) / lam


@register_jitable
def mesh_forces(g, pc, x1, y1, th1, v1x, v1y, w1, x2, y2, th2, v2x, v2y, w2, window, beta, table, out, slack, acc):
    """The tooth forces between W (centre ``(x1, y1)``, turn ``th1``, velocity ``(v1x, v1y)``, angular velocity
    ``w1``) and one plate's gear (centre ``(x2, y2)``, tooth 0 turned by ``th2``, ``(v2x, v2y)``, ``w2``) into
    ``out`` (6,): force on W (x, y), torque on W about its centre, torque on the plate about its gear centre, the
    sum of the contact normal forces, the contacts carrying load. ``table``: scratch (PAIR_MAX_CONTACTS,
    N_COLUMNS). ``slack`` (2, z1), ``acc``: the exact skipping of teeth that cannot touch
    (:func:`reducer.tooth_contact.mesh_contacts`; ``acc < 0`` examines every tooth of the window).

    The LTCA's pair law with the dynamic approach in place of the static one: every contact of the window
    (:func:`reducer.tooth_contact.mesh_contacts`: both flanks, tip edges, exact gaps at the pose) with a negative
    gap carries ``F = (-gap + beta v_c) / lambda`` along its normal when that is positive, ``lambda`` the pair
    compliance at the point (:func:`reducer.compliance.pair_compliance`), ``v_c`` the closing speed of the two
    material points, ``beta`` (s) the damping per unit stiffness (:func:`reducer.mesh.damping_per_stiffness`). The
    same law as the involute contact of :mod:`mbsim.contacts.involute_kernel`, which applies it to MuJoCo's bodies."""
    for q in range(6):
        out[q] = 0.0
    win = np.empty((2, 2), dtype=np.int64)
    mesh_window(g, x1, y1, th1, x2, y2, window, win)
    nc = mesh_contacts(g, x1, y1, th1, x2, y2, th2, win, 0.0, table, slack, acc)
    for c in range(nc):
        if table[c, C_GAP] >= 0.0:
            continue
        px, py = table[c, C_PX], table[c, C_PY]
        fx, fy = table[c, C_FX], table[c, C_FY]
        u1x, u1y = v1x - w1 * (py - y1), v1y + w1 * (px - x1)
        u2x, u2y = v2x - w2 * (py - y2), v2y + w2 * (px - x2)
        closing = -((u1x - u2x) * fx + (u1y - u2y) * fy)
        f = contact_load(g, pc, table, c, x1, y1, th1, x2, y2, th2, closing, beta)
        if f <= 0.0:
            continue
        out[0] += f * fx
        out[1] += f * fy
        out[2] += f * table[c, C_ARM1]
        out[3] += f * table[c, C_ARM2]
        out[4] += f
        out[5] += 1.0


PAIR_REUSE_TRAVEL = 1e-9
"""Relative travel (m, :func:`mesh_travel` times ``PAIR_SLACK_SAFETY``) below which the lumped mesh evaluates the
contacts of its last full call at the new pose (:func:`table_mesh_forces`) instead of finding them again."""
PAIR_TABLE_COLUMNS = N_COLUMNS + 1
"""Columns of a kept contact table (:func:`kept_mesh_forces`): the contact table's and the pair compliance."""


@register_jitable
def kept_mesh_forces(g, pc, x1, y1, th1, v1x, v1y, w1, x2, y2, th2, v2x, v2y, w2, window, beta, table, out, slack,
                     acc):
    """:func:`mesh_forces`, keeping its contacts: ``table`` (PAIR_MAX_CONTACTS, PAIR_TABLE_COLUMNS) holds, per
    contact with ``gap <= 0``, its row of :func:`reducer.tooth_contact.mesh_contacts` and its pair compliance in
    the last column; returns their number. The same forces as :func:`mesh_forces` (the same operations)."""
    for q in range(6):
        out[q] = 0.0
    win = np.empty((2, 2), dtype=np.int64)
    mesh_window(g, x1, y1, th1, x2, y2, window, win)
    nc = mesh_contacts(g, x1, y1, th1, x2, y2, th2, win, 0.0, table, slack, acc)
    for c in range(nc):
        j = int(table[c, C_J])
        k = int(table[c, C_K])
        px, py = table[c, C_PX], table[c, C_PY]
        fx, fy = table[c, C_FX], table[c, C_FY]
        lam = pair_compliance(pc, x1, y1, th1 + j * g.pitch1 + g.dev1[j], x2, y2, th2 + k * g.pitch2 + g.dev2[k],
                              px, py, fx, fy)
        table[c, N_COLUMNS] = lam
        if table[c, C_GAP] >= 0.0:
            continue
        u1x, u1y = v1x - w1 * (py - y1), v1y + w1 * (px - x1)
        u2x, u2y = v2x - w2 * (py - y2), v2y + w2 * (px - x2)
        closing = -((u1x - u2x) * fx + (u1y - u2y) * fy)
        f = (-table[c, C_GAP] + beta * closing) / lam
        if f <= 0.0:
            continue
        out[0] += f * fx
        out[1] += f * fy
        out[2] += f * table[c, C_ARM1]
        out[3] += f * table[c, C_ARM2]
        out[4] += f
        out[5] += 1.0
    return nc


@register_jitable(_nrt=False)
def table_mesh_forces(table, nc, ref, x1, y1, th1, v1x, v1y, w1, x2, y2, th2, v2x, v2y, w2, beta, out):
    """The forces of :func:`mesh_forces` at a pose within :data:`PAIR_REUSE_TRAVEL` of the pose ``ref`` (6,: x1, y1,
    th1, x2, y2, th2) where :func:`kept_mesh_forces` kept the ``nc`` contacts of ``table``: each gap moved to first
    order, ``gap + (d1 - d2) . f`` (``d1``, ``d2`` the displacements of the two bodies' material points at the
    contact, ``f`` its normal), the contact point, normal, arms and compliance those of ``ref``. The gaps' error is
    second order in the travel; the compliance held at the kept point errs to first order (its change along the
    profile over the travel: about 1e-8 of a force at PAIR_REUSE_TRAVEL, 1e-3 of its change,
    tests/lumped/test_ltca_pairs.py); a contact that was open at ``ref`` is not seen until the next full call (its
    force is at most the pair stiffness times the travel)."""
    for q in range(6):
        out[q] = 0.0
    dx1, dy1, dth1 = x1 - ref[0], y1 - ref[1], th1 - ref[2]
    dx2, dy2, dth2 = x2 - ref[3], y2 - ref[4], th2 - ref[5]
    for c in range(nc):
        px, py = table[c, C_PX], table[c, C_PY]
        fx, fy = table[c, C_FX], table[c, C_FY]
        d1x, d1y = dx1 - dth1 * (py - ref[1]), dy1 + dth1 * (px - ref[0])
        d2x, d2y = dx2 - dth2 * (py - ref[4]), dy2 + dth2 * (px - ref[3])
        gap = table[c, C_GAP] + (d1x - d2x) * fx + (d1y - d2y) * fy
        if gap >= 0.0:
            continue
        u1x, u1y = v1x - w1 * (py - y1), v1y + w1 * (px - x1)
        u2x, u2y = v2x - w2 * (py - y2), v2y + w2 * (px - x2)
        closing = -((u1x - u2x) * fx + (u1y - u2y) * fy)
        f = (-gap + beta * closing) / table[c, N_COLUMNS]
        if f <= 0.0:
            continue
        out[0] += f * fx
        out[1] += f * fy
        out[2] += f * table[c, C_ARM1]
        out[3] += f * table[c, C_ARM2]
        out[4] += f
        out[5] += 1.0


@njit(cache=True)
def static_mesh_forces(g, pc, x1, y1, th1, plates, window):
    """:func:`mesh_forces` at rest for each plate: ``plates`` (N, 3) gear centres and turns, W at ``(x1, y1)``
    turned by ``th1``; returns (N, 6) (the columns of :func:`mesh_forces`). The quasi-static reference
    (:mod:`comparison.statics`) solves its equilibrium with it."""
    n = plates.shape[0]
    res = np.zeros((n, 6))
    table = np.empty((PAIR_MAX_CONTACTS, N_COLUMNS))
    out = np.zeros(6)
    no_slack = np.zeros((2, 1))
    for i in range(n):
        mesh_forces(g, pc, x1, y1, th1, 0.0, 0.0, 0.0, plates[i, 0], plates[i, 1], plates[i, 2], 0.0, 0.0, 0.0,
                    window, 0.0, table, out, no_slack, -1.0)
        res[i] = out
    return res


@register_jitable
def mesh_forces_fe(g, law, x1, y1, th1, v1x, v1y, w1, x2, y2, th2, v2x, v2y, w2, window, beta, table, out, slack,
                   acc):
    """:func:`mesh_forces` with the FE-informed pair law (``law`` a :class:`reducer.compliance.FEPairLaw` in
    place of the potential-energy compliance): the same arguments, the same ``out`` columns.

    Each contact of the window with a negative gap carries ``F_c = Phi_c(delta_c) (1 + beta v_c / delta_c)`` with
    ``delta_c = -gap_c - sum_d K_cd F_d`` (the coupling of the other loaded contacts), ``Phi_c`` the FE single-pair
    law at its position, ``v_c`` the closing speed and ``beta`` the damping per unit stiffness as in
    :func:`contact_load`, here per unit of the pair's secant stiffness ``Phi_c / delta_c`` (the potential-energy
    law's one stiffness; the tangent would jump at the law's tabulated loads, and the damping force with it, which
    leaves the loads with no solution there): a small piecewise-smooth system, solved by Newton's method
    (:func:`_fe_newton`). The lumped mesh's with the FE pair law (through :func:`kept_mesh_forces_fe_into`), the
    statics' (:func:`static_mesh_forces_fe`) and the involute contact's (through :func:`fe_loads_into`). This form
    allocates its scratch per call; :func:`mesh_forces_fe_into` takes it from the caller (for kernels compiled
    without reference counting)."""
    scratch = fe_scratch(FE_MAX_CLOSED)
    mesh_forces_fe_into(g, law, x1, y1, th1, v1x, v1y, w1, x2, y2, th2, v2x, v2y, w2, window, beta, table, out,
                        slack, acc, np.empty((2, 2), dtype=np.int64), scratch[0], scratch[1], scratch[2], scratch[3],
                        scratch[4])


FE_MAX_CLOSED = 64
"""Closed contacts of one plate that :func:`fe_scratch`'s default holds (the shipped designs close 3-8 at 2.7x their
load; more is refused, never truncated)."""
FE_LINE_ROWS = 12
"""Rows per contact of the Newton solve's law lines (:func:`_fe_law_line_into`): the line's approach interval, the
weight between the two position rows, each row's piece, the slope, and the two rows."""
FE_SCRATCH_ROWS = 6 + FE_LINE_ROWS
"""Float rows of :func:`fe_scratch`'s vector scratch: q, p, closing, loads, residual, slope (the coupling's phase
weights share the residual's row: they are used before it), then the Newton solve's law lines."""


@register_jitable
def fe_scratch(n):
    """The scratch of :func:`mesh_forces_fe_into` for up to ``n`` closed contacts: (vectors (FE_SCRATCH_ROWS, n),
    int64 (2, n), bool (n,), coupling (n, n), Jacobian (n, n))."""
    return (np.empty((FE_SCRATCH_ROWS, n)), np.empty((2, n), dtype=np.int64), np.empty(n, dtype=np.bool_),
            np.empty((n, n)), np.empty((n, n)))


@register_jitable(_nrt=False)
def closed_contacts_first(table, nc):
    """Moves the closed contacts (gap < 0) among the first ``nc`` rows of ``table`` to its top, in their order, and
    returns their number (the FE pair law's solves, here and in the involute contact, work on those rows)."""
    m = 0
    for c in range(nc):
        if table[c, C_GAP] < 0.0:
            if m != c:
                for col in range(N_COLUMNS):
                    tmp = table[m, col]
                    table[m, col] = table[c, col]
                    table[c, col] = tmp
            m += 1
    return m


@register_jitable(_nrt=False)
def fe_contact_key(table, c):
    """A closed contact's identity across calls (W tooth, plate tooth, side and kind in one integer): the FE law's
    Newton starts from the load that the contact of the same key carried at the last call."""
    return ((int(table[c, C_J]) * 4096 + int(table[c, C_K])) * 4 + int(table[c, C_SIDE]) + 1) * 8 \
        + int(table[c, C_KIND])


@register_jitable(_nrt=False)
def mesh_forces_fe_into(g, law, x1, y1, th1, v1x, v1y, w1, x2, y2, th2, v2x, v2y, w2, window, beta, table, out,
                        slack, acc, win, vec, ints, ok, K, J):
    """:func:`mesh_forces_fe` with every array owned by the caller (no allocation; :func:`fe_scratch` makes them
    once): ``win`` (2, 2) int64, ``vec`` (FE_SCRATCH_ROWS, n), ``ints`` (2, n) int64, ``ok`` (n,) bool, ``K`` and
    ``J`` (n, n), ``n`` at least the closed contacts of one plate (more raise ValueError: never a truncated sum).
    Returns the
    number ``m`` of closed contacts, left at the top of ``table`` with their positions in ``vec[0]`` (mirrored),
    ``vec[1]``, which carry in ``ok``, their loads in ``vec[3]`` and their coupling in ``K[:m, :m]``."""
    for q in range(6):
        out[q] = 0.0
    mesh_window(g, x1, y1, th1, x2, y2, window, win)
    nc = mesh_contacts(g, x1, y1, th1, x2, y2, th2, win, 0.0, table, slack, acc)
    m = closed_contacts_first(table, nc)
    if m == 0:
        return 0
    if m > K.shape[0] or m > vec.shape[1]:
        raise ValueError("reducer.ltca.mesh_forces_fe_into: more closed contacts than its scratch holds")
    closing, f = vec[2], vec[3]
    for c in range(m):
        px, py = table[c, C_PX], table[c, C_PY]
        fx, fy = table[c, C_FX], table[c, C_FY]
        u1x, u1y = v1x - w1 * (py - y1), v1y + w1 * (px - x1)
        u2x, u2y = v2x - w2 * (py - y2), v2y + w2 * (px - x2)
        closing[c] = -((u1x - u2x) * fx + (u1y - u2y) * fy)
    fe_loads_into(g, law, table, m, th1, x2 - x1, y2 - y1, beta, vec, ints, ok, K, J, False)
    _fe_sum_into(table, m, f, out)
    return m


@register_jitable(_nrt=False)
def _fe_sum_into(table, m, f, out):
    """The loads ``f`` of the ``m`` contacts at the top of ``table`` summed into ``out`` (the columns of
    :func:`mesh_forces`)."""
    for c in range(m):
        if f[c] <= 0.0:
            continue
        out[0] += f[c] * table[c, C_FX]
        out[1] += f[c] * table[c, C_FY]
        out[2] += f[c] * table[c, C_ARM1]
        out[3] += f[c] * table[c, C_ARM2]
        out[4] += f[c]
        out[5] += 1.0


FE_KEEP_ROWS = 8 + FE_LINE_ROWS
"""Rows of the kept state of :func:`kept_mesh_forces_fe_into` per contact: mirrored position, carries (0/1), load,
the row pivot of the kept Newton matrix's factorisation, the load's slope in the approach and in the closing speed,
the closing speed, the contact's key (W tooth, plate tooth, side, kind), then its law line (FE_LINE_ROWS rows,
:func:`_fe_law_line_into`); the last column of row 1 holds the count
of the kept contacts plus one (0: none kept yet), that of row 0 whether the kept Newton matrix is factorised yet
(:func:`_kept_newton_matrix`)."""


@register_jitable
def kept_fe_scratch(n_plates, n):
    """The lumped mesh's scratch of the FE pair law for ``n_plates`` plates of up to ``n`` (>= 2) closed contacts
    each, in four arrays (each array the params carry costs a reference count in every compiled call that takes
    them, docs/benchmarks.md): ``(rows, squares, ints, ok)``, float (FE_SCRATCH_ROWS + n_plates FE_KEEP_ROWS, n),
    float (2 + 2 n_plates, n, n), int64 (4, n), bool (n,); :func:`kept_fe_views` gives a plate's arrays of
    :func:`kept_mesh_forces_fe_into` as views of them."""
    return (np.zeros((FE_SCRATCH_ROWS + n_plates * FE_KEEP_ROWS, n)), np.zeros((2 + 2 * n_plates, n, n)),
            np.zeros((4, n), dtype=np.int64), np.zeros(n, dtype=np.bool_))


@register_jitable(inline='always')
def kept_fe_views(fs, i):
    """Plate ``i``'s views of :func:`kept_fe_scratch` ``fs``: ``(win, vec, ints, ok, K, J, keep, keep_K, keep_LU)``,
    :func:`fe_scratch`'s arrays ((FE_SCRATCH_ROWS, n), (2, n) int64, (n,) bool, (n, n), (n, n)), the window ``win``
    (its first two columns of two rows: :func:`mesh_window`), the plate's kept state (FE_KEEP_ROWS, n), kept coupling
    and factorised Newton matrix (n, n): slices along the first axis (contiguous views, no allocation)."""
    rows, squares, ints4, ok = fs
    n_plates = (squares.shape[0] - 2) // 2
    keep = rows[FE_SCRATCH_ROWS + i * FE_KEEP_ROWS:FE_SCRATCH_ROWS + (i + 1) * FE_KEEP_ROWS]
    return (ints4[2:4], rows[:FE_SCRATCH_ROWS], ints4[:2], ok, squares[0], squares[1], keep, squares[2 + i],
            squares[2 + n_plates + i])


@register_jitable(_nrt=False)
def kept_mesh_forces_fe_into(g, law, x1, y1, th1, v1x, v1y, w1, x2, y2, th2, v2x, v2y, w2, window, beta, table, out,
                             slack, acc, win, vec, ints, ok, K, J, keep, keep_K, keep_LU):
    """:func:`mesh_forces_fe_into`, keeping its closed contacts for :func:`table_mesh_forces_fe_into`: their rows at
    the top of ``table``, per contact in ``keep`` (FE_KEEP_ROWS, n) its mirrored position, whether it carries (the
    smallest gap of its flank), its load, a row pivot, the load's slopes in the approach and the closing speed, the
    closing speed and the contact's key; their coupling in ``keep_K`` (n, n) and the Newton matrix ``I + S K`` at
    the solution (``S`` the loads' slopes in their approach) factorised in ``keep_LU`` (n, n) by the first table call
    that needs it (:func:`_kept_newton_matrix`). Returns their number.
    Newton's method starts from the loads kept by the last call for the contacts found again (by key; a new contact
    from its uncoupled load, all of them when ``keep[1, n - 1]``, the count of the last call's contacts plus one,
    is 0): the same solution to the method's tolerance (1e-12 of the loads) as :func:`mesh_forces_fe_into`'s."""
    for q in range(6):
        out[q] = 0.0
    n_prev = int(keep[1, keep.shape[1] - 1]) - 1
    mesh_window(g, x1, y1, th1, x2, y2, window, win)
    nc = mesh_contacts(g, x1, y1, th1, x2, y2, th2, win, 0.0, table, slack, acc)
    m = closed_contacts_first(table, nc)
    keep[1, keep.shape[1] - 1] = m + 1.0
    if m == 0:
        return 0
    if m >= K.shape[0] or m >= vec.shape[1]:  # one column of keep holds the count
        raise ValueError("reducer.ltca.kept_mesh_forces_fe_into: more closed contacts than its scratch holds")
    closing, f, slope = vec[2], vec[3], vec[5]
    for c in range(m):
        px, py = table[c, C_PX], table[c, C_PY]
        fx, fy = table[c, C_FX], table[c, C_FY]
        u1x, u1y = v1x - w1 * (py - y1), v1y + w1 * (px - x1)
        u2x, u2y = v2x - w2 * (py - y2), v2y + w2 * (px - x2)
        closing[c] = -((u1x - u2x) * fx + (u1y - u2y) * fy)
        key = float(fe_contact_key(table, c))
        f[c] = 0.0
        vec[6, c], vec[7, c] = np.inf, -np.inf  # no law line
        for e in range(n_prev):
            if keep[7, e] == key:
                f[c] = keep[2, e]
                for row in range(FE_LINE_ROWS):
                    vec[6 + row, c] = keep[8 + row, e]
                break
    # from the last call's loads and law lines (a new contact from 0, its line looked up), as the involute contact's
    # step does
    fe_loads_into(g, law, table, m, th1, x2 - x1, y2 - y1, beta, vec, ints, ok, K, J, n_prev > 0, True)
    _fe_sum_into(table, m, f, out)
    for c in range(m):
        keep[0, c] = vec[0, c]
        keep[1, c] = 1.0 if ok[c] else 0.0
        keep[2, c] = f[c]
        keep[4, c] = slope[c]
        delta = -table[c, C_GAP]
        for d in range(m):
            delta -= K[c, d] * f[d]
        # dF/dv of the law at the solution: Phi beta / delta where it carries (slope > 0), else 0
        keep[5, c] = 0.0
        if slope[c] != 0.0 and delta > 0.0:
            fc, _ = _fe_law_at(law, vec[0], vec[6:], c, delta)  # pair_law_load bit for bit, from the solve's line
            keep[5, c] = fc * beta / delta
        keep[6, c] = closing[c]
        keep[7, c] = float(fe_contact_key(table, c))
        for row in range(FE_LINE_ROWS):
            keep[8 + row, c] = vec[6 + row, c]
        for d in range(m):
            keep_K[c, d] = K[c, d]
    # the Newton matrix I + S K is factorised by the first table call that needs it (_kept_newton_matrix): most full
    # calls are followed by another full call
    keep[0, keep.shape[1] - 1] = 0.0
    return m


@register_jitable(_nrt=False)
def _kept_newton_matrix(keep, keep_K, keep_LU, m):
    """The kept Newton matrix ``I + S K`` of :func:`kept_mesh_forces_fe_into`'s ``m`` contacts factorised in
    ``keep_LU`` (its pivots in ``keep[3]``) from the kept coupling ``keep_K`` and slopes ``keep[4]``, once per full
    call (``keep[0, -1]``: 1 once done): the same numbers as factorising it in the full call."""
    last = keep.shape[1] - 1
    if keep[0, last] > 0.0:
        return
    for c in range(m):
        for d in range(m):
            keep_LU[c, d] = keep[4, c] * keep_K[c, d] + (1.0 if d == c else 0.0)
    _lu_into(keep_LU, m, keep[3])
    keep[0, last] = 1.0


@register_jitable(_nrt=False)
def _lu_into(A, m, piv):
    """``A[:m, :m]`` factorised in place (Gaussian elimination with partial pivoting: L below the diagonal, U on and
    above), the row exchanged at each step in ``piv`` (floats)."""
    for k in range(m):
        p = k
        for i in range(k + 1, m):
            if abs(A[i, k]) > abs(A[p, k]):
                p = i
        piv[k] = p
        if p != k:
            for col in range(m):
                A[k, col], A[p, col] = A[p, col], A[k, col]
        for i in range(k + 1, m):
            A[i, k] /= A[k, k]
            w = A[i, k]
            for col in range(k + 1, m):
                A[i, col] -= w * A[k, col]


@register_jitable(_nrt=False)
def _lu_solve_into(A, m, piv, r):
    """``r`` overwritten with the solution of ``A x = r``, ``A`` factorised by :func:`_lu_into`."""
    for k in range(m):
        p = int(piv[k])
        if p != k:
            r[k], r[p] = r[p], r[k]
        for i in range(k + 1, m):
            r[i] -= A[i, k] * r[k]
    for k in range(m - 1, -1, -1):
        acc = r[k]
        for col in range(k + 1, m):
            acc -= A[k, col] * r[col]
        r[k] = acc / A[k, k]


@register_jitable(_nrt=False)
def table_mesh_forces_fe_into(law, table, nc, ref, x1, y1, th1, v1x, v1y, w1, x2, y2, th2, v2x, v2y, w2, beta, out,
                              vec, keep, keep_K, keep_LU):
    """:func:`table_mesh_forces` for the FE pair law: the ``nc`` contacts that :func:`kept_mesh_forces_fe_into` kept
    at the poses ``ref``, each gap moved to first order as there, their closing speeds at the new state, their
    positions, which carry and their coupling those of ``ref`` (the positions move by the travel over a pitch,
    below 1e-6 of a pitch at PAIR_REUSE_TRAVEL); their loads one Newton step from the kept ones with the kept
    factorised Newton matrix (the residual of the law at the new gaps and speeds exact; the step's error second
    order in the travel, as the potential-energy table's gaps are). Scratch ``vec`` as :func:`mesh_forces_fe_into`
    (its residual row only: one pass over the contacts, no state written but the kept factorisation)."""
    for q in range(6):
        out[q] = 0.0
    if nc == 0:
        return
    dx1, dy1, dth1 = x1 - ref[0], y1 - ref[1], th1 - ref[2]
    dx2, dy2, dth2 = x2 - ref[3], y2 - ref[4], th2 - ref[5]
    r = vec[4]
    # the law's residual at the kept loads, to first order in the gaps' and speeds' changes (it is 0 at the kept
    # state: the loads solve it there to 1e-12); one pass, nothing stored but the residual
    for c in range(nc):
        px, py = table[c, C_PX], table[c, C_PY]
        fx, fy = table[c, C_FX], table[c, C_FY]
        d1x, d1y = dx1 - dth1 * (py - ref[1]), dy1 + dth1 * (px - ref[0])
        d2x, d2y = dx2 - dth2 * (py - ref[4]), dy2 + dth2 * (px - ref[3])
        g0 = table[c, C_GAP]
        gap = g0 + (d1x - d2x) * fx + (d1y - d2y) * fy
        u1x, u1y = v1x - w1 * (py - y1), v1y + w1 * (px - x1)
        u2x, u2y = v2x - w2 * (py - y2), v2y + w2 * (px - x2)
        closing = -((u1x - u2x) * fx + (u1y - u2y) * fy)
        r[c] = keep[4, c] * (gap - g0) - keep[5, c] * (closing - keep[6, c])
    _kept_newton_matrix(keep, keep_K, keep_LU, nc)
    _lu_solve_into(keep_LU, nc, keep[3], r)
    for c in range(nc):
        f = max(keep[2, c] - r[c], 0.0)
        if f <= 0.0:
            continue
        out[0] += f * table[c, C_FX]
        out[1] += f * table[c, C_FY]
        out[2] += f * table[c, C_ARM1]
        out[3] += f * table[c, C_ARM2]
        out[4] += f
        out[5] += 1.0


@register_jitable(_nrt=False)
def _fe_residual_into(law, q, K, table, closing, beta, ok, m, f, r):
    """``r_c = f_c - max(0, Phi_c(delta_c) (1 + beta v_c / delta_c))`` of the loads ``f`` (the law of
    :func:`_fe_newton_into`)."""
    for c in range(m):
        delta = -table[c, C_GAP]
        for d in range(m):
            delta -= K[c, d] * f[d]
        g = 0.0
        if ok[c]:
            fc, _ = pair_law_load(law, q[c], delta)
            if fc > 0.0:
                g = max(fc * (1.0 + beta * closing[c] / delta), 0.0)
        r[c] = f[c] - g


@register_jitable(_nrt=False)
def fe_loads_into(g, law, table, m, th1, dx, dy, beta, vec, ints, ok, K, J, warm=False, lines=False):
    """The loads of the ``m`` closed contacts at the top of ``table`` under the FE pair law with its coupling, into
    ``vec[3]`` (0 where a contact carries none), their closing speeds given in ``vec[2]``; ``(dx, dy)`` the plate's
    gear centre from W's, ``th1`` W's turn; scratch as :func:`mesh_forces_fe_into` (``m`` within it: the caller
    checks). ``warm``: Newton's method starts from the loads the caller put in ``vec[3]`` (the previous step's)
    instead of the uncoupled ones; the solution is the same to the method's tolerance (1e-12 of the loads).
    ``lines``: the law lines the caller put in ``vec[6:]`` (those of a call at other positions, by contact) are
    moved to the new positions and used (:func:`_fe_law_lines_moved`: the same loads bit for bit, fewer lookups).
    The per-contact law of the involute kernel and of :func:`mesh_forces_fe_into`."""
    q, p, closing, f, r, slope = vec[0], vec[1], vec[2], vec[3], vec[4], vec[5]
    _fe_rows_into(g, m, table, th1, dx, dy, q, p, ok)  # positions relative to W's centre
    if lines:
        _fe_law_lines_moved(law, q, vec[6:], m)
    _fe_coupling_into(law, table, m, p, ok, K, ints[0], r, ints[1])
    _fe_newton_into(law, q, K, table, closing, beta, ok, m, f, J, r, slope, warm, vec[6:], lines)


@register_jitable
def _fe_newton(law, q, K, table, closing, beta, ok, m, f):
    """Loads ``f`` (m,) with ``f_c = max(0, Phi_c(delta_c) (1 + beta v_c / delta_c))``, ``delta_c = -gap_c - sum_d
    K_cd f_d`` (the damping at the pair's secant stiffness ``Phi_c / delta_c``): Newton's method with the exact
    derivative, from the uncoupled loads; Gaussian elimination in place."""
    J = np.empty((m, m))
    r = np.empty(m)
    slope = np.empty(m)
    _fe_newton_into(law, q, K, table, closing, beta, ok, m, f, J, r, slope, False, np.empty((FE_LINE_ROWS, m)))


@register_jitable(_nrt=False)
def _fe_law_line_into(law, qc, delta, L, c):
    """:func:`reducer.compliance.pair_law_load` ``(law, qc, delta)`` (the same load and slope, bit for bit), keeping
    in column ``c`` of ``L`` (FE_LINE_ROWS, n) the law as a line around ``delta`` (:func:`_fe_law_at` then gives the
    law at another approach in that line's interval without the position lookup and the binary searches): the
    interval, the weight between the two position rows and each row's piece (:func:`law_segment`), the
    slope."""
    i0, i1, w = law_rows(law, qc)
    lo0, hi0, f0, s0, a0, k0 = law_segment(law, i0, delta)
    lo1, hi1, f1, s1, a1, k1 = law_segment(law, i1, delta)
    L[0, c] = max(lo0, lo1)
    L[1, c] = min(hi0, hi1)
    L[2, c], L[3, c], L[4, c], L[5, c], L[6, c], L[7, c], L[8, c] = w, f0, s0, a0, f1, s1, a1
    L[10, c], L[11, c] = i0, i1
    # one row (w = 0; the position at or beyond the table's ends): (1 - 0) f0 + 0 f1 is f0, bit for bit
    k = (1.0 - w) * k0 + w * k1
    L[9, c] = k
    return (1.0 - w) * (f0 + s0 * (delta - a0)) + w * (f1 + s1 * (delta - a1)), k


@register_jitable(_nrt=False)
def _fe_law_lines_moved(law, q, L, m):
    """The law lines of ``L``'s first ``m`` columns (kept from a call at other positions) made those of the positions
    ``q``: a line whose position lies between the same two tabulated rows keeps its pieces (they depend only on the
    row and the approach's interval) with the weight and the slope of the new position, bit for bit those of
    :func:`_fe_law_line_into` there (a piece's slope is the one it reports, except below zero approach, whose lines
    are dropped); any other is dropped (looked up at its first use)."""
    for c in range(m):
        if not L[0, c] < L[1, c] or L[0, c] == -np.inf:
            L[0, c], L[1, c] = np.inf, -np.inf
            continue
        i0, i1, w = law_rows(law, q[c])
        if L[10, c] != i0 or L[11, c] != i1:
            L[0, c], L[1, c] = np.inf, -np.inf
            continue
        L[2, c] = w
        L[9, c] = (1.0 - w) * L[4, c] + w * L[7, c]


@register_jitable(_nrt=False)
def _fe_law_at(law, q, L, c, delta):
    """:func:`reducer.compliance.pair_law_load` ``(law, q[c], delta)``, bit for bit: from contact ``c``'s line in
    ``L`` while ``delta`` is inside its interval (within a Newton solve the approach moves by 1e-4 of itself or
    less: mostly four multiply-adds where the lookup takes two binary searches), else looked up and kept
    (:func:`_fe_law_line_into`). A column whose interval is empty (``L[0, c] = inf``) is looked up."""
    if L[0, c] < delta < L[1, c]:
        w = L[2, c]
        return (1.0 - w) * (L[3, c] + L[4, c] * (delta - L[5, c])) + w * (L[6, c] + L[7, c] * (delta - L[8, c])), \
            L[9, c]
    return _fe_law_line_into(law, q[c], delta, L, c)


@register_jitable(_nrt=False)
def _fe_newton_into(law, q, K, table, closing, beta, ok, m, f, J, r, slope, warm, L, lines=False):
    """:func:`_fe_newton` with the caller's scratch ``J`` (>= m x m), ``r``, ``slope`` and the law lines ``L``
    (FE_LINE_ROWS, >= m; :func:`_fe_law_at`: the law's loads and slopes bit for bit) (no allocation); ``warm``:
    from the loads given in ``f`` (those of contacts that cannot carry set to 0); ``lines``: from the lines given in
    ``L`` (:func:`_fe_law_lines_moved`), else none. Not converged in 30 iterations: ValueError."""
    if not lines:
        for c in range(m):
            L[0, c] = np.inf  # no line yet
            L[1, c] = -np.inf
    for c in range(m):
        if warm:
            if not ok[c] or f[c] < 0.0:
                f[c] = 0.0
            continue
        f[c] = 0.0
        if ok[c]:
            delta = -table[c, C_GAP]
            fc, kc = _fe_law_at(law, q, L, c, delta)
            f[c] = max(fc * (1.0 + beta * closing[c] / delta), 0.0) if fc > 0.0 else 0.0
    for _ in range(30):
        worst = 0.0
        scale = 0.0
        for c in range(m):
            delta = -table[c, C_GAP]
            for d in range(m):
                delta -= K[c, d] * f[d]
            fc, kc = _fe_law_at(law, q, L, c, delta)
            on = ok[c] and fc > 0.0  # then delta > 0 (the law carries only a positive approach)
            g = 0.0
            if on:
                # the damping beta times the pair's secant stiffness F/delta: continuous in the approach (the
                # tangent k_c jumps at the law's tabulated loads, and beta k_c v_c with it: no solution there)
                bv = beta * closing[c] / delta
                g = fc * (1.0 + bv)
                on = g > 0.0
                slope[c] = kc * (1.0 + bv) - fc * bv / delta if on else 0.0
            else:
                slope[c] = 0.0
            r[c] = f[c] - (g if on else 0.0)
            worst = max(worst, abs(r[c]))
            scale = max(scale, abs(f[c]), abs(g) if on else 0.0)
        if worst <= 1e-12 * scale:
            return
        for c in range(m):
            for d in range(m):
                J[c, d] = slope[c] * K[c, d] + (1.0 if d == c else 0.0)
        # solve J dx = r in place (partial pivoting), then f -= dx
        for k in range(m):
            piv = k
            for i in range(k + 1, m):
                if abs(J[i, k]) > abs(J[piv, k]):
                    piv = i
            if piv != k:
                for col in range(m):
                    J[k, col], J[piv, col] = J[piv, col], J[k, col]
                r[k], r[piv] = r[piv], r[k]
            for i in range(k + 1, m):
                w = J[i, k] / J[k, k]
                for col in range(k, m):
                    J[i, col] -= w * J[k, col]
                r[i] -= w * r[k]
        for k in range(m - 1, -1, -1):
            acc = r[k]
            for col in range(k + 1, m):
                acc -= J[k, col] * r[col]
            r[k] = acc / J[k, k]
        for c in range(m):
            f[c] = max(f[c] - r[c], 0.0)
    # piecewise-linear Newton converges in a few iterations (docs/fe-validation.md); a cycle between active sets
    # would leave loads that solve nothing: refused rather than returned
    raise ValueError("reducer.ltca: the FE pair law's Newton iteration did not reach 1e-12 of the loads in 30 "
                     "iterations (a cycle between contact sets)")


@njit(cache=True)
def static_mesh_forces_fe(g, law, x1, y1, th1, plates, window):
    """:func:`static_mesh_forces` with the FE-informed pair law (:func:`mesh_forces_fe`)."""
    n = plates.shape[0]
    res = np.zeros((n, 6))
    table = np.empty((PAIR_MAX_CONTACTS, N_COLUMNS))
    out = np.zeros(6)
    no_slack = np.zeros((2, 1))
    win = np.empty((2, 2), dtype=np.int64)
    vec, ints, ok, K, J = fe_scratch(FE_MAX_CLOSED)
    for i in range(n):
        mesh_forces_fe_into(g, law, x1, y1, th1, 0.0, 0.0, 0.0, plates[i, 0], plates[i, 1], plates[i, 2], 0.0, 0.0,
                            0.0, window, 0.0, table, out, no_slack, -1.0, win, vec, ints, ok, K, J)
        res[i] = out
    return res

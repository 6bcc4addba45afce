"""FE-LTCA: the loaded tooth contact analysis of W with one ring plate on two elastic FE bodies, and its
comparison with the analytic LTCA of :mod:`reducer.ltca`.

The positions, loads, poses and outputs are those of :mod:`reducer.ltca` (plate 0 held at its nominal pose at crank
angle ``theta_c``, W turned by ``dtheta``; torque per plate; TE ``r_b1 dtheta``; secant and tangent mesh stiffness
along the line of action): only the tooth-pair physics differs. Here each body is an FE body (:mod:`fe.body`: W to
its bore, the ring to its outer extent, both clamped there), the contact points are W's flank nodes and the plate's
tip corners with their exact separations (:mod:`fe.contact`), and the contact loads solve the frictionless contact
problem with the compliance of the bodies, the coupling of neighbouring teeth through the rim and body included.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from fe import contact as fc
from fe.body import BodyOptions, GearBodyTables, gear_body_tables
from reducer import ltca as altca
from reducer import tooth_contact as tc
from reducer.errors import DesignError, SolverError

COMPARISON_TORQUES_NM = (275.0, 550.0, 1100.0, 1650.0)
"""Output torques (N m) of the comparison, shared equally by the plates as in ``threering ltca`` (docs/ltca.md: the
case's 1100 N m is carried by 4-5 pairs on each plate)."""
GAP_CUTOFF_MIN_M = 30e-6
"""Contact points whose rigid gap exceeds max(this, ``GAP_CUTOFF_TE_FACTOR`` x the analytic TE at the largest
load) are left out. The solution checks that every left-out point stays open at the solved turn by at least
``GAP_MARGIN_FRACTION`` of the FE's largest TE (and 5 um); else the cutoff is widened to that reach plus the margin
and the position solved again. Why a check on the rigid gap suffices: the contact loads only push the bodies
apart at the other points of the window (the compliance's entries are positive), so a point open at the rigid
pose stays open."""
GAP_CUTOFF_TE_FACTOR = 2.5
"""The FE's loaded TE is 1.3-2x the analytic one on the shipped designs (docs/fe-validation.md): 2.5x keeps the
first window wide enough for both, so the position is solved once."""
GAP_MARGIN_FRACTION = 0.25


@dataclass(frozen=True)
class FEModel:
    """The FE bodies of a design's pair and the analytic model whose geometry and poses they share."""

    design_name: str
    analytic: altca.LTCAModel
    w: GearBodyTables
    plate: GearBodyTables
    options: BodyOptions
    rho_w: tuple  # (rho_F1, rho_a1) W's active flank in roll length
    rho_p: tuple  # (rho_a2, rho_F2)


def fe_model(design, *, options: BodyOptions | None = None, cache: bool = True, progress=None,
             support_radii: tuple[float | None, float | None] = (None, None)) -> FEModel:
    """Build (or read from the cache) both bodies' influence tables for ``design``. ``support_radii`` (m): where W
    and the plate are held, in place of the design's ``body_radius`` (None: the design's; the sensitivity study
    of docs/fe-validation.md)."""
    options = BodyOptions() if options is None else options
    E, nu = design.material.youngs_modulus_Pa, design.material.poisson_ratio
    b = min(design.output_gear.face_width_m, design.plate_gear.face_width_m)
    w = gear_body_tables(design.output_gear, youngs=E, poisson=nu, thickness=b, opts=options, cache=cache,
                         progress=progress, support_radius=support_radii[0])
    p = gear_body_tables(design.plate_gear, youngs=E, poisson=nu, thickness=b, opts=options, cache=cache,
                         progress=progress, support_radius=support_radii[1])
    m = altca.design_model(design)
    g = m.geometry
    return FEModel(design_name=design.name, analytic=m, w=w, plate=p, options=options,
                   rho_w=(g.rb1 * g.uF1, g.rb1 * g.ua1), rho_p=(g.rb2 * g.ua2, g.rb2 * g.uF2))


# ---------------------------------------------------------------------------------------------------------------
# Contact points of a position
# ---------------------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Slaves:
    """The contact points examined at one position: W nodes ``(j, side, node)`` and plate corners ``(k, side)``."""

    w_tooth: np.ndarray
    w_side: np.ndarray
    w_node: np.ndarray
    c_tooth: np.ndarray
    c_side: np.ndarray


def _pose(model: FEModel, theta_c: float, dtheta: float):
    m = model.analytic
    x2, y2 = m.a_w * math.cos(theta_c), m.a_w * math.sin(theta_c)
    return 0.0, 0.0, m.ratio * theta_c + dtheta, x2, y2, m.gamma0


def rows_at(model: FEModel, slaves: Slaves, theta_c: float, dtheta: float) -> fc.Rows:
    """The contact rows of ``slaves`` with W turned by ``dtheta`` (exact gaps at that pose; invalid feet: NaN gap)."""
    g = model.analytic.geometry
    x1, y1, th1, x2, y2, th2 = _pose(model, theta_c, dtheta)
    parts = []
    # --- W nodes against the plate's flank of the same side (drive: W left +1 / plate right -1)
    for s1 in (1, -1):
        sel = slaves.w_side == s1
        if not np.any(sel):
            continue
        j, node = slaves.w_tooth[sel], slaves.w_node[sel]
        loc = model.w.flank_points[s1][node]
        ang = th1 + j * g.pitch1 + g.dev1[j]
        c, s = np.cos(ang), np.sin(ang)
        px = x1 + c * loc[:, 0] - s * loc[:, 1]
        py = y1 + s * loc[:, 0] + c * loc[:, 1]
        s2 = -s1
        sigma, cc = fc.family(True, s2, g.psib2)
        gap, k, u, foot, fb = fc.involute_distance(px, py, x2, y2, g.rb2, th2, g.pitch2, g.z2, sigma, cc, True,
                                                   g.dev2)
        rho1 = model.w.flank_rho[s1][node]
        rho2 = g.rb2 * u
        ok = (u >= g.uc2 - 1e-12) & (u <= g.uF2 + 1e-12) & np.isfinite(gap)
        gap = gap - fc.modification(rho1, g.rb1 * g.uF1, g.rb1 * g.ua1, g.slope, g.relief1, g.relief_len1) \
            - fc.modification(rho2, g.rb2 * g.uF2, g.rb2 * g.ua2, g.slope, g.relief2, g.relief_len2)
        gap = np.where(ok, gap, np.nan)
        f = -fb  # force on W
        arm = (px - x1) * f[:, 1] - (py - y1) * f[:, 0]
        n = len(gap)
        parts.append(fc.Rows(gap=gap, force=f, arm=arm, point=np.column_stack([px, py]), w_tooth=j,
                             w_side=np.full(n, s1), w_rho=rho1, w_node=node, p_tooth=k, p_side=np.full(n, s2),
                             p_rho=rho2, p_node=np.full(n, -1), kind=np.zeros(n, dtype=np.int64)))
    # --- the plate's tip corners against W's flank (plate right -1 / W left +1 on the drive side)
    for s2 in (1, -1):
        sel = slaves.c_side == s2
        if not np.any(sel):
            continue
        k = slaves.c_tooth[sel]
        rp = model.plate.flank_points[s2][0]  # the corner: the plate flank's smallest roll length
        ang = th2 + k * g.pitch2 + g.dev2[k]
        c, s = np.cos(ang), np.sin(ang)
        qx = x2 + c * rp[0] - s * rp[1]
        qy = y2 + s * rp[0] + c * rp[1]
        s1 = -s2
        sigma, cc = fc.family(False, s1, g.psib1)
        gap, j, u, foot, fb = fc.involute_distance(qx, qy, x1, y1, g.rb1, th1, g.pitch1, g.z1, sigma, cc, False,
                                                   g.dev1)
        rho1 = g.rb1 * u
        rho2 = np.full(len(k), model.plate.flank_rho[s2][0])
        ok = (u >= g.uF1 - 1e-12) & (u <= g.uc1 + 1e-12) & np.isfinite(gap)
        gap = gap - fc.modification(rho1, g.rb1 * g.uF1, g.rb1 * g.ua1, g.slope, g.relief1, g.relief_len1) \
            - fc.modification(rho2, g.rb2 * g.uF2, g.rb2 * g.ua2, g.slope, g.relief2, g.relief_len2)
        gap = np.where(ok, gap, np.nan)
        f = fb  # force on W
        arm = (foot[:, 0] - x1) * f[:, 1] - (foot[:, 1] - y1) * f[:, 0]
        n = len(gap)
        parts.append(fc.Rows(gap=gap, force=f, arm=arm, point=foot, w_tooth=j, w_side=np.full(n, s1), w_rho=rho1,
                             w_node=np.full(n, -1), p_tooth=k, p_side=np.full(n, s2), p_rho=rho2,
                             p_node=np.zeros(n, dtype=np.int64), kind=np.full(n, 2, dtype=np.int64)))
    return fc.Rows.concat(parts)


def candidate_slaves(model: FEModel, theta_c: float, dtheta: float, cutoff: float) -> Slaves:
    """Every W flank node and plate corner of the teeth near the mesh whose gap at W's turn ``dtheta`` is below
    ``cutoff`` (m)."""
    m = model.analytic
    g = m.geometry
    pose = _pose(model, theta_c, dtheta)
    table = tc.contacts(g, pose, gap_max=max(cutoff, 50e-6) + 100e-6)
    teeth_w = sorted({int(j) % g.z1 for j in table[:, tc.C_J]} | {int(j + d) % g.z1 for j in table[:, tc.C_J]
                                                                    for d in (-1, 1)})
    teeth_p = sorted({int(k) % g.z2 for k in table[:, tc.C_K]} | {int(k + d) % g.z2 for k in table[:, tc.C_K]
                                                                    for d in (-1, 1)})
    wt, ws, wn = [], [], []
    for s1 in (1, -1):
        nn = len(model.w.flank_rho[s1])
        for j in teeth_w:
            wt.append(np.full(nn, j))
            ws.append(np.full(nn, s1))
            wn.append(np.arange(nn))
    ct = np.array([k for _ in (1, -1) for k in teeth_p], dtype=np.int64)
    cs = np.array([s for s in (1, -1) for _ in teeth_p], dtype=np.int64)
    all_ = Slaves(np.concatenate(wt), np.concatenate(ws), np.concatenate(wn), ct, cs)
    rows = rows_at(model, all_, theta_c, dtheta)
    keep = np.isfinite(rows.gap) & (rows.gap <= cutoff)
    nw = len(all_.w_tooth)
    kw, kc = keep[:nw], keep[nw:]
    return Slaves(all_.w_tooth[kw], all_.w_side[kw], all_.w_node[kw], all_.c_tooth[kc], all_.c_side[kc])


# ---------------------------------------------------------------------------------------------------------------
# One position, several loads
# ---------------------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class FEPosition:
    """FE-LTCA at one crank angle for each torque: ``dtheta`` (n_t,) rad, ``te`` (n_t,) m, ``k_tangent`` (n_t,) N/m,
    ``pairs`` (n_t,), ``pair_share`` [per torque: {(j, k): share of the torque}], ``rows`` (the contact points),
    ``loads`` [per torque: (n_rows,) N], ``te0`` m (first contact, no load)."""

    theta_c: float
    torque: np.ndarray
    dtheta: np.ndarray
    te: np.ndarray
    k_tangent: np.ndarray
    pairs: np.ndarray
    pair_share: list
    rows: fc.Rows
    loads: list
    te0: float
    n_rows: int = field(default=0)
    cutoff: float = field(default=0.0)  # m: the rigid-gap window of the contact points (GAP_CUTOFF_MIN_M)


def solve_position(model: FEModel, theta_c: float, torques, *, max_rounds: int = 6) -> FEPosition:
    """FE-LTCA at crank angle ``theta_c`` (rad) for the per-plate ``torques`` (N m): one compliance matrix for all
    torques (the contact points of the largest), the gaps evaluated again at each solved pose."""
    torques = np.atleast_1d(np.asarray(torques, dtype=float))
    if not np.all(np.isfinite(torques)) or np.any(torques <= 0):
        raise DesignError(f"torque: {torques.tolist()} is not allowed; every value must be finite and > 0 (N m)")
    a = model.analytic
    rb1 = a.rb1
    guess = [altca.solve_position(a, theta_c, t) for t in torques]
    te_max = max(s.te for s in guess)
    cutoff = max(GAP_CUTOFF_MIN_M, GAP_CUTOFF_TE_FACTOR * abs(te_max))
    for _attempt in range(4):
        slaves = candidate_slaves(model, theta_c, 0.0, cutoff)
        rows0 = rows_at(model, slaves, theta_c, 0.0)
        C = fc.compliance_matrix(rows0, model.w, model.plate, _pose(model, theta_c, 0.0)[2], a.gamma0)
        out = [_solve_load(model, slaves, C, theta_c, t, s.dtheta, max_rounds) for t, s in zip(torques, guess,
                                                                                                strict=True)]
        # every left-out point must stay open: its rigid gap at the solved turn is below the cutoff's reach
        worst = max(o[0] for o in out)
        reach = max(-(rows0.gap + rows0.arm * worst)[np.isfinite(rows0.gap)].min(), 0.0)
        margin = max(5e-6, GAP_MARGIN_FRACTION * reach)
        if cutoff - reach >= margin:
            break
        cutoff = reach + 2.0 * margin
    else:  # pragma: no cover - guards the cutoff
        raise SolverError(f"FE-LTCA: the contact window did not settle at crank angle {theta_c:g} rad")
    te0 = _first_contact(rows0) * rb1
    pairs, shares, loads, dth, kt = [], [], [], [], []
    for (d, p, k_t, rows), t in zip(out, torques, strict=True):
        on = p > 0
        share = {}
        for jj, kk, f, arm in zip(rows.w_tooth[on], rows.p_tooth[on], p[on], rows.arm[on], strict=True):
            share[int(jj), int(kk)] = share.get((int(jj), int(kk)), 0.0) + f * abs(arm) / t
        pairs.append(len(share))
        shares.append(share)
        loads.append(p)
        dth.append(d)
        kt.append(k_t)
    dth = np.array(dth)
    return FEPosition(theta_c=float(theta_c), torque=torques, dtheta=dth, te=rb1 * dth, k_tangent=np.array(kt),
                      pairs=np.array(pairs), pair_share=shares, rows=rows0, loads=loads, te0=te0,
                      n_rows=len(rows0), cutoff=cutoff)


def _first_contact(rows: fc.Rows) -> float:
    ok = np.isfinite(rows.gap) & (rows.arm < 0)
    return float(np.min(rows.gap[ok] / -rows.arm[ok]))


def _solve_load(model, slaves, C, theta_c, torque, d0, max_rounds):
    """(dtheta, loads, tangent stiffness, rows at the solved pose) for one torque."""
    rb1 = model.analytic.rb1
    d = float(d0)
    rows = rows_at(model, slaves, theta_c, 0.0)
    active = np.nonzero(np.isfinite(rows.gap) & (rows.gap + rows.arm * d < 0))[0]
    # the exact gaps are evaluated first at the guess: one round fewer than from the unloaded pose
    for _ in range(max_rounds):
        rows = rows_at(model, slaves, theta_c, d)
        ok = np.isfinite(rows.gap)
        gap = np.where(ok, rows.gap, 1.0)  # an invalid foot: far open
        p, dd = fc.solve_contact(gap, rows.arm, C, torque, active0=active)
        active = np.nonzero(p > 0)[0]
        d += dd
        if abs(dd) < 1e-12:
            break
    rows = rows_at(model, slaves, theta_c, d)
    gap = np.where(np.isfinite(rows.gap), rows.gap, 1.0)
    p, dd = fc.solve_contact(gap, rows.arm, C, torque, active0=active)
    d += dd
    # tangent: d(dtheta)/dT with the active set held
    act = p > 0
    idx = np.nonzero(act)[0]
    k = len(idx)
    A = np.zeros((k + 1, k + 1))
    A[:k, :k] = C[np.ix_(idx, idx)]
    A[:k, k] = rows.arm[idx]
    A[k, :k] = rows.arm[idx]
    rhs = np.zeros(k + 1)
    rhs[k] = -1.0
    ddt = np.linalg.solve(A, rhs)[k]
    k_t = 1.0 / (rb1 * rb1 * ddt)
    return d, p, k_t, rows


# ---------------------------------------------------------------------------------------------------------------
# One mesh cycle
# ---------------------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class FECycle:
    """FE-LTCA over one mesh cycle; arrays as :class:`reducer.ltca.MeshCycleLTCA` (``te``, ``k_tangent``, ``pairs``
    (n_p, n_t); ``te0`` (n_p,)), plus ``share`` [position][torque] {(j, k): share} and ``wall_s``."""

    phase: np.ndarray
    theta_c: np.ndarray
    torque: np.ndarray
    te: np.ndarray
    te0: np.ndarray
    k_tangent: np.ndarray
    pairs: np.ndarray
    share: list
    rb1: float
    wall_s: float
    positions: list

    @property
    def k_secant(self) -> np.ndarray:
        return (self.torque[None, :] / self.rb1) / (self.te - self.te0[:, None])


def mesh_cycle(model: FEModel, torques, *, n_positions: int = 16, progress=None) -> FECycle:
    """FE-LTCA at ``n_positions`` crank angles uniform over one mesh cycle and each per-plate torque (N m)."""
    if isinstance(n_positions, bool) or not isinstance(n_positions, int) or not 4 <= n_positions <= 1024:
        raise DesignError(f"positions: {n_positions!r} is not allowed; must be an integer in 4..1024")
    torques = np.atleast_1d(np.asarray(torques, dtype=float))
    thetas = np.arange(n_positions) / n_positions * 2 * math.pi / model.analytic.z2
    t0 = time.perf_counter()
    sols = []
    for th in thetas:
        sols.append(solve_position(model, float(th), torques))
        if progress is not None:
            progress(1)
    wall = time.perf_counter() - t0
    return FECycle(phase=thetas * model.analytic.z2, theta_c=thetas, torque=torques,
                   te=np.array([s.te for s in sols]), te0=np.array([s.te0 for s in sols]),
                   k_tangent=np.array([s.k_tangent for s in sols]), pairs=np.array([s.pairs for s in sols]),
                   share=[s.pair_share for s in sols], rb1=model.analytic.rb1, wall_s=wall, positions=sols)


# ---------------------------------------------------------------------------------------------------------------
# The comparison with the analytic LTCA (what `threering ltca --compliance fe` prints)
# ---------------------------------------------------------------------------------------------------------------

MESH_ORDER_LINES = (1, 2, 3)
"""Harmonics of the mesh order whose loaded-TE amplitudes are reported (peak amplitudes over one mesh cycle)."""


def mesh_order_lines(te: np.ndarray, orders=MESH_ORDER_LINES) -> np.ndarray:
    """Peak amplitudes (same unit as ``te``) of the mesh-order harmonics ``orders`` of ``te`` (n_p, ...) sampled
    uniformly over one mesh cycle (axis 0)."""
    n = te.shape[0]
    spec = np.fft.rfft(te, axis=0)
    return np.array([2.0 * np.abs(spec[h]) / n if h < n / 2 else np.nan * np.abs(spec[0]) for h in orders])


def _pair_label(model_analytic, j) -> np.ndarray:
    """W tooth ``j`` relative to the tooth facing the pitch point at crank angle 0 (a label that follows one pair
    through the cycle, as :func:`reducer.ltca.load_share_points`)."""
    z1 = model_analytic.z1
    ref = int(round(math.pi / (2 * math.pi / z1))) % z1
    return ((np.asarray(j, dtype=int) - ref + z1 // 2) % z1) - z1 // 2


def _analytic_shares(model, theta_c, torque, fe_law=None) -> dict:
    sol = (altca.solve_position(model, theta_c, torque) if fe_law is None
           else altca.solve_position_fe(model, fe_law, theta_c, torque))
    on = sol.load > 0
    out = {}
    for j, f, arm in zip(sol.contacts[on, tc.C_J], sol.load[on], sol.contacts[on, tc.C_ARM1], strict=True):
        key = int(_pair_label(model, int(j)))
        out[key] = out.get(key, 0.0) + f * abs(arm) / torque
    return out


def _summary(te, te0, kt, pairs, torque_plate, rb1) -> dict:
    ks = (torque_plate / rb1) / (te - te0)
    lines = mesh_order_lines(te) * 1e6
    return {
        "pairs_in_contact_min": int(np.min(pairs)), "pairs_in_contact_max": int(np.max(pairs)),
        "loaded_te_mean_um": float(np.mean(te) * 1e6), "loaded_te_pp_um": float(np.ptp(te) * 1e6),
        "te_mesh_order_lines_um": [float(v) for v in lines],
        "te_mesh_band_um": float(np.sqrt(np.nansum(lines**2))),
        "mesh_stiffness_secant_N_per_m": float(np.mean(ks)), "mesh_stiffness_tangent_N_per_m": float(np.mean(kt)),
    }


def pair_share_peaks(shares) -> dict:
    """``{pair label: its largest share over the cycle}`` of one model at one torque (``shares``: one dict of
    label -> share of the plate's torque per position), labels as strings in ascending order (JSON keys)."""
    peaks = {}
    for s in shares:
        for k, v in s.items():
            peaks[int(k)] = max(peaks.get(int(k), 0.0), float(v))
    return {str(k): peaks[k] for k in sorted(peaks)}


def compare_report(design, torques=COMPARISON_TORQUES_NM, *, n_positions: int = 16,
                   options: BodyOptions | None = None, progress=None, table_progress=None,
                   fe_law=None) -> dict:
    """The FE-LTCA beside the analytic LTCA of ``design`` at output torques ``torques`` (N m, shared equally by the
    plates as in ``threering ltca``) over one mesh cycle of ``n_positions``: per torque and model, pairs in contact,
    load share per pair, loaded TE (mean, peak to peak, mesh-order lines), secant and tangent mesh stiffness, and
    the FE's difference from the analytic LTCA; per-position arrays for the figures (:mod:`fe.plots`).

    ``progress(n)`` is called as positions are done, ``table_progress(n)`` as unit-load solves of the FE tables are
    done (when the tables are not cached): the tqdm bars of ``python -m fe``.

    ``fe_law`` (a :class:`reducer.compliance.FEPairLaw`, from :func:`fe.pairlaw.pair_law` of this design's FE model;
    the caller computes it, as any table reaches another module: as data): also the analytic LTCA with it
    (``compliance_model = "fe"``) under ``"analytic_fe"``, and its difference from the FE-LTCA."""
    torques = [float(t) for t in np.atleast_1d(torques)]
    if not torques or any(not math.isfinite(t) or t <= 0 for t in torques):
        raise DesignError(f"torque: {torques} is not allowed; every value must be a finite number > 0 (N m)")
    n_pl = design.layout.n_plates
    per_plate = np.array(torques) / n_pl
    t0 = time.perf_counter()
    model = fe_model(design, options=options, progress=table_progress)
    t_tables = time.perf_counter() - t0
    fe_cyc = mesh_cycle(model, per_plate, n_positions=n_positions, progress=progress)
    a = model.analytic
    t1 = time.perf_counter()
    an = altca.mesh_cycle(a, per_plate, n_positions=n_positions)
    t_an = time.perf_counter() - t1
    law, an_fe = fe_law, None
    t_an_fe = 0.0
    if law is not None:
        t1 = time.perf_counter()
        an_fe = altca.mesh_cycle(a, per_plate, n_positions=n_positions, compliance_model="fe", fe_law=law)
        t_an_fe = time.perf_counter() - t1
    rows = []
    share_fe, share_an, share_afe = [], [], []
    for b, t in enumerate(torques):
        s_fe = [{int(_pair_label(a, j)): v for (j, _k), v in fe_cyc.share[p][b].items()}
                for p in range(n_positions)]
        s_an = [_analytic_shares(a, float(th), per_plate[b]) for th in an.theta_c]
        share_fe.append(s_fe)
        share_an.append(s_an)
        fe_row = _summary(fe_cyc.te[:, b], fe_cyc.te0, fe_cyc.k_tangent[:, b], fe_cyc.pairs[:, b], per_plate[b],
                          a.rb1)
        an_row = _summary(an.te[:, b], an.te0, an.k_tangent[:, b], an.pairs[:, b], per_plate[b], a.rb1)
        fe_row["load_share_max"] = float(max(max(s.values()) for s in s_fe))
        an_row["load_share_max"] = float(max(max(s.values()) for s in s_an))
        fe_row["load_share_per_pair"] = pair_share_peaks(s_fe)
        an_row["load_share_per_pair"] = pair_share_peaks(s_an)
        diff = {k: (fe_row[k] - an_row[k]) / an_row[k] for k in ("loaded_te_mean_um", "mesh_stiffness_secant_N_per_m",
                                                                 "mesh_stiffness_tangent_N_per_m",
                                                                 "te_mesh_band_um")}
        diff["pairs_in_contact_max"] = fe_row["pairs_in_contact_max"] - an_row["pairs_in_contact_max"]
        diff["pairs_in_contact_min"] = fe_row["pairs_in_contact_min"] - an_row["pairs_in_contact_min"]
        row = {"torque_Nm": t, "torque_per_plate_Nm": float(per_plate[b]), "fe": fe_row, "analytic": an_row,
               "fe_minus_analytic_relative": diff}
        if an_fe is not None:
            afe = _summary(an_fe.te[:, b], an_fe.te0, an_fe.k_tangent[:, b], an_fe.pairs[:, b], per_plate[b], a.rb1)
            s_afe = [_analytic_shares(a, float(th), per_plate[b], law) for th in an.theta_c]
            share_afe.append(s_afe)
            afe["load_share_max"] = float(max(max(s.values()) for s in s_afe))
            afe["load_share_per_pair"] = pair_share_peaks(s_afe)
            row["analytic_fe"] = afe
            row["analytic_fe_minus_fe_relative"] = {
                k: (afe[k] - fe_row[k]) / fe_row[k] for k in ("loaded_te_mean_um", "mesh_stiffness_secant_N_per_m",
                                                               "mesh_stiffness_tangent_N_per_m", "te_mesh_band_um")}
        rows.append(row)
    return {
        "design": design.name, "positions": n_positions, "plates": n_pl,
        "fe_options": {"plane": model.options.plane, "flank_size_m": model.options.mesh.flank_size_m,
                       "base_flank_divisions": model.options.mesh.base_flank_divisions},
        "fe_tables_digest": {"output_gear": model.w.digest, "plate_gear": model.plate.digest},
        "wall_time_s": {"fe_tables": t_tables, "fe_ltca": fe_cyc.wall_s, "analytic_ltca": t_an,
                        "analytic_ltca_fe_pair_law": t_an_fe},
        "torques": rows,
        "cycle": {"phase_rad": an.phase.tolist(), "theta_c_rad": an.theta_c.tolist(),
                  "fe_te_m": fe_cyc.te.tolist(), "analytic_te_m": an.te.tolist(),
                  "fe_k_tangent_N_per_m": fe_cyc.k_tangent.tolist(),
                  "analytic_k_tangent_N_per_m": an.k_tangent.tolist(),
                  "fe_pairs": fe_cyc.pairs.tolist(), "analytic_pairs": an.pairs.tolist(),
                  **({} if an_fe is None else {"analytic_fe_te_m": an_fe.te.tolist(),
                                               "analytic_fe_k_tangent_N_per_m": an_fe.k_tangent.tolist(),
                                               "analytic_fe_pairs": an_fe.pairs.tolist(),
                                               "analytic_fe_share": [[{str(k): v for k, v in s.items()} for s in per]
                                                                     for per in share_afe]}),
                  "fe_share": [[{str(k): v for k, v in s.items()} for s in per] for per in share_fe],
                  "analytic_share": [[{str(k): v for k, v in s.items()} for s in per] for per in share_an]},
    }


def compare_table(report: dict) -> str:
    """The text table of :func:`compare_report` (FE beside analytic, one line each per torque and model, then each
    pair's largest load share over the cycle)."""
    lines = [f"FE-LTCA of {report['design']} beside the analytic LTCA: {report['positions']} positions per mesh "
             f"cycle, torque shared by {report['plates']} plates; FE {report['fe_options']['plane']}, flank elements "
             f"{report['fe_options']['flank_size_m'] * 1e6:g} um (tables {report['wall_time_s']['fe_tables']:.1f} s, "
             f"FE-LTCA {report['wall_time_s']['fe_ltca']:.1f} s)",
             f"{'torque':>7} {'model':>8} {'pairs':>5} {'share':>6} {'TE mean':>8} {'TE pp':>6} "
             f"{'lines 1/2/3':>17} {'k secant':>10} {'k tangent':>10}"]
    for r in report["torques"]:
        for which in ("fe", "analytic", "analytic_fe"):
            if which not in r:
                continue
            x = r[which]
            li = "/".join(f"{v:.3f}" for v in x["te_mesh_order_lines_um"])
            pairs = f"{x['pairs_in_contact_min']:>2}-{x['pairs_in_contact_max']:<2}"
            lines.append(f"{r['torque_Nm']:>7.0f} {which.replace('analytic_fe', 'an+FElaw'):>8} {pairs} "
                         f"{x['load_share_max']:>6.3f} {x['loaded_te_mean_um']:>8.3f} {x['loaded_te_pp_um']:>6.3f} "
                         f"{li:>17} {x['mesh_stiffness_secant_N_per_m']:>10.3e} "
                         f"{x['mesh_stiffness_tangent_N_per_m']:>10.3e}")
        d = r["fe_minus_analytic_relative"]
        lines.append(f"{'':>7} {'FE/an-1':>8} {'':>5} {'':>6} {d['loaded_te_mean_um']:>+8.1%} {'':>6} "
                     f"{d['te_mesh_band_um']:>+17.1%} {d['mesh_stiffness_secant_N_per_m']:>+10.1%} "
                     f"{d['mesh_stiffness_tangent_N_per_m']:>+10.1%}")
        if "analytic_fe_minus_fe_relative" in r:
            d = r["analytic_fe_minus_fe_relative"]
            lines.append(f"{'':>7} {'law/FE-1':>8} {'':>5} {'':>6} {d['loaded_te_mean_um']:>+8.1%} {'':>6} "
                         f"{d['te_mesh_band_um']:>+17.1%} {d['mesh_stiffness_secant_N_per_m']:>+10.1%} "
                         f"{d['mesh_stiffness_tangent_N_per_m']:>+10.1%}")
    lines.append("(N m, -, largest share of a pair, um, um, um, N/m, N/m; TE along the line of action; an+FElaw: the "
                 "analytic LTCA with the FE pair law, compliance_model = 'fe'; the 'lines' column of the relative rows "
                 "is the TE mesh band, the root sum square of the three lines)")
    lines.append("load share per pair, its largest over the cycle (pair: W tooth from the one facing the pitch point "
                 "at crank angle 0)")
    for r in report["torques"]:
        for which in ("fe", "analytic", "analytic_fe"):
            if which not in r or "load_share_per_pair" not in r[which]:
                continue
            shares = "  ".join(f"{int(k):+d}: {v:.3f}" for k, v in r[which]["load_share_per_pair"].items())
            lines.append(f"{r['torque_Nm']:>7.0f} {which.replace('analytic_fe', 'an+FElaw'):>8}  {shares}")
    return "\n".join(lines)


SENSITIVITY_FACTORS = (0.8, 1.2)
"""The sensitivity study's changes of the supports: W's assumed bore radius times these, and the ring's assumed
rim (from its root circle out to the held circle, ``body_radius``) times these and twice it."""
RIM_EXTRA_FACTORS = (2.0,)


def support_sensitivity(design, torques=COMPARISON_TORQUES_NM, *, factors=SENSITIVITY_FACTORS,
                        rim_extra=RIM_EXTRA_FACTORS, bodies=("output_gear", "plate_gear"), n_positions: int = 4,
                        options: BodyOptions | None = None) -> list[dict]:
    """The FE-LTCA's loaded TE and mesh stiffness with W held at ``factor`` times its assumed bore and, separately,
    the plate held at its root radius plus ``factor`` times its assumed rim (``body_radius`` less the root radius;
    and twice the rim), relative to the design's values: one row per body, factor and torque (means over
    ``n_positions`` positions of the mesh cycle)."""
    from reducer.gears import GearGeometry

    per_plate = np.array([float(t) for t in torques]) / design.layout.n_plates
    base = mesh_cycle(fe_model(design, options=options), per_plate, n_positions=n_positions)
    r_root = GearGeometry(design.plate_gear).root_diameter / 2
    cases = [("output_gear", f, design.output_gear.body_radius_m * f) for f in factors]
    cases += [("plate_gear", f, r_root + f * (design.plate_gear.body_radius_m - r_root))
              for f in (*factors, *rim_extra)]
    cases = [c for c in cases if c[0] in bodies]
    rows = []
    for which, f, r in cases:
        radii = (r, None) if which == "output_gear" else (None, r)
        cyc = mesh_cycle(fe_model(design, options=options, support_radii=radii), per_plate, n_positions=n_positions)
        for b, t in enumerate(torques):
            rows.append({"body": which, "support_radius_m": r, "factor": f, "torque_Nm": float(t),
                         "loaded_te_mean_rel": float(cyc.te[:, b].mean() / base.te[:, b].mean() - 1),
                         "k_secant_rel": float(cyc.k_secant[:, b].mean() / base.k_secant[:, b].mean() - 1),
                         "k_tangent_rel": float(cyc.k_tangent[:, b].mean() / base.k_tangent[:, b].mean() - 1),
                         "loaded_te_mean_um": float(cyc.te[:, b].mean() * 1e6),
                         "base_loaded_te_mean_um": float(base.te[:, b].mean() * 1e6)})
    return rows

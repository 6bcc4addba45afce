"""The FE-informed tooth-pair law of a design (``compliance_model = "fe"`` of :mod:`reducer.ltca`): tables computed
here from the FE bodies, handed to :mod:`reducer` as plain arrays by the caller (:func:`reducer.compliance.
fe_pair_law`; ``reducer`` never imports ``fe``).

What the tables hold (docs/fe-validation.md section 4)
    *The single-pair law*: one tooth pair of W and the plate loaded alone on the two FE bodies (W's flank nodes of
    that tooth against the plate's involute, the plate's tip corner against W's flank: the FE-LTCA's contact with
    every other tooth unloaded), at positions ``q`` through the mesh zone (``n_phase`` per pitch) and pair loads
    ``PAIR_LAW_LOADS_N``: the approach, minus the exact rigid gap (:mod:`reducer.tooth_contact`) of the pair's
    contact at the solved pose. It holds the pair's near field as the FE resolves it (the contact spread over the
    flank, the tooth, its fillet and rim, both bodies' torsion under the pair's own load), and its growth with
    load.
    *The coupling*: the approach of one pair's contact per unit load of another's (different teeth, or the two
    flanks of one tooth): the FE bodies' far field, the contacts at the exact points and force directions of
    :mod:`reducer.tooth_contact` (drive and coast), at ``n_phase`` phases per pitch.

The LTCA with the law superposes the two: ``F_c = Phi_c(-(g_c + a_c dtheta + sum_d K_cd F_d))``. The positions are
those of :func:`reducer.compliance.pair_position`; drive contacts at ``q = p``, coast ones at ``q = -p``
(mirror symmetry of the pair about the line of centres).

Cached as the FE tables are (:func:`fe.body.cache_dir`), keyed by both bodies' table digests, the pair's geometry
and the law's parameters.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
from pathlib import Path

import numpy as np

from fe import contact as fc
from fe import ltca as fl
from fe.body import cache_dir
from reducer import tooth_contact as tc
from reducer.compliance import FEPairLaw, fe_pair_law, pair_position
from reducer.errors import CorruptFileError, SolverError

log = logging.getLogger(__name__)

PAIR_LAW_LOADS_N = (60.0, 125.0, 250.0, 500.0, 1000.0, 2000.0, 4000.0, 8000.0)
"""Pair loads (N) of the single-pair law: the shipped designs' loaded pairs carry 100-3500 N at 275-1650 N m
(largest share 0.3-0.56 of 1550-9300 N per plate); below 60 N the law is linear from zero, above 8000 N it keeps
its last slope."""
PAIR_LAW_WINDOW = (-12, 2)
"""Drive positions ``p`` (W pitches) of the tables; loaded drive pairs lie at -10..0 on both shipped designs at
275-1650 N m; outside it, the law of the nearest end."""
COUPLING_LOAD_N = 2000.0
"""Pair load (N) whose FE load distribution over the pair's contact points weights the coupling between pairs (the
loaded pairs' mean load at 1100 N m on both shipped designs is 1000-1400 N)."""
PAIR_LAW_PHASES = 16
"""Samples per pitch (the FE-LTCA's 16 positions per mesh cycle)."""
PAIR_LAW_VERSION = "1"
FORMAT = "threering-fe-pairlaw-1"


def _pose(model, theta_c, dtheta):
    return fl._pose(model, theta_c, dtheta)


def _positions(model, theta_c, dtheta, table):
    x1, y1, th1, x2, y2, _ = _pose(model, theta_c, dtheta)
    g = model.analytic.geometry
    return np.array([pair_position(g.pitch1, th1, g.dev1[int(j)], int(j), x1, y1, x2, y2) for j in table[:, tc.C_J]])


def _pair_rows(table):
    """Index of the smallest-gap row of each (W tooth, side) of a contact table: {(j, side): row}."""
    best = {}
    for i, r in enumerate(table):
        key = (int(r[tc.C_J]), int(r[tc.C_SIDE]))
        if key not in best or r[tc.C_GAP] < table[best[key], tc.C_GAP]:
            best[key] = i
    return best


def phase_crank_angles(model, n_phase: int) -> np.ndarray:
    """Crank angles (rad) at which the teeth's positions have the fractional parts ``i / n_phase`` (one mesh cycle
    turns every position by minus one pitch)."""
    a = model.analytic
    cycle = 2 * math.pi / a.z2
    table = tc.contacts(a.geometry, _pose(model, 0.0, 0.0), gap_max=100e-6)
    p0 = float(_positions(model, 0.0, 0.0, table[:1])[0])
    eps = 1e-6
    p1 = float(_positions(model, eps * cycle, 0.0, table[:1])[0])
    rate = (p1 - p0) / eps  # pitches per mesh cycle
    if abs(abs(rate) - 1.0) > 1e-6:
        raise SolverError(f"FE pair law: the positions move {rate:g} pitches per mesh cycle; expected -1 or 1")
    f0 = p0 - math.floor(p0)
    return np.array([cycle * (((i / n_phase - f0) / rate) % 1.0) for i in range(n_phase)])


def _single_pair(model, theta_c, j, k, row, loads):
    """The drive contact of W tooth ``j`` and plate tooth ``k`` loaded alone: (approaches (m) at ``loads`` (N), its
    contact points (:class:`fe.ltca.Slaves`), their loads per unit pair load at :data:`COUPLING_LOAD_N`)."""
    g = model.analytic.geometry
    nn = len(model.w.flank_rho[1])
    slaves = fl.Slaves(np.full(nn, j), np.full(nn, 1), np.arange(nn), np.array([k]), np.array([-1]))
    rows = fl.rows_at(model, slaves, theta_c, 0.0)
    keep_w = np.isfinite(rows.gap[:nn]) & (rows.p_tooth[:nn] == k)
    keep_c = np.isfinite(rows.gap[nn:]) & (rows.w_tooth[nn:] == j)
    if not keep_w.any() and not keep_c.any():
        return None, None, None
    slaves = fl.Slaves(slaves.w_tooth[keep_w], slaves.w_side[keep_w], slaves.w_node[keep_w],
                       slaves.c_tooth[keep_c], slaves.c_side[keep_c])
    rows = fl.rows_at(model, slaves, theta_c, 0.0)
    C = fc.compliance_matrix(rows, model.w, model.plate, _pose(model, theta_c, 0.0)[2], model.analytic.gamma0)
    arm = abs(row[tc.C_ARM1])
    out = []
    d = max(row[tc.C_GAP], 0.0) / arm
    win = np.array([[j, j], [j, j]], dtype=np.int64)
    table = np.empty((16, tc.N_COLUMNS))
    solved = [(0.0, d)]  # (load, turn): the next load's guess extrapolates the last two
    dist = None
    for f in sorted({*loads, COUPLING_LOAD_N}):
        (fa, da), (fb, db) = solved[-2:] if len(solved) > 1 else (solved[0], solved[0])
        guess = db + (db - da) / (fb - fa) * (f - fb) if fb > fa else db
        d, p_nodes, _kt, _rows = fl._solve_load(model, slaves, C, theta_c, f * arm, guess, 8)
        solved.append((f, d))
        if f == COUPLING_LOAD_N:
            dist = p_nodes / f
        if f not in loads:
            continue
        x1, y1, th1, x2, y2, th2 = _pose(model, theta_c, d)
        n = tc.mesh_contacts(g, x1, y1, th1, x2, y2, th2, win, 1e-3, table, np.zeros((2, 1)), -1.0)
        t = table[:n]
        sel = (t[:, tc.C_J] == j) & (t[:, tc.C_K] == k) & (t[:, tc.C_SIDE] == 1)
        if not sel.any():
            return None, None, None
        out.append(-float(t[sel, tc.C_GAP].min()))
    return np.array(out), slaves, dist


def _coupling_rows(table, pairs):
    """fe.contact.Rows at the analytic contacts ``pairs`` (rows of ``table``): interpolated on both bodies."""
    t = table[pairs]
    n = len(t)
    side = t[:, tc.C_SIDE].astype(np.int64)
    return fc.Rows(gap=t[:, tc.C_GAP], force=t[:, [tc.C_FX, tc.C_FY]], arm=t[:, tc.C_ARM1],
                   point=t[:, [tc.C_PX, tc.C_PY]], w_tooth=t[:, tc.C_J].astype(np.int64), w_side=side,
                   w_rho=t[:, tc.C_RHO1], w_node=np.full(n, -1), p_tooth=t[:, tc.C_K].astype(np.int64),
                   p_side=-side, p_rho=t[:, tc.C_RHO2], p_node=np.full(n, -1), kind=t[:, tc.C_KIND].astype(np.int64))


def compute_tables(model, *, n_phase: int = PAIR_LAW_PHASES, loads=PAIR_LAW_LOADS_N, window=PAIR_LAW_WINDOW,
                   progress=None) -> dict:
    """The arrays of :class:`reducer.compliance.FEPairLaw` for the FE model ``model`` (:func:`fe.ltca.fe_model`)."""
    a = model.analytic
    loads = np.asarray(loads, dtype=float)
    lo, hi = window
    thetas = phase_crank_angles(model, n_phase)
    n_q = (hi - lo) * n_phase
    q0 = lo
    approach = np.full((n_q, len(loads)), np.nan)
    span = max(-lo, hi) + 1  # the coupling's offsets cover drive (lo..hi) and coast (-hi..-lo) positions
    m0, n_m = -span, 2 * span
    coupling = np.zeros((2, 2, n_phase, n_m, n_m))
    for i, th in enumerate(thetas):
        table = tc.contacts(a.geometry, _pose(model, th, 0.0), gap_max=1e-3)
        best = _pair_rows(table)
        rows_i = np.array(sorted(best.values()))
        p = _positions(model, th, 0.0, table[rows_i])
        # single-pair laws of the drive contacts in the window
        spread = {}  # row -> (contact points, their loads per unit pair load)
        for r, pc in zip(rows_i, p, strict=True):
            row = table[r]
            if int(row[tc.C_SIDE]) != 1 or not lo <= pc < hi:
                continue
            iq = int(round((pc - q0) * n_phase))
            if not 0 <= iq < n_q:
                continue
            try:
                ap, sl, dist = _single_pair(model, th, int(row[tc.C_J]), int(row[tc.C_K]), row, loads)
            except SolverError:
                ap = None
            if ap is not None:
                approach[iq] = ap
                spread[int(r)] = (sl, dist)
        # the coupling between every two of the window's contacts (drive and coast): at the analytic contact points
        mc = np.floor(p - m0 + 1e-9).astype(int)
        sel = (mc >= 0) & (mc < n_m)
        rows_c = rows_i[sel]
        mc = mc[sel]
        if len(rows_c) > 1:
            R = _coupling_rows(table, rows_c)
            Cc = fc.compliance_matrix(R, model.w, model.plate, _pose(model, th, 0.0)[2], a.gamma0)
            # between two drive pairs that the FE loaded alone: weighted by both pairs' FE load distributions
            # (the far field of the spread contact, not of a point load at the analytic point)
            spread_rows = [u for u, r in enumerate(rows_c) if int(r) in spread]
            if len(spread_rows) > 1:
                parts = [spread[int(rows_c[u])] for u in spread_rows]
                sl_all = fl.Slaves(*(np.concatenate([getattr(sp[0], f) for sp in parts])
                                     for f in ("w_tooth", "w_side", "w_node", "c_tooth", "c_side")))
                rows_all = fl.rows_at(model, sl_all, th, 0.0)
                Cu = fc.compliance_matrix(rows_all, model.w, model.plate, _pose(model, th, 0.0)[2], a.gamma0)
                # the union's rows: every pair's W nodes first, then every pair's corners (fl.rows_at's order)
                nw = [len(sp[0].w_tooth) for sp in parts]
                ncn = [len(sp[0].c_tooth) for sp in parts]
                W = np.zeros((len(rows_all), len(parts)))
                at_w, at_c = 0, sum(nw)
                for e, sp in enumerate(parts):
                    W[at_w:at_w + nw[e], e] = sp[1][:nw[e]]
                    W[at_c:at_c + ncn[e], e] = sp[1][nw[e]:]
                    at_w += nw[e]
                    at_c += ncn[e]
                Kd = W.T @ Cu @ W
                for e, u in enumerate(spread_rows):
                    for f_, v in enumerate(spread_rows):
                        Cc[u, v] = Kd[e, f_]
            side = table[rows_c, tc.C_SIDE]
            for u in range(len(rows_c)):
                for v in range(len(rows_c)):
                    if u == v:
                        continue
                    coupling[0 if side[u] > 0 else 1, 0 if side[v] > 0 else 1, i, mc[u], mc[v]] = Cc[u, v]
        if progress is not None:
            progress(1)
    approach = _fill(approach)
    return {"q0": float(q0), "dq": 1.0 / n_phase, "loads": loads, "approach": approach, "m0": int(m0),
            "n_phase": int(n_phase), "coupling": coupling}


def _fill(approach: np.ndarray) -> np.ndarray:
    """Positions the FE could not load alone (no valid contact there): the nearest computed row."""
    ok = np.all(np.isfinite(approach), axis=1) & np.all(np.diff(approach, axis=1) > 0, axis=1) & (approach[:, 0] > 0)
    if not ok.any():
        raise SolverError("FE pair law: no position of the mesh zone could be loaded alone")
    good = np.nonzero(ok)[0]
    out = approach.copy()
    for i in np.nonzero(~ok)[0]:
        out[i] = approach[good[np.argmin(np.abs(good - i))]]
    return out


def pairlaw_digest(model, *, n_phase, loads, window) -> str:
    a = model.analytic
    doc = {"format": FORMAT, "code": PAIR_LAW_VERSION, "w": model.w.digest, "plate": model.plate.digest,
           "a_w": a.a_w, "ratio": a.ratio, "gamma0": a.gamma0, "dev1": a.geometry.dev1.tolist(),
           "dev2": a.geometry.dev2.tolist(), "mods": [a.geometry.slope, a.geometry.relief1, a.geometry.relief_len1,
                                                     a.geometry.relief2, a.geometry.relief_len2],
           "n_phase": n_phase, "loads": [float(v) for v in loads], "window": list(window)}
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:32]


def pair_law(model, *, n_phase: int = PAIR_LAW_PHASES, loads=PAIR_LAW_LOADS_N, window=PAIR_LAW_WINDOW,
             cache: bool = True, progress=None) -> FEPairLaw:
    """The :class:`reducer.compliance.FEPairLaw` of the FE model ``model``, from the cache when there."""
    digest = pairlaw_digest(model, n_phase=n_phase, loads=loads, window=window)
    path = cache_dir() / f"pairlaw-{digest}.npz"
    if cache and path.is_file():
        try:
            return fe_pair_law(_load(path, digest))
        except CorruptFileError as exc:
            log.warning("%s; recomputing the FE pair law", exc)
    data = compute_tables(model, n_phase=n_phase, loads=loads, window=window, progress=progress)
    if cache:
        _save(path, data, digest)
    return fe_pair_law(data)


def _save(path: Path, data: dict, digest: str) -> None:
    from reducer.io import write_npz_atomic

    try:
        write_npz_atomic(path, data, {"format": FORMAT, "digest": digest})
    except OSError as exc:  # a cache that cannot be written costs time, not correctness
        log.warning("FE pair law not cached at %s (%s)", path, exc)


def _load(path: Path, digest: str) -> dict:
    from reducer.io import read_npz_with_meta

    meta, data = read_npz_with_meta(path, "FE pair-law cache")
    if meta.get("format") != FORMAT or meta.get("digest") != digest:
        raise CorruptFileError(f"FE pair-law cache {str(path)!r} is not the tables it is named for")
    return data


# ---------------------------------------------------------------------------------------------------------------
# The committed tables (package data reducer.fe_tables, read by reducer.fe_law_tables without the FE)
# ---------------------------------------------------------------------------------------------------------------

def law_options(options=None, *, n_phase: int = PAIR_LAW_PHASES, loads=PAIR_LAW_LOADS_N,
                window=PAIR_LAW_WINDOW) -> dict:
    """The plain-JSON FE options that make a pair law (the key of :func:`reducer.digest.fe_pair_law_key` with the
    design): the bodies' 2-D model and mesh (``options``, a :class:`fe.body.BodyOptions`; default the FE's), the
    law's samples, the FE and the law's code versions."""
    from dataclasses import asdict

    from fe.body import FE_CODE_VERSION, N_CROSS, BodyOptions

    options = BodyOptions() if options is None else options
    return {"plane": options.plane, "mesh": asdict(options.mesh), "n_cross": N_CROSS, "fe_code": FE_CODE_VERSION,
            "pair_law_code": PAIR_LAW_VERSION, "n_phase": int(n_phase), "loads_N": [float(v) for v in loads],
            "window": [int(v) for v in window], "coupling_load_N": COUPLING_LOAD_N}


def law_design(design):
    """``design`` with its tooth errors removed: what the committed tables are computed from. The law is the perfect
    teeth's compliance; the errors enter the LTCA as gaps (:mod:`reducer.tooth_contact`), and the tables' key leaves
    them out (:data:`reducer.digest.FE_LAW_EXCLUDED`), so a design with errors reads the table of its perfect teeth
    (docs/fe-validation.md section 4, "What the tables depend on")."""
    import dataclasses

    from reducer.design import ToothErrorSpec

    return dataclasses.replace(design, tooth_errors=ToothErrorSpec(where=design.tooth_errors.where))


def write_packaged(design, *, root: Path | None = None, progress=None) -> Path:
    """Compute (or read from the FE cache) ``design``'s pair law with the FE's default options, its tooth errors
    removed (:func:`law_design`), and write it into the committed tables (``models/fe_tables`` of a source checkout,
    or ``root``): its ``pairlaw-<key>.npz`` and its entry in ``index.json``, both atomically; nothing else there is
    touched. Returns the table's path."""
    import gmsh
    import skfem

    from reducer import fe_law_tables as ft
    from reducer.io import write_npz_atomic, write_text_atomic
    from reducer.resources import writable_data_dir

    root = writable_data_dir(ft.PACKAGE, "python -m fe pairlaw --write") if root is None else Path(root)
    opts = law_options()
    model = fl.fe_model(law_design(design), progress=progress)
    law = pair_law(model, progress=progress)
    key = ft.key_of(design, opts)
    path = ft.table_path(key, root)
    write_npz_atomic(path, law._asdict(), {"format": ft.TABLE_FORMAT, "key": key}, compressed=True)
    index = ft.read_index(root)
    if index.get("options") not in (None, opts):  # tables of other options stay listed under their own options
        index.setdefault("earlier_options", []).append(index["options"])
    index["options"] = opts
    from reducer.digest import design_hash, fe_law_design_hash

    index["tables"][key] = {"design": design.name, "design_sha256": design_hash(design),
                            "fe_law_design_sha256": fe_law_design_hash(design), "skfem": skfem.__version__,
                            "gmsh": gmsh.__version__,
                            "fe_tables_digest": {"output_gear": model.w.digest, "plate_gear": model.plate.digest}}
    write_text_atomic(root / "index.json", json.dumps(index, indent=1, sort_keys=True) + "\n")
    return path


def packaged_difference(design, progress=None) -> float:
    """Largest difference between ``design``'s committed tables and the pair law the FE gives now (relative to each
    array's largest magnitude): 0 when the committed tables are today's FE (of its perfect teeth, :func:`law_design`,
    as they are written)."""
    from reducer import fe_law_tables as ft

    committed = ft.packaged_fe_pair_law(design, law_options())
    now = pair_law(fl.fe_model(law_design(design), progress=progress), progress=progress)
    worst = 0.0
    for name in ("loads", "approach", "coupling"):
        a, b = np.asarray(getattr(committed, name)), np.asarray(getattr(now, name))
        if a.shape != b.shape:
            return math.inf
        worst = max(worst, float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300)))
    for name in ("q0", "dq", "m0", "n_phase"):
        if getattr(committed, name) != getattr(now, name):
            return math.inf
    return worst

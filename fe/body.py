"""One elastic gear body in 2-D: assembly, factorisation and the cyclic influence coefficients of its flanks.

Model
    Linear elasticity on the body's mesh (:mod:`fe.mesh`), quadratic triangles (P2), thickness ``b`` (the face width
    that carries the pair, the plate's 8 mm), **plane stress** by default (``plane = "strain"`` for the sensitivity:
    docs/fe-validation.md says why stress). The support circle (W's bore; the ring's outer extent) is clamped: every
    degree of freedom on it is zero. Forces are in N (per face width ``b``), displacements in m.

Influence coefficients and cyclic symmetry
    The body is cyclic (every tooth alike; only tooth 0's flanks are refined, which does not break the symmetry of
    the continuum). Unit forces (x and y) at every node of tooth 0's two active flanks (vertices and edge
    midpoints, form circle to tip corner, the corner included) give, with one factorisation:

    * ``self_table`` (n, 2, n, 2): the displacement of every such node of tooth 0 (the near field resolved by the
      refined mesh: a contact is spread over the nodes it closes);
    * ``cross_table`` (z, 2, n_c, 2, n, 2): the displacement of tooth ``m`` at ``n_c`` fixed roll positions on
      each of its flanks (linear interpolation between that tooth's boundary nodes), in tooth ``m``'s own frame.

    By the body's rotational symmetry, the response at tooth ``m + k`` to a load on tooth ``k`` is the response at
    tooth ``m`` to the load on tooth 0, both turned by ``k`` pitches: every pair of teeth from one factorisation.
    Tables are in each tooth's *local frame* (the gear frame turned so that the tooth lies on ``+x``).

Flank lists
    ``flank_rho[side]``: roll lengths ``sqrt(r^2 - r_b^2)`` (m) of tooth 0's flank nodes on ``side`` (+1 the left
    flank at positive polar angle, -1 the right), increasing; ``flank_points[side]`` (n, 2) their exact points in
    the gear frame; ``index[side]`` their columns in the tables (the left flank first).
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from fe import mesh as femesh
from reducer.errors import CorruptFileError, DesignError
from reducer.gears import GearGeometry
from reducer.resources import user_cache_dir

log = logging.getLogger(__name__)

PLANES = ("stress", "strain")
N_CROSS = 24
"""Roll positions per flank at which the response of the other teeth is stored (far field: smooth)."""
FORMAT = "threering-fe-body/1"


@dataclass(frozen=True, kw_only=True)
class BodyOptions:
    """FE options of a body: the mesh (:class:`fe.mesh.MeshOptions`) and ``plane`` ("stress" or "strain")."""

    mesh: femesh.MeshOptions = femesh.MeshOptions()
    plane: str = "stress"

    def __post_init__(self) -> None:
        if self.plane not in PLANES:
            raise DesignError(f"fe.plane: {self.plane!r} is not allowed; must be one of {PLANES}")


def elastic_constants(youngs: float, poisson: float, plane: str) -> tuple[float, float]:
    """Lame's (lambda, mu) of the 2-D model: plane strain as in 3-D; plane stress ``lambda = E nu / (1 - nu^2)``."""
    if plane not in PLANES:
        raise DesignError(f"fe.plane: {plane!r} is not allowed; must be one of {PLANES}")
    mu = youngs / (2.0 * (1.0 + poisson))
    if plane == "strain":
        return youngs * poisson / ((1.0 + poisson) * (1.0 - 2.0 * poisson)), mu
    return youngs * poisson / (1.0 - poisson * poisson), mu


class ElasticBody:
    """A meshed 2-D elastic body with clamped nodes: stiffness, factorisation, responses to nodal forces.

    ``mesh`` a scikit-fem ``MeshTri``; ``clamped(x, y) -> bool array`` marks the clamped boundary (the boundary
    facets both of whose vertices it accepts, with all their nodes); ``thickness`` m; material ``youngs`` Pa and
    ``poisson``.
    """

    def __init__(self, mesh, *, clamped, youngs: float, poisson: float, thickness: float, plane: str = "stress"):
        from scipy.sparse.linalg import splu
        from skfem import Basis, ElementTriP2, ElementVector, asm
        from skfem.models.elasticity import linear_elasticity

        self.mesh = mesh
        self.basis = Basis(mesh, ElementVector(ElementTriP2()))
        lam, mu = elastic_constants(youngs, poisson, plane)
        self.K = (thickness * asm(linear_elasticity(lam, mu), self.basis)).tocsc()
        bf = mesh.boundary_facets()
        ends = mesh.p[:, mesh.facets[:, bf]]  # (2, 2, n)
        facets = bf[np.asarray(clamped(ends[0, 0], ends[1, 0])) & np.asarray(clamped(ends[0, 1], ends[1, 1]))]
        if facets.size == 0:
            raise DesignError("fe body: no clamped boundary found (the support would leave a rigid-body motion)")
        fixed = self.basis.get_dofs(facets).all()
        self.fixed = np.unique(fixed)
        free = np.ones(self.basis.N, dtype=bool)
        free[self.fixed] = False
        self.free = np.nonzero(free)[0]
        Kff = self.K[self.free][:, self.free].tocsc()
        self._lu = splu(Kff, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                        options={"SymmetricMode": True})
        self.n_dofs = self.basis.N

    # DOF nodes: vertices and edge midpoints, each with an x and a y dof
    def dof_nodes(self) -> tuple[np.ndarray, np.ndarray]:
        """(locations (n, 2), dofs (n, 2)) of all vertex and edge nodes of the P2 basis."""
        m, b = self.mesh, self.basis
        loc = np.concatenate([m.p.T, m.p[:, m.facets].mean(axis=1).T])
        dofs = np.concatenate([b.nodal_dofs.T, b.facet_dofs.T])
        return loc, dofs

    def boundary_dof_nodes(self) -> tuple[np.ndarray, np.ndarray]:
        """(locations, dofs) of the nodes on the boundary (vertices and midpoints of boundary edges)."""
        m, b = self.mesh, self.basis
        bf = m.boundary_facets()
        bv = np.unique(m.facets[:, bf])
        loc = np.concatenate([m.p[:, bv].T, m.p[:, m.facets[:, bf]].mean(axis=1).T])
        dofs = np.concatenate([b.nodal_dofs[:, bv].T, b.facet_dofs[:, bf].T])
        return loc, dofs

    def solve(self, forces: np.ndarray) -> np.ndarray:
        """Displacements (n_dofs, k) for nodal force columns ``forces`` (n_dofs, k) (N, m)."""
        forces = np.atleast_2d(forces.T).T
        out = np.zeros((self.n_dofs, forces.shape[1]))
        out[self.free] = self._lu.solve(np.ascontiguousarray(forces[self.free]))
        return out

    def responses(self, load_dofs: np.ndarray, response_dofs: np.ndarray, *, batch: int = 96,
                  progress=None) -> np.ndarray:
        """(len(response_dofs), len(load_dofs)) displacement at ``response_dofs`` for a unit force at each of
        ``load_dofs``: the flexibility matrix restricted to those dofs."""
        load_dofs = np.asarray(load_dofs)
        out = np.empty((len(response_dofs), len(load_dofs)))
        for s in range(0, len(load_dofs), batch):
            cols = load_dofs[s:s + batch]
            f = np.zeros((self.n_dofs, len(cols)))
            f[cols, np.arange(len(cols))] = 1.0
            out[:, s:s + batch] = self.solve(f)[response_dofs]
            if progress is not None:
                progress(len(cols))
        return out


def _rot(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s], [s, c]])


@dataclass(frozen=True)
class GearBodyTables:
    """The influence tables of one gear body (see the module). Arrays in SI, local tooth frames."""

    z: int
    internal: bool
    r_b: float
    flank_rho: dict  # side -> (n_s,) roll lengths of tooth 0's flank nodes, increasing
    flank_points: dict  # side -> (n_s, 2) exact node points, gear frame
    index: dict  # side -> (n_s,) columns in the tables
    cross_rho: dict  # side -> (N_CROSS,) roll lengths of the stored far-field positions
    self_table: np.ndarray  # (n, 2, n, 2)
    cross_table: np.ndarray  # (z, 2 [side +1, -1], N_CROSS, 2, n, 2)
    n_dofs: int
    digest: str

    @staticmethod
    def side_row(side: int) -> int:
        return 0 if side > 0 else 1


def body_support_radius(spec) -> float:
    """Where the design holds the body: W's bore, the ring's outer extent (``body_radius``, m)."""
    if spec.body_radius_m <= 0:
        raise DesignError(f"{getattr(spec, 'where', 'gear')}.body_radius: not given (0); the FE body needs it "
                          "(the bore of an external gear, the outer extent of an internal gear's ring)")
    return spec.body_radius_m


FE_CODE_VERSION = "1"
"""Bumped when the tables a given set of inputs produces change (part of the cache digest)."""


def body_digest(spec, youngs: float, poisson: float, thickness: float, opts: BodyOptions,
                support_radius: float, load_sides: tuple = (1, -1)) -> str:
    import gmsh
    import skfem

    geo = {k: getattr(spec, k) for k in ("kind", "teeth", "module_m", "shift", "addendum_coefficient",
                                         "clearance_coefficient", "pressure_angle_rad", "tip_shortening_m",
                                         "tip_rounding_radius_m")}
    doc = {"format": FORMAT, "code": FE_CODE_VERSION, "gear": geo, "support_radius_m": support_radius,
           "youngs_Pa": youngs, "poisson": poisson, "thickness_m": thickness,
           "options": {"plane": opts.plane, "mesh": asdict(opts.mesh)}, "n_cross": N_CROSS,
           **({} if tuple(load_sides) == (1, -1) else {"load_sides": list(load_sides)}),
           "skfem": skfem.__version__, "gmsh": gmsh.__version__}
    return hashlib.sha256(json.dumps(doc, sort_keys=True, default=repr).encode()).hexdigest()[:32]


def cache_dir() -> Path:
    """The user cache folder of the FE tables: ``$THREERING_FE_CACHE``, else ``fe/`` in the suite's user cache
    folder (:func:`reducer.resources.user_cache_dir`; never inside the source tree or site-packages)."""
    env = os.environ.get("THREERING_FE_CACHE")
    return Path(env) if env else user_cache_dir("fe")


def gear_body_tables(spec, *, youngs: float, poisson: float, thickness: float, opts: BodyOptions | None = None,
                     load_sides: tuple = (1, -1),
                     support_radius: float | None = None, cache: bool = True, progress=None) -> GearBodyTables:
    """The :class:`GearBodyTables` of the gear ``spec`` (a :class:`reducer.design.GearSpec`), from the cache when
    there (keyed by :func:`body_digest`), else computed and written there atomically. ``load_sides``: the flanks of
    tooth 0 whose nodes carry the unit loads (+1 left, -1 right; both by default; one halves the solves for a
    contact that only ever loads one flank, as the validation pair's); ``index`` has only those sides."""
    if spec.tip_rounding_radius_m > 0:
        raise DesignError(f"{getattr(spec, 'where', 'gear')}.tip_rounding_radius: "
                          f"{spec.tip_rounding_radius_m * 1e3:g} mm is not allowed by the FE model; it meshes sharp "
                          "tip edges only (0 mm)")
    opts = BodyOptions() if opts is None else opts
    r_s = body_support_radius(spec) if support_radius is None else support_radius
    load_sides = tuple(int(v) for v in load_sides)
    if not load_sides or len(set(load_sides)) != len(load_sides) or not set(load_sides) <= {1, -1}:
        raise DesignError(f"fe.load_sides: {load_sides!r} is not allowed; must be (1, -1), (1,) or (-1,)")
    digest = body_digest(spec, youngs, poisson, thickness, opts, r_s, load_sides)
    path = cache_dir() / f"body-{digest}.npz"
    if cache and path.is_file():
        try:
            return _load(path, digest)
        except CorruptFileError as exc:
            log.warning("%s; recomputing the FE tables", exc)
    tables = _compute(spec, youngs=youngs, poisson=poisson, thickness=thickness, opts=opts, r_s=r_s, digest=digest,
                      progress=progress, load_sides=load_sides)
    if cache:
        _save(path, tables)
    return tables


def _flank_nodes(o: femesh.ToothOutline, r_s: float, body: ElasticBody):
    """Per tooth and side: (roll lengths, exact points, dofs) of the boundary nodes on the active flank."""
    loc, dofs = body.boundary_dof_nodes()
    tooth, side, feat, exact = femesh.classify_boundary(o, r_s, loc)
    r = np.hypot(exact[:, 0], exact[:, 1])
    lo, hi = min(o.r_a, o.r_F), max(o.r_a, o.r_F)
    tol = 1e-9 * o.r_a
    # the tip corner: classified as tip or flank; take it as the flank's end
    th = np.arctan2(exact[:, 1], exact[:, 0]) - tooth * o.pitch
    th = (th + math.pi) % (2 * math.pi) - math.pi
    corner = (np.abs(r - o.r_a) < tol) & (np.abs(np.abs(th) - o.psi_a) * o.r_a < 1e-8)
    on = ((feat == femesh.FEATURE_FLANK) & (r >= lo - tol) & (r <= hi + tol)) | corner
    out = {}
    for k in range(o.z):
        for s in (1, -1):
            sel = np.nonzero(on & (tooth == k) & (side == s))[0]
            rho = np.sqrt(np.maximum(r[sel] ** 2 - o.r_b ** 2, 0.0))
            order = np.argsort(rho)
            sel = sel[order]
            rho = rho[order]
            keep = np.concatenate([[True], np.diff(rho) > 1e-12])
            out[k, s] = (rho[keep], exact[sel][keep], dofs[sel][keep])
    return out


def _compute(spec, *, youngs, poisson, thickness, opts, r_s, digest, progress, load_sides=(1, -1)) -> GearBodyTables:
    o = femesh.tooth_outline(spec)
    mesh = femesh.gear_mesh(spec, r_s, opts.mesh)
    body = ElasticBody(mesh, clamped=lambda x, y: np.abs(np.hypot(x, y) - r_s) < 1e-7 * r_s, youngs=youngs,
                       poisson=poisson, thickness=thickness, plane=opts.plane)
    nodes = _flank_nodes(o, r_s, body)
    rho0 = {s: nodes[0, s][0] for s in (1, -1)}
    pts0 = {s: nodes[0, s][1] for s in (1, -1)}
    dofs0 = {s: nodes[0, s][2] for s in (1, -1)}
    n_l, n_r = len(rho0[1]), len(rho0[-1])
    if min(n_l, n_r) < 8:
        raise DesignError("fe body: fewer than 8 nodes on an active flank of tooth 0; make fe.flank_size smaller")
    index, at = {}, 0
    for side in load_sides:
        index[side] = at + np.arange(len(rho0[side]))
        at += len(rho0[side])
    load = np.concatenate([dofs0[side] for side in load_sides])  # (n, 2) x/y dofs
    n = len(load)
    rho_lo = max(nodes[0, 1][0][0], nodes[0, -1][0][0])
    rho_hi = min(nodes[0, 1][0][-1], nodes[0, -1][0][-1])
    cross_rho = {s: np.linspace(rho_lo, rho_hi, N_CROSS) for s in (1, -1)}
    # response dofs: tooth 0's flank nodes, then every tooth's flank nodes (for the far field)
    resp = [load.ravel()]
    spans = {}
    at = len(resp[0])
    for k in range(o.z):
        for s in (1, -1):
            d = nodes[k, s][2].ravel()
            spans[k, s] = (at, at + len(d))
            resp.append(d)
            at += len(d)
    resp = np.concatenate(resp)
    G = body.responses(load.ravel(), resp, progress=progress)  # (n_resp, 2 n)
    self_table = G[: 2 * n].reshape(n, 2, n, 2)
    cross = np.empty((o.z, 2, N_CROSS, 2, n, 2))
    for k in range(o.z):
        back = _rot(-k * o.pitch)  # gear frame -> tooth k's local frame
        for s in (1, -1):
            a, b = spans[k, s]
            g = G[a:b].reshape(-1, 2, n, 2)  # responses at tooth k's nodes, gear frame
            g = np.einsum("ij,ajnq->ainq", back, g)
            rho_k = nodes[k, s][0]
            w = _interp_matrix(rho_k, cross_rho[s])  # (N_CROSS, n_k)
            cross[k, GearBodyTables.side_row(s)] = np.einsum("ca,ainq->cinq", w, g)
    return GearBodyTables(z=int(o.z), internal=bool(o.internal), r_b=float(o.r_b), flank_rho=rho0,
                          flank_points=pts0, index=index,
                          cross_rho=cross_rho, self_table=self_table, cross_table=cross, n_dofs=int(body.n_dofs),
                          digest=digest)


def _interp_matrix(x: np.ndarray, xq: np.ndarray) -> np.ndarray:
    """(len(xq), len(x)) linear interpolation weights from samples at ``x`` (increasing) to ``xq``."""
    i = np.clip(np.searchsorted(x, xq) - 1, 0, len(x) - 2)
    w = (xq - x[i]) / (x[i + 1] - x[i])
    w = np.clip(w, 0.0, 1.0)
    out = np.zeros((len(xq), len(x)))
    out[np.arange(len(xq)), i] = 1 - w
    out[np.arange(len(xq)), i + 1] += w
    return out


def _save(path: Path, t: GearBodyTables) -> None:
    from reducer.io import write_npz_atomic

    arrays = {"self_table": t.self_table, "cross_table": t.cross_table}
    for s, name in ((1, "left"), (-1, "right")):
        arrays[f"rho_{name}"] = t.flank_rho[s]
        arrays[f"points_{name}"] = t.flank_points[s]
        arrays[f"cross_rho_{name}"] = t.cross_rho[s]
    meta = {"format": FORMAT, "digest": t.digest, "z": int(t.z), "internal": bool(t.internal), "r_b": float(t.r_b),
            "n_dofs": int(t.n_dofs), "load_sides": [int(v) for v in t.index]}
    try:
        write_npz_atomic(path, arrays, meta)
    except OSError as exc:  # a cache that cannot be written costs time, not correctness
        log.warning("FE tables not cached at %s (%s)", path, exc)


def _load(path: Path, digest: str) -> GearBodyTables:
    from reducer.io import read_npz_with_meta

    meta, arrays = read_npz_with_meta(path, "FE table cache")
    if meta.get("format") != FORMAT or meta.get("digest") != digest:
        raise CorruptFileError(f"FE table cache {str(path)!r} is not the tables it is named for")
    rho = {1: arrays["rho_left"], -1: arrays["rho_right"]}
    sides = [int(v) for v in meta.get("load_sides", (1, -1))]
    n = sum(len(rho[v]) for v in sides)
    st, ct = arrays["self_table"], arrays["cross_table"]
    if st.shape != (n, 2, n, 2) or ct.shape != (meta["z"], 2, N_CROSS, 2, n, 2) or not (
            np.all(np.isfinite(st)) and np.all(np.isfinite(ct))):
        raise CorruptFileError(f"FE table cache {str(path)!r}: tables of the wrong shape or not finite")
    index, at = {}, 0
    for side in sides:
        index[side] = at + np.arange(len(rho[side]))
        at += len(rho[side])
    return GearBodyTables(z=int(meta["z"]), internal=bool(meta["internal"]), r_b=float(meta["r_b"]), flank_rho=rho,
                          flank_points={1: arrays["points_left"], -1: arrays["points_right"]}, index=index,
                          cross_rho={1: arrays["cross_rho_left"], -1: arrays["cross_rho_right"]}, self_table=st,
                          cross_table=ct, n_dofs=int(meta["n_dofs"]), digest=digest)


def geometry(spec) -> GearGeometry:
    return GearGeometry(spec)

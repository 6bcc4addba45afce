"""``contact_model = "mesh"``: MuJoCo collides the convex tooth prisms (GJK/EPA), the reference contact.

The builder adds the prisms (``tooth_geoms``); this model sets their direct solref on the compiled model from the
model's own inverse weights (:func:`mbsim.params.contact_solref`, one compile), keeps a collision filter of
:mod:`mbsim.pruning` up to date before the steps, and sums MuJoCo's contact forces per plate.
"""

from __future__ import annotations

import mujoco
import numba
import numpy as np

from mbsim import params, pruning, teeth
from mbsim.contacts.base import ContactPlan, ToothContact
from reducer import jitcache
from reducer.errors import DesignError

jitcache.install()  # before the cache=True decorators: the suite's cache stamp (reducer/jitcache.py)


def tooth_solref(model: mujoco.MjModel, contact: params.ContactParams) -> tuple[float, float]:
    """The direct solref of the tooth contacts of ``model`` for the per-contact parameters ``contact``."""
    return params.contact_solref(contact.stiffness_N_per_m, contact.damping_N_s_per_m, impedance=contact.impedance,
                                 inv_weight=params.contact_inv_weight_of(model))


def configure(model: mujoco.MjModel, contact: params.ContactParams) -> tuple[float, float]:
    """Set the tooth geoms' (group COLLISION_GROUP) and every pair slot's solref of the compiled ``model``."""
    solref = tooth_solref(model, contact)
    model.geom_solref[model.geom_group == params.COLLISION_GROUP] = solref
    if model.npair:
        model.pair_solref[:] = solref
    return solref


def configure_spec(spec: mujoco.MjSpec, model: mujoco.MjModel, contact: params.ContactParams) -> None:
    """The same solref in the spec (for the written MJCF), ``model`` the spec compiled."""
    solref = list(tooth_solref(model, contact))
    for geom in spec.geoms:
        if geom.group == params.COLLISION_GROUP:
            geom.solref = solref
    for pair in spec.pairs:
        pair.solref = solref


@numba.njit(cache=True)
def _sums(ncon, geom, frame, pos, dim, efc_address, efc_force, geom_plate, geom_output, cx, cy, out):
    """:func:`plate_contact_sums` compiled for frictionless contacts (every ``dim`` 1); returns False, with ``out``
    untouched, when a contact has another dimension. The sums run over the contacts in order, as np.bincount."""
    for k in range(ncon):
        if dim[k] != 1:
            return False
    for k in range(ncon):
        g1, g2 = geom[k, 0], geom[k, 1]
        p1, p2 = geom_plate[g1], geom_plate[g2]
        plate = p1 if p1 >= 0 else p2
        if plate < 0 or not (geom_output[g1] or geom_output[g2]):
            continue
        fn = efc_force[efc_address[k]] if efc_address[k] >= 0 else 0.0
        sign = -1.0 if geom_output[g1] else 1.0
        fx = (sign * fn) * frame[k, 0]
        fy = (sign * fn) * frame[k, 1]
        ax, ay = pos[k, 0] - cx, pos[k, 1] - cy
        out[plate, 0] += fn
        out[plate, 1] += fx
        out[plate, 2] += fy
        out[plate, 3] += ax * fy - ay * fx
        if fn > 0:
            out[plate, 4] += 1.0
    return True


def plate_contact_sums(model, data, geom_plate: np.ndarray, geom_output: np.ndarray, output_body: int,
                       n_plates: int, *, compiled: bool = True) -> np.ndarray:
    """Per-plate sums of MuJoCo's tooth contacts at the current state, (N, 5) as :meth:`ToothContact.plate_sums`.

    ``geom_plate`` (ngeom,): plate index of a plate tooth geom, -1 otherwise; ``geom_output``: True for output
    tooth geoms. The normal points from geom1 to geom2; the normal force pushes geom2 along it. Frictionless
    contacts go through the compiled :func:`_sums` unless ``compiled`` is False (tests compare the two)."""
    out = np.zeros((n_plates, 5))
    ncon = data.ncon
    if ncon == 0:
        return out
    con = data.contact
    if compiled and _sums(ncon, con.geom, con.frame, con.pos, con.dim, con.efc_address, data.efc_force, geom_plate,
                          geom_output, data.xpos[output_body, 0], data.xpos[output_body, 1], out):
        return out
    g1 = con.geom1[:ncon]
    g2 = con.geom2[:ncon]
    p1, p2 = geom_plate[g1], geom_plate[g2]
    plate = np.where(p1 >= 0, p1, p2)
    out_is_1 = geom_output[g1]
    ok = (plate >= 0) & (geom_output[g1] | geom_output[g2])
    frame = con.frame[:ncon, :3]
    pos = con.pos[:ncon, :2]
    dims = con.dim[:ncon]
    adr = con.efc_address[:ncon]
    fn = np.zeros(ncon)
    if np.all(dims == 1):
        valid = adr >= 0
        fn[valid] = data.efc_force[adr[valid]]
    else:
        buf = np.zeros(6)
        for k in range(ncon):
            if adr[k] >= 0:
                mujoco.mj_contactForce(model, data, k, buf)
                fn[k] = buf[0]
    sign = np.where(out_is_1, -1.0, 1.0)
    f_out = (sign * fn)[:, None] * frame[:, :2]
    centre = data.xpos[output_body, :2]
    arm = pos - centre
    tz = arm[:, 0] * f_out[:, 1] - arm[:, 1] * f_out[:, 0]
    bins = np.where(ok, plate, n_plates)  # contacts not between the output and a plate go to a spare bin
    out[:, 0] = np.bincount(bins, fn, n_plates + 1)[:n_plates]
    out[:, 1] = np.bincount(bins, f_out[:, 0], n_plates + 1)[:n_plates]
    out[:, 2] = np.bincount(bins, f_out[:, 1], n_plates + 1)[:n_plates]
    out[:, 3] = np.bincount(bins, tz, n_plates + 1)[:n_plates]
    out[:, 4] = np.bincount(bins, (fn > 0).astype(float), n_plates + 1)[:n_plates]
    return out


class MeshContact(ToothContact):
    """MuJoCo's collision of the tooth prisms; ``filter`` is the pruning filter updated before the steps (None:
    every pair, MuJoCo's broad phase over all pieces)."""

    name = "mesh"
    tooth_geoms = True
    calibrated = True

    @classmethod
    def plan(cls, design, case, options, *, prune=None) -> ContactPlan:
        if prune is None or prune is False:
            return ContactPlan()
        if prune == "bits":
            return ContactPlan(state={"filter": "bits"})
        if prune is True or prune == "pairs":
            pieces = teeth.gear_pieces(design, n_slices=options.n_slices, flank_points=options.flank_points)
            win = pruning.windows(design, case, pieces=pieces)
            return ContactPlan(build={"pair_slots": pruning.pair_slots(design, case, win=win)},
                               state={"filter": "pairs", "win": win})
        raise DesignError(f"prune = {prune!r}; allowed: None, False, True, 'pairs', 'bits'")

    def __init__(self, model, design, case, options, plan: ContactPlan):
        self.contact = options.contact or params.default_contact(design)
        self.solref = configure(model, self.contact)
        self.n = n = design.layout.n_plates
        self.geom_plate = np.full(model.ngeom, -1, dtype=int)
        self.geom_output = np.zeros(model.ngeom, dtype=bool)
        plate_bodies = {model.body(f"n{i + 1}").id: i for i in range(n)}
        self.output_body = out_body = model.body("output").id
        for g in range(model.ngeom):
            if model.geom_group[g] != params.COLLISION_GROUP:
                continue
            b = int(model.body_weldid[model.geom_bodyid[g]])  # tooth holders are welded to their gear body
            if b in plate_bodies:
                self.geom_plate[g] = plate_bodies[b]
            elif b == out_body:
                self.geom_output[g] = True
        kind = plan.state.get("filter")
        self.filter = None
        if kind == "pairs":
            self.filter = pruning.PairFilter(model, design, case, win=plan.state["win"])
        elif kind == "bits":
            self.filter = pruning.SectorFilter(model, design, case)

    def begin(self, model, data) -> None:
        if isinstance(self.filter, pruning.PairFilter):
            mujoco.mj_kinematics(model, data)
            self.filter.apply(data)  # the pair slots hold the touching pairs before the first record

    def step(self, model, data) -> None:
        if self.filter is not None:
            self.filter.update(data)
        mujoco.mj_step(model, data)

    def advance(self, model, data, nstep: int) -> None:
        if self.filter is not None:
            self.filter.update_block(data, nstep)
        mujoco.mj_step(model, data, nstep)

    def forward(self, model, data) -> None:
        mujoco.mj_forward(model, data)

    def plate_sums(self, model, data) -> np.ndarray:
        return plate_contact_sums(model, data, self.geom_plate, self.geom_output, self.output_body, self.n)

"""Involute tooth contact: exact gaps and tooth compliance of the shared tooth-pair model, as body forces.

``contact_model = "involute"`` (:mod:`mbsim.contacts.involute` adapts this kernel to the contact interface).
MuJoCo keeps the bodies, joints, bushings and the integrator; the model has no tooth geoms. Each step, between
``mj_step1`` and ``mj_step2``, for each plate:

1. the poses of W and the plate's gear from the bodies (W's tooth 0 on its body's x axis; the plate's gear centre
   at ``(-l_b, 0)`` of the plate body, its tooth 0 turned by ``gamma_i``: :mod:`reducer.frames`);
2. the exact gaps of the tooth pairs in a window of teeth around the mesh zone, both flanks, flank to flank and
   tip edges (:func:`reducer.tooth_contact.mesh_contacts`, the LTCA's function);
3. for each contact with a negative gap, the load of the LTCA's compatibility with the dynamic approach in place
   of the static one: ``F = -gap / lambda`` with ``lambda`` the pair compliance at that point along that force
   (:func:`reducer.compliance.pair_compliance`), plus a damping force ``c_c v_n`` with ``c_c = beta / lambda``
   (``beta = c_m / k_ref``: the mesh damping of Eq. 14 apportioned in proportion to each pair's stiffness, so that
   every pair has the mesh's damping-to-stiffness ratio; ``v_n`` the closing speed of the two flanks at the point)
   and ``F >= 0``;
4. ``+F f`` on W and ``-F f`` on the plate at the contact point, as ``xfrc_applied`` (force and torque about
   each body's centre of mass).

No convex pieces and no calibration: the static stiffness is the tooth compliance. Frictionless (friction along
the flank is not implemented; the cases of the paper are frictionless). The force is explicit in the state at
the start of the step, as the planar contact's.
"""

from __future__ import annotations

import math

import mujoco
import numba
import numpy as np
from numba.extending import overload

from mbsim.measures import measure_row, record_stop, set_drive
from mbsim.stepping import add_pair_force
from reducer import jitcache, ltca
from reducer.compliance import FEPairLaw, pair_compliance
from reducer.errors import SolverError
from reducer.gears import InternalPair
from reducer.kinematics import plate_tooth_turn
from reducer.ltca import (
    FE_LINE_ROWS,
    FE_MAX_CLOSED,
    closed_contacts_first,
    contact_load,
    fe_contact_key,
    fe_loads_into,
    fe_scratch,
    mesh_window,
)
from reducer.mesh import damping_per_stiffness
from reducer.tooth_contact import (
    C_FX,
    C_FY,
    C_GAP,
    C_PX,
    C_PY,
    N_COLUMNS,
    mesh_contacts,
)

jitcache.install()  # before the cache=True decorators: the suite's cache stamp (reducer/jitcache.py)

WINDOW_TEETH = 14
"""Teeth examined before the pitch-point direction for the drive flanks (after it for the coast flanks): at 2.7x
the shipped load the loaded teeth lie 1-9 pitches before it (both designs); the window takes 14."""
MAX_CONTACTS = 256


SLACK_SAFETY = 2.0  # factor on the per-step travel bound of the tooth skipping (reducer.tooth_contact.mesh_contacts)


# _nrt=False: compiled without numba's reference counting (no allocation, no array returned; the caller owns
# every array for the call): 5x cheaper calls of these hot helpers (docs/reliability.md, docs/benchmarks.md)
@numba.njit(cache=True, _nrt=False)
def involute_forces(g, pc, out_body, plate_body, gamma, lb, window, beta, xpos, xmat, xipos, cvel, subtree_com,
                    rootid, xfrc, stats, table, slack, acc, reach, dt, win):
    """Tooth forces of every plate into ``xfrc`` (rows of W and the plates), ``stats`` (N, 5) per plate: normal
    force sum, force on W (x, y), torque on W about its axis, contacts carrying force. ``table`` is scratch
    (MAX_CONTACTS, N_COLUMNS), ``win`` (2, 2) int64 scratch of the window. Returns the number of loaded contacts.

    ``slack`` (N, 2, z1) and ``acc`` (N,) carry the exact skipping of teeth that cannot touch from step to step
    (:func:`reducer.tooth_contact.mesh_contacts`): ``acc[i]`` grows each call by ``SLACK_SAFETY (|v_p(O1) -
    v_W(O1)| + |w_p - w_W| reach) dt``, a bound on how far any point of plate ``i`` within ``reach`` of W's centre
    moves relative to W in one step; ``dt = 0`` turns the skipping off (every tooth of the window examined)."""
    n = plate_body.shape[0]
    ob = out_body
    for q in range(6):
        xfrc[ob, q] = 0.0
    ox, oy = xpos[ob, 0], xpos[ob, 1]
    th1 = math.atan2(xmat[ob, 3], xmat[ob, 0])
    ro = rootid[ob]
    touching = 0
    wo = cvel[ob, 2]
    vox = cvel[ob, 3] - wo * (oy - subtree_com[ro, 1])
    voy = cvel[ob, 4] + wo * (ox - subtree_com[ro, 0])
    for i in range(n):
        pb = plate_body[i]
        for q in range(6):
            xfrc[pb, q] = 0.0
        for q in range(5):
            stats[i, q] = 0.0
        pcos, psin = xmat[pb, 0], xmat[pb, 3]
        thp = math.atan2(psin, pcos)
        gx = xpos[pb, 0] - lb * pcos
        gy = xpos[pb, 1] - lb * psin
        th2 = thp + gamma[i]
        mesh_window(g, ox, oy, th1, gx, gy, window, win)  # the lumped tooth-pair mesh's window (reducer.ltca)
        rp = rootid[pb]
        a_i = -1.0
        if dt > 0.0:
            wp = cvel[pb, 2]
            vpx = cvel[pb, 3] - wp * (oy - subtree_com[rp, 1])
            vpy = cvel[pb, 4] + wp * (ox - subtree_com[rp, 0])
            acc[i] += SLACK_SAFETY * (math.sqrt((vpx - vox) ** 2 + (vpy - voy) ** 2) + abs(wp - wo) * reach) * dt
            a_i = acc[i]
        nc = mesh_contacts(g, ox, oy, th1, gx, gy, th2, win, 0.0, table, slack[i], a_i)
        for c in range(nc):
            if table[c, C_GAP] >= 0.0:
                continue
            px, py = table[c, C_PX], table[c, C_PY]
            fx, fy = table[c, C_FX], table[c, C_FY]
            # closing speed: W's material point moving against f relative to the plate's
            wz = cvel[ob, 2]
            uox = cvel[ob, 3] - wz * (py - subtree_com[ro, 1])
            uoy = cvel[ob, 4] + wz * (px - subtree_com[ro, 0])
            wz = cvel[pb, 2]
            upx = cvel[pb, 3] - wz * (py - subtree_com[rp, 1])
            upy = cvel[pb, 4] + wz * (px - subtree_com[rp, 0])
            closing = -((uox - upx) * fx + (uoy - upy) * fy)
            f = contact_load(g, pc, table, c, ox, oy, th1, gx, gy, th2, closing, beta)  # the one pair law
            if f <= 0.0:
                continue
            touching += 1
            fwx, fwy = f * fx, f * fy  # on W; minus on the plate
            add_pair_force(xfrc, xipos, ob, pb, px, py, xpos[pb, 2], fwx, fwy)
            stats[i, 0] += f
            stats[i, 1] += fwx
            stats[i, 2] += fwy
            stats[i, 3] += (px - ox) * fwy - (py - oy) * fwx
            stats[i, 4] += 1.0
    return touching


@numba.njit(cache=True, _nrt=False)
def involute_forces_fe(g, law, out_body, plate_body, gamma, lb, window, beta, xpos, xmat, xipos, cvel, subtree_com,
                       rootid, xfrc, stats, table, slack, acc, reach, dt, win, vec, ints, ok, K, J, prev_i, prev_f):
    """:func:`involute_forces` with the FE-informed pair law (``law`` a :class:`reducer.compliance.FEPairLaw`): per
    plate the closed contacts' loads solved together with their coupling (:func:`reducer.ltca.fe_loads_into`, the
    law of :func:`reducer.ltca.mesh_forces_fe`), then applied one by one as :func:`involute_forces` applies them.
    ``vec``, ``ints``, ``ok``, ``K``, ``J``: :func:`reducer.ltca.fe_scratch` (no allocation here). ``prev_i`` (N, 1 +
    n) int64 and ``prev_f`` (N, 2 + FE_LINE_ROWS, n): each plate's closed contacts of the last call (count, keys),
    their loads, the change of each load from the call before (0 for a contact new at the last call) and their law
    lines (:func:`reducer.ltca.fe_loads_into`'s ``lines``: the same loads bit for bit, fewer lookups), from which
    Newton's method starts (the last load plus its last change: the contacts of consecutive steps are mostly the
    same; a new one starts at 0); a count of 0 (:meth:`InvoluteKernel.reset`) starts from the uncoupled loads."""
    n = plate_body.shape[0]
    ob = out_body
    for q in range(6):
        xfrc[ob, q] = 0.0
    ox, oy = xpos[ob, 0], xpos[ob, 1]
    th1 = math.atan2(xmat[ob, 3], xmat[ob, 0])
    ro = rootid[ob]
    touching = 0
    wo = cvel[ob, 2]
    vox = cvel[ob, 3] - wo * (oy - subtree_com[ro, 1])
    voy = cvel[ob, 4] + wo * (ox - subtree_com[ro, 0])
    closing = vec[2]
    loads = vec[3]
    for i in range(n):
        pb = plate_body[i]
        for q in range(6):
            xfrc[pb, q] = 0.0
        for q in range(5):
            stats[i, q] = 0.0
        pcos, psin = xmat[pb, 0], xmat[pb, 3]
        thp = math.atan2(psin, pcos)
        gx = xpos[pb, 0] - lb * pcos
        gy = xpos[pb, 1] - lb * psin
        th2 = thp + gamma[i]
        mesh_window(g, ox, oy, th1, gx, gy, window, win)
        rp = rootid[pb]
        a_i = -1.0
        if dt > 0.0:
            wp = cvel[pb, 2]
            vpx = cvel[pb, 3] - wp * (oy - subtree_com[rp, 1])
            vpy = cvel[pb, 4] + wp * (ox - subtree_com[rp, 0])
            acc[i] += SLACK_SAFETY * (math.sqrt((vpx - vox) ** 2 + (vpy - voy) ** 2) + abs(wp - wo) * reach) * dt
            a_i = acc[i]
        nc = mesh_contacts(g, ox, oy, th1, gx, gy, th2, win, 0.0, table, slack[i], a_i)
        m = closed_contacts_first(table, nc)
        if m == 0:
            prev_i[i, 0] = 0
            continue
        if m > K.shape[0] or m >= prev_i.shape[1]:
            raise ValueError("involute_forces_fe: more closed contacts than the scratch holds")
        wz1 = cvel[ob, 2]
        wz2 = cvel[pb, 2]
        for c in range(m):
            px, py = table[c, C_PX], table[c, C_PY]
            fx, fy = table[c, C_FX], table[c, C_FY]
            uox = cvel[ob, 3] - wz1 * (py - subtree_com[ro, 1])
            uoy = cvel[ob, 4] + wz1 * (px - subtree_com[ro, 0])
            upx = cvel[pb, 3] - wz2 * (py - subtree_com[rp, 1])
            upy = cvel[pb, 4] + wz2 * (px - subtree_com[rp, 0])
            closing[c] = -((uox - upx) * fx + (uoy - upy) * fy)
        n_prev = prev_i[i, 0]
        last = vec[4]  # each contact's load at the last call (scratch row free until the Newton solve)
        for c in range(m):
            key = fe_contact_key(table, c)
            ints[0, c] = key
            loads[c] = 0.0
            last[c] = -1.0  # a new contact: no last load
            vec[6, c], vec[7, c] = np.inf, -np.inf  # and no law line
            for e in range(n_prev):
                if prev_i[i, 1 + e] == key:
                    for row in range(FE_LINE_ROWS):
                        vec[6 + row, c] = prev_f[i, 2 + row, e]
                    # the start: the last load plus its last change (a line through the last two steps' loads:
                    # the start's residual falls from about 1e-3 to below 1e-6 of the loads, and one Newton step
                    # reaches the 1e-12 tolerance where two were needed; the solution is the same to it)
                    last[c] = prev_f[i, 0, e]
                    loads[c] = prev_f[i, 0, e] + prev_f[i, 1, e]
                    break
        for c in range(m):
            prev_i[i, 1 + c] = ints[0, c]  # the keys, before the coupling's scratch takes ints
        for c in range(m):
            prev_f[i, 1, c] = last[c]  # parked: vec[4] is the Newton's residual
        fe_loads_into(g, law, table, m, th1, gx - ox, gy - oy, beta, vec, ints, ok, K, J, n_prev > 0, True)
        prev_i[i, 0] = m
        for c in range(m):
            f_last = prev_f[i, 1, c]
            prev_f[i, 1, c] = loads[c] - f_last if f_last >= 0.0 else 0.0  # no change known for a new contact
            prev_f[i, 0, c] = loads[c]
            for row in range(FE_LINE_ROWS):
                prev_f[i, 2 + row, c] = vec[6 + row, c]
        for c in range(m):
            f = loads[c]
            if f <= 0.0:
                continue
            px, py = table[c, C_PX], table[c, C_PY]
            fx, fy = table[c, C_FX], table[c, C_FY]
            touching += 1
            fwx, fwy = f * fx, f * fy  # on W; minus on the plate
            add_pair_force(xfrc, xipos, ob, pb, px, py, xpos[pb, 2], fwx, fwy)
            stats[i, 0] += f
            stats[i, 1] += fwx
            stats[i, 2] += fwy
            stats[i, 3] += (px - ox) * fwy - (py - oy) * fwx
            stats[i, 4] += 1.0
    return touching


def plate_forces(g, pc, out_body, plate_body, gamma, lb, window, beta, xpos, xmat, xipos, cvel, subtree_com, rootid,
                 xfrc, stats, table, slack, acc, reach, dt, win, vec, ints, ok, K, J, prev_i, prev_f):
    """The tooth forces of the pair law ``pc`` is: :func:`involute_forces` (a
    :class:`reducer.compliance.PairCompliance`, the scratch unused) or :func:`involute_forces_fe` (a
    :class:`reducer.compliance.FEPairLaw`). Chosen by type when compiled (the stub's :func:`overload`); from Python,
    by isinstance."""
    if isinstance(pc, FEPairLaw):
        return involute_forces_fe(g, pc, out_body, plate_body, gamma, lb, window, beta, xpos, xmat, xipos, cvel,
                                  subtree_com, rootid, xfrc, stats, table, slack, acc, reach, dt, win, vec, ints, ok,
                                  K, J, prev_i, prev_f)
    return involute_forces(g, pc, out_body, plate_body, gamma, lb, window, beta, xpos, xmat, xipos, cvel,
                           subtree_com, rootid, xfrc, stats, table, slack, acc, reach, dt, win)


def _pe_forces(g, pc, out_body, plate_body, gamma, lb, window, beta, xpos, xmat, xipos, cvel, subtree_com, rootid,
               xfrc, stats, table, slack, acc, reach, dt, win, vec, ints, ok, K, J, prev_i, prev_f):
    return involute_forces(g, pc, out_body, plate_body, gamma, lb, window, beta, xpos, xmat, xipos, cvel,
                           subtree_com, rootid, xfrc, stats, table, slack, acc, reach, dt, win)


def _fe_forces(g, pc, out_body, plate_body, gamma, lb, window, beta, xpos, xmat, xipos, cvel, subtree_com, rootid,
               xfrc, stats, table, slack, acc, reach, dt, win, vec, ints, ok, K, J, prev_i, prev_f):
    return involute_forces_fe(g, pc, out_body, plate_body, gamma, lb, window, beta, xpos, xmat, xipos, cvel,
                              subtree_com, rootid, xfrc, stats, table, slack, acc, reach, dt, win, vec, ints, ok, K, J,
                              prev_i, prev_f)


@overload(plate_forces)
def _plate_forces_compiled(g, pc, out_body, plate_body, gamma, lb, window, beta, xpos, xmat, xipos, cvel,
                           subtree_com, rootid, xfrc, stats, table, slack, acc, reach, dt, win, vec, ints, ok, K, J,
                           prev_i, prev_f):
    return _fe_forces if getattr(pc, "instance_class", None) is FEPairLaw else _pe_forces


@numba.njit(cache=True, nogil=True, _nrt=False)
def _steps(step1, step2, nstep, mp, dp, g, pc, out_body, plate_body, gamma, lb, window, beta, xpos, xmat, xipos,
           cvel, subtree_com, rootid, xfrc, stats, table, slack, acc, reach, dt, qvel, check, win, primed, vec, ints,
           ok, K, J, prev_i, prev_f):
    """``nstep`` MuJoCo steps with the involute tooth forces of each step's start state (``step1``/``step2``:
    ``mj_step1``/``mj_step2`` as ctypes functions). Returns ``(steps done, touching)``; stops early when a
    position or speed is not finite (``steps done < nstep``). ``primed``: the caller has just done ``mj_step1``
    on this state, so the first step does not repeat it (``mj_step1`` is a function of the positions and
    velocities alone, not of the controls: the records loop's measures leave it done)."""
    touching = 0
    for s in range(nstep):
        if s > 0 or not primed:
            step1(mp, dp)
        touching = plate_forces(g, pc, out_body, plate_body, gamma, lb, window, beta, xpos, xmat, xipos, cvel,
                                subtree_com, rootid, xfrc, stats, table, slack, acc, reach, dt, win, vec, ints, ok, K,
                                J, prev_i, prev_f)
        step2(mp, dp)
        if check:
            for q in range(qvel.size):
                if not math.isfinite(qvel[q]):
                    return s + 1, touching
    return nstep, touching


@numba.njit(cache=True, nogil=True)
def records(step1, step2, mp, dp, start, stop, every, dt, t, ctrl, act, drive, g, pc, out_body, plate_body, gamma,
            lb, window, beta, xpos, xmat, xipos, cvel, subtree_com, rootid, xfrc, stats, table, slack, acc, reach,
            skip_dt, qpos, qvel, qacc, site_xpos, site_xmat, qfrc_spring, qfrc_damper, iq, fq, col, defl, n, slip,
            warning_number, badqacc, rows, times, vec, ints, ok, K, J, prev_i, prev_f):
    """Records ``start .. stop - 1`` of a run in one call (:meth:`mbsim.contacts.base.ToothContact.advance_records`):
    per record the controls at the interval's mid-time ``t + every dt / 2`` (:func:`mbsim.measures.set_drive`),
    ``every`` steps of :func:`_steps` (``dt`` the model's timestep, ``skip_dt`` its skipping argument), ``t``
    advanced by ``dt`` per step done (MuJoCo's ``time += timestep``) into ``times[r]``, the measures into
    ``rows[r]``; returns ``(index after the last record done, t, touching)``, stopping after a record at which a
    speed is not finite or :func:`mbsim.measures.record_stop` is true."""
    touching = 0
    win = np.empty((2, 2), dtype=np.int64)
    primed = False  # the state's mj_step1 done (by the previous record's measures)
    for r in range(start, stop):
        set_drive(ctrl, act, drive, t + 0.5 * every * dt)
        done, touching = _steps(step1, step2, every, mp, dp, g, pc, out_body, plate_body, gamma, lb, window, beta,
                                xpos, xmat, xipos, cvel, subtree_com, rootid, xfrc, stats, table, slack, acc, reach,
                                skip_dt, qvel, True, win, primed, vec, ints, ok, K, J, prev_i, prev_f)
        for _ in range(done):
            t += dt
        times[r] = t
        row = rows[r]
        if done == every:
            step1(mp, dp)  # the kinematics and passive forces of the state reached (see mbsim.measures)
            primed = True  # and of the next record's first step
        measure_row(qpos, qvel, qacc, site_xpos, site_xmat, cvel, subtree_com, qfrc_spring, qfrc_damper, ctrl,
                    stats, iq, fq, col, row)
        if done < every or record_stop(row, defl, n, slip, qacc, warning_number, badqacc):
            return r + 1, t, touching
    return stop, t, touching


class InvoluteKernel:
    """The involute tooth contact of one compiled model (no tooth geoms): forces into ``data.xfrc_applied``."""

    def __init__(self, model: mujoco.MjModel, design, case, *, window: int = WINDOW_TEETH, beam_points: int = 400,
                 fe_law: FEPairLaw | None = None):
        """``fe_law``: the FE-informed pair law (``compliance_model = "fe"``, e.g.
        :func:`reducer.fe_law_tables.packaged_fe_pair_law` of ``design``) in place of the potential-energy
        compliance; not the default (docs/fe-validation.md section 4)."""
        m = ltca.design_model(design) if beam_points == 400 else ltca.ltca_model(design, beam_points=beam_points)
        self.geometry, self.compliance = m.geometry, m.compliance
        self.fe_law = fe_law
        if fe_law is not None:
            if not isinstance(fe_law, FEPairLaw):
                raise SolverError(f"the involute contact's fe_law: a {type(fe_law).__name__} is not allowed; must be "
                                  "a reducer.compliance.FEPairLaw")
            self.compliance = fe_law
        # the FE law's scratch (reducer.ltca.fe_scratch; one contact's worth, unused, with the potential-energy law)
        self.n = n = design.layout.n_plates
        size = FE_MAX_CLOSED if fe_law is not None else 1
        # + each plate's closed contacts of the last step (count and keys; loads, their last change and law lines):
        # the law's Newton starts from their line
        self.scratch = fe_scratch(size) + (np.zeros((n, size + 1), dtype=np.int64),
                                           np.zeros((n, 2 + FE_LINE_ROWS, size)))
        self.gamma = np.array([plate_tooth_turn(design, i) for i in range(n)])
        self.lb = float(design.layout.bearing_offset_m)
        self.window = int(window)
        self.beta = float(damping_per_stiffness(design, case))
        self.out_body = int(model.body("output").id)
        self.plate_body = np.array([model.body(f"n{i + 1}").id for i in range(n)], dtype=np.int64)
        self.rootid = np.asarray(model.body_rootid, dtype=np.int64)
        self.stats = np.zeros((n, 5))
        self.table = np.zeros((MAX_CONTACTS, N_COLUMNS))
        self.slack = np.zeros((n, 2, self.geometry.z1))
        self.acc = np.zeros(n)
        self.win = np.zeros((2, 2), dtype=np.int64)
        pair = InternalPair.from_design(design)
        # bound on a contact point's distance from W's centre: the plate's root circle plus the eccentricity, 2 mm
        self.reach = pair.gear2.root_diameter / 2 + pair.centre_distance + 2e-3
        self.skip = True  # skip teeth that cannot touch this step (exact; False examines the whole window)
        self.touching = 0

    def apply(self, model: mujoco.MjModel, data: mujoco.MjData) -> int:
        """Forces at the current kinematics (after ``mj_step1`` or ``mj_kinematics`` + ``mj_comPos`` +
        ``mj_comVel``) into ``data.xfrc_applied`` and :attr:`stats`."""
        self.touching = plate_forces(self.geometry, self.compliance, self.out_body, self.plate_body, self.gamma,
                                     self.lb, self.window, self.beta, data.xpos, data.xmat, data.xipos,
                                     data.cvel, data.subtree_com, self.rootid, data.xfrc_applied, self.stats,
                                     self.table, self.slack, self.acc, self.reach, self._dt(model), self.win,
                                     *self.scratch)
        return self.touching

    def _dt(self, model) -> float:
        return float(model.opt.timestep) if self.skip else 0.0

    def reset(self) -> None:
        """Forget the skipping bounds (after the state was set by hand)."""
        self.slack[:] = 0.0
        self.acc[:] = 0.0
        self.scratch[5][:, 0] = 0  # the FE law's Newton from the uncoupled loads again

    def step(self, model: mujoco.MjModel, data: mujoco.MjData, nstep: int, step_functions) -> int:
        """``nstep`` steps; ``step_functions`` the ctypes ``(mj_step1, mj_step2)`` (None: Python loop)."""
        if step_functions is None:
            for _ in range(nstep):
                mujoco.mj_step1(model, data)
                self.apply(model, data)
                mujoco.mj_step2(model, data)
            return nstep
        s1, s2 = step_functions
        done, self.touching = _steps(s1, s2, nstep, model._address, data._address, self.geometry, self.compliance,
                                     self.out_body, self.plate_body, self.gamma, self.lb, self.window, self.beta,
                                     data.xpos, data.xmat, data.xipos, data.cvel, data.subtree_com, self.rootid,
                                     data.xfrc_applied, self.stats, self.table, self.slack, self.acc, self.reach,
                                     self._dt(model), data.qvel, True, self.win, False, *self.scratch)
        return done

    def records(self, model: mujoco.MjModel, data: mujoco.MjData, plan, rows, times, start: int, stop: int,
                step_functions) -> int:
        """Records ``start .. stop - 1`` in one compiled call (:func:`records`; ``plan`` a
        :class:`mbsim.measures.RecordPlan`, ``step_functions`` the ctypes ``(mj_step1, mj_step2)``); returns the
        index after the last record done. ``data.time`` is checked to be the time the loop advanced."""
        s1, s2 = step_functions
        d, p = data, plan
        dt = float(model.opt.timestep)
        done, t, self.touching = records(
            s1, s2, model._address, d._address, start, stop, p.every, dt, d.time, d.ctrl, p.act, p.drive,
            self.geometry, self.compliance, self.out_body, self.plate_body, self.gamma, self.lb, self.window,
            self.beta, d.xpos, d.xmat, d.xipos, d.cvel, d.subtree_com, self.rootid, d.xfrc_applied, self.stats,
            self.table, self.slack, self.acc, self.reach, self._dt(model), d.qpos, d.qvel, d.qacc, d.site_xpos,
            d.site_xmat, d.qfrc_spring, d.qfrc_damper, p.iq, p.fq, p.col, p.defl, p.n, p.slip, d.warning.number,
            p.badqacc, rows, times, *self.scratch)
        if d.time != t:
            raise SolverError(f"the involute records loop: MuJoCo's time {d.time!r} s differs from the loop's {t!r} s "
                              "(the steps did not advance the time by the timestep)")
        return done

    def forward(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """``mj_forward`` with the tooth forces of the current state (no travel is added: the state is the one
        the last step left)."""
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_comVel(model, data)
        skip, self.skip = self.skip, False
        try:
            self.apply(model, data)
        finally:
            self.skip = skip
        mujoco.mj_forward(model, data)

    def contact_forces(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        """(k, 5): each contact carrying load at the current kinematics (after :meth:`forward`): its point (x, y, z
        of the plate's mid-plane, m) and its force on W (fx, fy, N), the elastic part ``-gap / lambda`` (the
        damping left out: the arrows of ``threering render``)."""
        from reducer import tooth_contact as tc

        g, ob = self.geometry, self.out_body
        ox, oy = data.xpos[ob, 0], data.xpos[ob, 1]
        th1 = math.atan2(data.xmat[ob, 3], data.xmat[ob, 0])
        rows = []
        for i, pb in enumerate(self.plate_body):
            c, s = data.xmat[pb, 0], data.xmat[pb, 3]
            gx, gy = data.xpos[pb, 0] - self.lb * c, data.xpos[pb, 1] - self.lb * s
            th2 = math.atan2(s, c) + self.gamma[i]
            if self.fe_law is not None:  # the closed contacts' loads together (their coupling), no damping
                t = tc.contacts(g, (ox, oy, th1, gx, gy, th2), gap_max=0.0)
                t = np.ascontiguousarray(t[t[:, tc.C_GAP] < 0.0])
                vec, ints, ok, K, J = self.scratch[:5]
                vec[2, :len(t)] = 0.0
                if len(t):
                    fe_loads_into(g, self.fe_law, t, len(t), th1, gx - ox, gy - oy, 0.0, vec, ints, ok, K, J, False)
                for r, f in zip(t, vec[3, :len(t)].copy(), strict=True):
                    if f > 0.0:
                        rows.append((r[tc.C_PX], r[tc.C_PY], data.xpos[pb, 2], f * r[tc.C_FX], f * r[tc.C_FY]))
                continue
            for r in tc.contacts(g, (ox, oy, th1, gx, gy, th2), gap_max=0.0):
                j, k = int(r[tc.C_J]), int(r[tc.C_K])
                lam = pair_compliance(self.compliance, ox, oy, th1 + j * g.pitch1 + g.dev1[j], gx, gy,
                                      th2 + k * g.pitch2 + g.dev2[k], r[tc.C_PX], r[tc.C_PY], r[tc.C_FX], r[tc.C_FY])
                f = -r[tc.C_GAP] / lam
                rows.append((r[tc.C_PX], r[tc.C_PY], data.xpos[pb, 2], f * r[tc.C_FX], f * r[tc.C_FY]))
        return np.array(rows).reshape(-1, 5)

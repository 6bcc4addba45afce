"""Quasi-static reference model of the three-ring reducer, independent of both dynamic solvers.

At each crank angle ``theta_c`` the mechanism is held in its nominal configuration (frames and signs:
:mod:`reducer.frames`) and loaded by the load torque ``T`` on the output. The equilibrium equations are

* torque balance of the output about its axis: ``sum_i r_b1 F_i = T``;
* force balance of the output on its bearings: ``sum_i F_i n_i + f_output_bearing = 0``;
* force and moment balance of each plate on its input and support bearings, loaded by ``-F_i n_i``
  acting on the line of action (moment arm ``r_b2`` about the plate centre);
* moment balance of the free support crankshaft about its fixed axis (it is driven only by the plates);
* each mesh force acts along its line of action (:func:`reducer.kinematics.line_of_action`).

Rigid statics alone cannot resolve the share among the N plates, the split between a plate's two bearings
and the angle of the free support crank (the structure is statically indeterminate), so the equations
are closed with the design's stiffnesses in one linear static solve ``K q = f`` about the nominal
configuration:

* ``q = (x_w, y_w, theta_w, x_0, y_0, theta_0, ..., x_{N-1}, y_{N-1}, theta_{N-1}, theta_s)``: small
  deviations of the output, of each plate and of the support crank from their nominal positions
  (world frame, metres and radians, CCW positive);
* mesh i: a spring of the design's *mean* mesh stiffness ``k_p`` on the deflection
  ``delta_i = n_i . (u_i - u_w) + r_b1 theta_w - r_b2 theta_i`` (compression positive);
* output bearing: ``count * k`` per direction at the output axis;
* plate bearings: an isotropic spring ``k`` between each hole of the plate (at ``+-l_b`` along ``x`` from
  its centre) and its crank pin. The input crank is prescribed (its pins do not move: the input shaft and
  its frame bearings are rigid); the support crank's pins move by ``theta_s e (-sin phi_i, cos phi_i)``;
* loads: ``+T`` about ``z`` on the output, gravity ``-m g`` along ``y`` when the case has it, and, when
  ``include_inertia`` is on, the d'Alembert force ``m_p e omega_c^2 (cos phi_i, sin phi_i)`` of each plate's
  circular translation (the only nominal acceleration of a body at constant crank speed).

With ``support_crank="fixed"`` the support pins are held instead (the support crank prescribed like the
input crank, as a model that drives both cranks assumes); that variant is for explaining differences, the
reference column uses the free crank.

Time-varying mesh stiffness, damping, backlash and transmission error are dynamic effects and are left out:
the model gives the mean mesh force per plate (``T / (N r_b1)`` by cyclic symmetry, exactly when the load
torque is the only load), its slow variation with crank angle and the bearing loads it causes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from reducer.compliance import check_compliance_model
from reducer.errors import DesignError
from reducer.fe_law_tables import pair_law_of
from reducer.gears import InternalPair
from reducer.kinematics import crank_phase, line_of_action, speed_ratio

OUTPUT_DOFS = 3
PLATE_DOFS = 3


def bearing_labels(n_plates: int) -> tuple[str, ...]:
    """Bearing labels of the result schema: "output", "n1_input", "n1_support", "n2_input", ..."""
    labels = ["output"]
    for i in range(n_plates):
        labels += [f"n{i + 1}_input", f"n{i + 1}_support"]
    return tuple(labels)


@dataclass(frozen=True)
class StaticsResult:
    """Quasi-static solution over a set of crank angles (world frame, SI).

    Shapes: ``crank_angle`` (n,), ``mesh_force`` (n, N) [N, compressive], ``mesh_force_vector`` (n, N, 2)
    [on the output], ``bearing_force[label]`` (n, 2) [force of the bearing on its body], ``displacement``
    (n, 3 N + 4) [the vector q of the module docstring], ``input_torque`` (n,) [torque the drive applies to
    the input crank, N m], ``load_torque`` [N m].
    """

    design_name: str
    crank_angle: np.ndarray
    mesh_force: np.ndarray
    mesh_force_vector: np.ndarray
    bearing_force: dict[str, np.ndarray]
    displacement: np.ndarray
    input_torque: np.ndarray
    load_torque: float
    base_radius_output: float
    include_inertia: bool
    options: dict[str, object] = field(default_factory=dict)

    @property
    def n_plates(self) -> int:
        return self.mesh_force.shape[1]

    @property
    def closed_form_mean_mesh_force(self) -> float:
        """T / (N r_b1): the mean mesh force per plate that cyclic symmetry and torque balance give."""
        return self.load_torque / (self.n_plates * self.base_radius_output)

    @property
    def mean_mesh_force(self) -> np.ndarray:
        """Mean over the crank angles of each plate's mesh force, shape (N,)."""
        return self.mesh_force.mean(axis=0)

    @property
    def mesh_force_variation(self) -> np.ndarray:
        """Mesh force minus its mean over the crank angles, shape (n, N)."""
        return self.mesh_force - self.mean_mesh_force

    @property
    def load_sharing(self) -> np.ndarray:
        """Load-sharing ratio N F_i / sum_j F_j at each crank angle, shape (n, N)."""
        total = self.mesh_force.sum(axis=1, keepdims=True)
        return self.n_plates * self.mesh_force / total

    def mean_bearing_load(self) -> dict[str, float]:
        """Mean magnitude of each bearing's force over the crank angles [N]."""
        return {k: float(np.linalg.norm(v, axis=1).mean()) for k, v in self.bearing_force.items()}

    def summary(self) -> dict[str, object]:
        """JSON-ready numbers (the statics column of the report)."""
        n = self.n_plates
        var = self.mesh_force_variation
        return {
            "design": self.design_name,
            "load_torque_N_m": self.load_torque,
            "include_inertia": self.include_inertia,
            "n_crank_angles": int(self.crank_angle.size),
            "closed_form_mean_mesh_force_N": self.closed_form_mean_mesh_force,
            "mean_mesh_force_N": {f"n{i + 1}": float(self.mean_mesh_force[i]) for i in range(n)},
            "mesh_force_variation_pp_N": {f"n{i + 1}": float(np.ptp(var[:, i])) for i in range(n)},
            "mesh_force_variation_rms_N": {f"n{i + 1}": float(np.sqrt(np.mean(var[:, i] ** 2))) for i in range(n)},
            "load_sharing_max": float(self.load_sharing.max()),
            "mean_bearing_load_N": self.mean_bearing_load(),
            "mean_input_torque_N_m": float(self.input_torque.mean()),
            **self.options,
        }


SUPPORT_CRANK_MODES = ("free", "fixed")


def _assemble(design, case, theta_c: float, *, include_inertia: bool, support_crank: str = "free",
              k_mesh: float | None = None, mesh_offset: float = 0.0):
    """Stiffness matrix, load vector and the maps from q to mesh deflections and bearing deflections.

    Returns ``K`` (m, m), ``f`` (m,), ``G`` (N, m) [mesh deflections delta = G q], ``bearings`` dict
    label -> (B (2, m), k) [relative displacement of the bearing = B q, its stiffness], the mesh normals
    (N, 2) and the support-crank pin offsets (N, 2) from the support axis. ``k_mesh`` (default the design's
    mean mesh stiffness) and ``mesh_offset`` (m, the deflection at which a mesh carries no load) set the meshes.
    """
    pair = InternalPair.from_design(design)
    n = design.layout.n_plates
    m = OUTPUT_DOFS + PLATE_DOFS * n + 1
    i_s = m - 1  # support crank rotation
    rb1, rb2 = pair.base_radius1, pair.base_radius2
    e = pair.centre_distance
    lb = design.layout.bearing_offset_m
    k_mesh = design.mesh.mean_stiffness_N_per_m if k_mesh is None else k_mesh
    k_ob = design.output_bearing.stiffness_N_per_m * design.output_bearing.count
    k_pb = design.planetary_bearing.stiffness_N_per_m

    G = np.zeros((n, m))
    normals = np.zeros((n, 2))
    pins = np.zeros((n, 2))
    bearings: dict[str, tuple[np.ndarray, float]] = {}
    B = np.zeros((2, m))
    B[0, 0] = B[1, 1] = 1.0
    bearings["output"] = (B, k_ob)
    f = np.zeros(m)
    f[2] = case.load_torque_N_m
    g = case.gravity_m_per_s2
    f[1] -= design.output_gear.mass_kg * g
    omega = case.input_speed_rad_per_s
    for i in range(n):
        loa = line_of_action(design, theta_c, i)
        nx, ny = loa.normal
        normals[i] = loa.normal
        p = OUTPUT_DOFS + PLATE_DOFS * i
        G[i, [0, 1, 2]] = (-nx, -ny, rb1)
        G[i, [p, p + 1, p + 2]] = (nx, ny, -rb2)
        phi = theta_c + crank_phase(i, n)
        pins[i] = (e * math.cos(phi), e * math.sin(phi))
        # input hole at +l_b: plate point moves (x_i, y_i + l_b theta_i); the input pin is fixed
        B = np.zeros((2, m))
        B[0, p] = 1.0
        B[1, p + 1] = 1.0
        B[1, p + 2] = lb
        bearings[f"n{i + 1}_input"] = (B, k_pb)
        # support hole at -l_b: plate point moves (x_i, y_i - l_b theta_i); the pin moves theta_s e (-sin, cos)
        B = np.zeros((2, m))
        B[0, p] = 1.0
        B[1, p + 1] = 1.0
        B[1, p + 2] = -lb
        if support_crank == "free":
            B[0, i_s] = e * math.sin(phi)
            B[1, i_s] = -e * math.cos(phi)
        bearings[f"n{i + 1}_support"] = (B, k_pb)
        f[p + 1] -= design.plate_gear.mass_kg * g
        if include_inertia:
            f[p] += design.plate_gear.mass_kg * e * omega**2 * math.cos(phi)
            f[p + 1] += design.plate_gear.mass_kg * e * omega**2 * math.sin(phi)
    K = k_mesh * G.T @ G
    f += k_mesh * mesh_offset * G.sum(axis=0)  # F_i = k (G_i q - offset): the offset acts as a load
    for B, k in bearings.values():
        K += k * B.T @ B
    if support_crank == "fixed":
        K[i_s, i_s] = 1.0  # theta_s decoupled and unloaded: it solves to 0 (support pins held)
    return K, f, G, bearings, normals, pins


MESH_MODELS = ("spring", "tooth_pairs")
NEWTON_TOL_M = 1e-13  # the tooth-pair statics stops when no coordinate moves by more (m, or rad x 0.1 m)


def _tooth_pair_mesh(design, fe_law=None):
    """``gen(theta_c, q) -> (generalised mesh forces (m,), per-plate (N, 6) of reducer.ltca.mesh_forces)``; with
    ``fe_law`` (a :class:`reducer.compliance.FEPairLaw`) the FE pair law's
    (:func:`reducer.ltca.static_mesh_forces_fe`)."""
    from reducer import ltca
    from reducer.kinematics import plate_tooth_turn

    model = ltca.design_model(design)
    mesh_forces = ltca.static_mesh_forces if fe_law is None else ltca.static_mesh_forces_fe
    law = model.compliance if fe_law is None else fe_law
    n = design.layout.n_plates
    e = InternalPair.from_design(design).centre_distance
    turns = np.array([plate_tooth_turn(design, i) for i in range(n)])
    ratio = speed_ratio(design)

    def gen(theta_c: float, q: np.ndarray):
        phi = theta_c + np.array([crank_phase(i, n) for i in range(n)])
        p = OUTPUT_DOFS + PLATE_DOFS * np.arange(n)
        plates = np.column_stack([e * np.cos(phi) + q[p], e * np.sin(phi) + q[p + 1], turns + q[p + 2]])
        fm = mesh_forces(model.geometry, law, q[0], q[1], ratio * theta_c + q[2], plates, ltca.PAIR_WINDOW_TEETH)
        out = np.zeros(q.size)
        out[:3] = fm[:, :3].sum(axis=0)
        out[p], out[p + 1], out[p + 2] = -fm[:, 0], -fm[:, 1], fm[:, 3]
        return out, fm

    return gen


def _newton(gen, theta_c: float, K: np.ndarray, f: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Solve ``f - K q + gen(theta_c, q) = 0`` (bearings linear, meshes the tooth pairs) from ``q`` by Newton's
    method with a finite-difference Jacobian of the meshes (steps 1 nm, 10 nrad)."""
    steps = np.full(q.size, 1e-9)
    steps[2::3] = 1e-8
    steps[-1] = 1e-8  # the support crank's turn
    for _ in range(30):
        g0, _ = gen(theta_c, q)
        r = f - K @ q + g0
        J = -K.copy()
        for k in range(q.size):
            dq = q.copy()
            dq[k] += steps[k]
            J[:, k] += (gen(theta_c, dq)[0] - g0) / steps[k]
        step = np.linalg.solve(J, -r)
        q = q + step
        if np.max(np.abs(step * np.where(steps > 1e-9, 0.1, 1.0))) < NEWTON_TOL_M:
            return q
    raise DesignError(f"statics: the tooth-pair equilibrium did not converge at crank angle {theta_c:g} rad")


def solve_statics(
    design,
    case,
    *,
    crank_angles: np.ndarray | None = None,
    n_angles: int = 360,
    include_inertia: bool = True,
    support_crank: str = "free",
    mesh_stiffness_N_per_m: float | None = None,
    mesh_offset_m: float = 0.0,
    mesh_model: str = "spring",
    compliance_model: str | None = None,
) -> StaticsResult:
    """Solve the quasi-static model at each crank angle.

    ``support_crank``: ``"free"`` (the mechanism: the support crank turns only as the plates drive it) or
    ``"fixed"`` (its pins held on their nominal circle, as a model that prescribes both cranks does).

    ``crank_angles`` (n,) [rad] defaults to ``n_angles`` equally spaced angles over one revolution
    ``[0, 2 pi)``, so means over them are means over a crank cycle.

    ``mesh_stiffness_N_per_m`` (default: the design's mean ``k_m``) and ``mesh_offset_m`` (default 0) describe the
    meshes as the judged dynamic models have them: ``F = k (delta - offset)``; for the lumped model's LTCA mesh
    the mean tangent stiffness and the mean of its excitation ``e`` (:func:`statics_mesh_of`), so that the
    reference shares the judged models' tooth physics (a mean over the mesh cycle: the statics has no mesh phase).

    ``mesh_model = "tooth_pairs"``: each mesh is the LTCA's tooth pairs at the pose instead
    (:func:`reducer.ltca.static_mesh_forces`, the judged lumped mesh ``stiffness_model = "ltca"`` and the involute
    contact's law): the equilibrium is solved by Newton's method from the spring solution, at each crank angle
    with its own mesh phase (360 crank angles sample 45 phases of the mesh cycle: the crank-order statistics
    average over them); ``mesh_force`` is then the sum of the contact normal forces and ``mesh_force_vector``
    their resultant on W, as the solvers report them. ``compliance_model`` (None: the default,
    :data:`reducer.compliance.DEFAULT_COMPLIANCE_MODEL`): the tooth pairs' compliance
    (:data:`reducer.compliance.COMPLIANCE_MODELS`; ``"fe"``: the design's committed FE pair law,
    :func:`reducer.ltca.static_mesh_forces_fe`); unused by the spring mesh.
    """
    if mesh_model not in MESH_MODELS:
        raise DesignError(f"statics mesh_model: {mesh_model!r} is not allowed; one of {MESH_MODELS}")
    if crank_angles is None:
        if not isinstance(n_angles, int) or n_angles < 1:
            raise DesignError(f"statics n_angles: {n_angles!r} is not allowed; must be an integer >= 1")
        crank_angles = np.arange(n_angles) * (2 * math.pi / n_angles)
    crank_angles = np.atleast_1d(np.asarray(crank_angles, dtype=float))
    if support_crank not in SUPPORT_CRANK_MODES:
        raise DesignError(f"statics support_crank: {support_crank!r} is not allowed; one of {SUPPORT_CRANK_MODES}")
    n = design.layout.n_plates
    labels = bearing_labels(n)
    pair = InternalPair.from_design(design)
    n_t = crank_angles.size
    mesh_force = np.zeros((n_t, n))
    mesh_vec = np.zeros((n_t, n, 2))
    bforce = {k: np.zeros((n_t, 2)) for k in labels}
    disp = np.zeros((n_t, OUTPUT_DOFS + PLATE_DOFS * n + 1))
    t_in = np.zeros(n_t)
    k_mesh = design.mesh.mean_stiffness_N_per_m if mesh_stiffness_N_per_m is None else mesh_stiffness_N_per_m
    if not (math.isfinite(k_mesh) and k_mesh > 0 and math.isfinite(mesh_offset_m)):
        raise DesignError(f"statics mesh: stiffness {k_mesh!r} N/m and offset {mesh_offset_m!r} m are not allowed; "
                          "the stiffness must be finite and > 0, the offset finite")
    compliance_model = check_compliance_model(compliance_model)
    pairs = _tooth_pair_mesh(design, pair_law_of(design, compliance_model)) if mesh_model == "tooth_pairs" else None
    for j, theta in enumerate(crank_angles):
        K, f, G, bearings, normals, pins = _assemble(
            design, case, float(theta), include_inertia=include_inertia, support_crank=support_crank,
            k_mesh=k_mesh, mesh_offset=mesh_offset_m,
        )
        q = np.linalg.solve(K, f)
        if mesh_model == "tooth_pairs":
            K_b = K - k_mesh * G.T @ G
            f_b = f - k_mesh * mesh_offset_m * G.sum(axis=0)
            if support_crank == "fixed":
                K_b[-1, -1] = 1.0
            q = _newton(pairs, float(theta), K_b, f_b, q)
            fm = pairs(float(theta), q)[1]
            mesh_force[j] = fm[:, 4]
            mesh_vec[j] = fm[:, :2]
        else:
            mesh_force[j] = k_mesh * (G @ q - mesh_offset_m)
            mesh_vec[j] = mesh_force[j][:, None] * normals
        disp[j] = q
        for label, (B, k) in bearings.items():
            bforce[label][j] = -k * (B @ q)
        # the plates push on the input crank pins with minus the force of the bearings on the plates
        for i in range(n):
            fp = -bforce[f"n{i + 1}_input"][j]
            t_in[j] -= pins[i, 0] * fp[1] - pins[i, 1] * fp[0]  # the drive balances the pins' moment
    return StaticsResult(
        design_name=design.name,
        crank_angle=crank_angles,
        mesh_force=mesh_force,
        mesh_force_vector=mesh_vec,
        bearing_force=bforce,
        displacement=disp,
        input_torque=t_in,
        load_torque=float(case.load_torque_N_m),
        base_radius_output=pair.base_radius1,
        include_inertia=include_inertia,
        options={
            "kinematic_input_torque_N_m": case.load_torque_N_m * abs(speed_ratio(design)),
            "support_crank": support_crank,
            "mesh_stiffness_N_per_m": k_mesh,
            "mesh_offset_m": mesh_offset_m,
            "mesh_model": mesh_model,
            **({"compliance_model": compliance_model} if mesh_model == "tooth_pairs" else {}),
        },
    )


def statics_mesh_of(design, case, lumped_options: dict) -> dict:
    """``solve_statics`` mesh options matching a lumped run's options: for ``stiffness_model = "ltca"`` the tooth
    pairs (``mesh_model = "tooth_pairs"``, started from the spring below); for ``"ltca_linear"`` the mean tangent
    stiffness of the LTCA at the case's load and the mean of its excitation (``lumped.model.ltca_tables``);
    otherwise none (the design's ``k_m``). The run's ``compliance_model`` (None: the default) is the statics'."""
    model = lumped_options.get("stiffness_model") or design.mesh.stiffness_model
    if model not in ("ltca", "ltca_linear"):
        return {}
    from lumped.model import ltca_tables

    compliance_model = check_compliance_model(lumped_options.get("compliance_model"))
    fe_law = pair_law_of(design, compliance_model)
    if model == "ltca":  # the spring only starts the Newton solve: at least 1 N m per plate (the pairs need no load)
        case = case.with_changes(load_torque_N_m=max(case.load_torque_N_m, float(design.layout.n_plates)))
    k_mean, _, te_table, _ = ltca_tables(design, case, fe_law=fe_law)
    spring = {"mesh_stiffness_N_per_m": k_mean, "mesh_offset_m": float(np.mean(te_table))}
    return {**spring, "mesh_model": "tooth_pairs", "compliance_model": compliance_model} if model == "ltca" else spring

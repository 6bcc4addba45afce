"""Mesh parameters both solvers take from the design: the mesh damping of Eq. 14 (corrected).

The lumped model (:mod:`lumped.model`) uses it as ``c_m`` of the mesh; the MuJoCo prototype
(:mod:`mbsim.builder`, :mod:`mbsim.calibrate`) shares it over the contacts in proportion to their stiffness.
Defined once here so that a design with ``damping_model = "ratio"`` damps both the same.
"""

from __future__ import annotations

import math

from reducer import ltca
from reducer.design import MESH_DAMPING_MODELS
from reducer.errors import DesignError
from reducer.gears import InternalPair


def mesh_damping(design, *, model: str | None = None, mesh_stiffness: float | None = None) -> float:
    """Mesh damping c_m (N s/m): Table 2's value ("table") or Eq. 14 corrected ("ratio"); ``model`` overrides
    the design's ``mesh.damping_model``, ``mesh_stiffness`` (N/m) its mean stiffness.

    Eq. 14 corrected: ``c_m = 2 xi_m sqrt(k_m I1 I2 / (I1 r_b2^2 + I2 r_b1^2))`` - twice the damping ratio times
    the square root of the mesh stiffness and the equivalent mass of the two gears along the line of action
    ``m_e = 1 / (r_b1^2 / I1 + r_b2^2 / I2)``. The printed form has ``r_b1^2 r_b2^2`` in the numerator (wrong
    units: N s m) and the indices swapped in the denominator (``I1 r_b1^2 + I2 r_b2^2``).
    """
    model = model or design.mesh.damping_model
    if model == "table":
        return design.mesh.damping_N_s_per_m
    if model != "ratio":
        raise DesignError(f"mesh damping model {model!r} is not allowed; one of {MESH_DAMPING_MODELS}")
    pair = InternalPair.from_design(design)
    k = mesh_stiffness if mesh_stiffness is not None else design.mesh.mean_stiffness_N_per_m
    i1, i2 = design.output_gear.inertia_kg_m2, design.plate_gear.inertia_kg_m2
    rb1, rb2 = pair.base_radius1, pair.base_radius2
    m_e = i1 * i2 / (i1 * rb2**2 + i2 * rb1**2)
    return 2.0 * design.mesh.damping_ratio * math.sqrt(k * m_e)


__all__ = ["mesh_damping"]


def damping_per_stiffness(design, case, *, model: str | None = None, fe_law=None) -> float:
    """``beta = c_m / k_ref`` (s): the mesh damping per unit mesh stiffness of the tooth-pair models (the involute
    contact of :mod:`mbsim.contacts.involute_kernel` and the lumped LTCA mesh law, ``stiffness_model = "ltca"``), so
    that each pair is damped in proportion to its stiffness. ``"table"``: Table 2's ``c_m`` over its ``k_m``;
    ``"ratio"``: Eq. 14's ``c_m`` at the LTCA's mean tangent stiffness over that stiffness (the mesh mode then has the
    design's damping ratio about the loaded state). ``model`` overrides the design's ``mesh.damping_model``.
    ``fe_law`` (a :class:`reducer.compliance.FEPairLaw`): that LTCA stiffness from the LTCA with the FE pair law."""
    model = model or design.mesh.damping_model
    if model == "table":
        return design.mesh.damping_N_s_per_m / design.mesh.mean_stiffness_N_per_m
    torque = case.load_torque_N_m / design.layout.n_plates
    kw = {} if fe_law is None else {"compliance_model": "fe", "fe_law": fe_law}
    k_t = float(ltca.mesh_cycle(ltca.design_model(design), [max(torque, 1.0)], n_positions=32, **kw)
                .k_tangent.mean())
    return mesh_damping(design, model=model, mesh_stiffness=k_t) / k_t

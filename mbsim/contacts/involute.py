"""``contact_model = "involute"``: exact involute tooth pairs with the shared tooth compliance
(:mod:`mbsim.contacts.involute_kernel`), applied as body forces; no tooth geoms, no calibration (the static stiffness is
the tooth compliance)."""

from __future__ import annotations

from mbsim.contacts.base import ContactPlan, ToothContact
from mbsim.contacts.involute_kernel import InvoluteKernel
from mbsim.params import INVOLUTE_TIMESTEP_S
from mbsim.stepping import step_functions
from reducer.errors import SolverError


class InvoluteContact(ToothContact):
    """Adapter of :class:`mbsim.contacts.involute_kernel.InvoluteKernel` (``kernel``) to the contact interface."""

    name = "involute"
    tooth_geoms = False
    calibrated = False
    default_timestep_s = INVOLUTE_TIMESTEP_S

    @classmethod
    def plan(cls, design, case, options, *, prune=None) -> ContactPlan:
        if getattr(case, "friction_coefficient", 0.0) > 0:
            raise SolverError(f"contact_model = 'involute': friction coefficient {case.friction_coefficient:g}; the "
                              "involute contact is frictionless (use contact_model = 'mesh' for friction)")
        return ContactPlan()

    @classmethod
    def stiffness_bound(cls, design, case) -> float | None:
        """The LTCA's largest tangent mesh stiffness over a mesh cycle at twice the case's load per plate (the
        stiffness grows with load as pairs close: docs/ltca.md)."""
        from reducer import ltca

        torque = 2.0 * max(case.load_torque_N_m, 1.0) / design.layout.n_plates
        return float(ltca.mesh_cycle(ltca.design_model(design), [torque], n_positions=32).k_tangent.max())

    def __init__(self, model, design, case, options, plan: ContactPlan):
        from reducer.fe_law_tables import pair_law_of

        self.kernel = InvoluteKernel(model, design, case, beam_points=options.tooth_beam_points,
                                     fe_law=pair_law_of(design, options.compliance_model))
        self.use_compiled = True  # False: the same steps from Python (tests compare the two)

    def begin(self, model, data) -> None:
        self.kernel.reset()

    def step(self, model, data) -> None:
        self.advance(model, data, 1)

    def advance(self, model, data, nstep: int) -> None:
        fns = step_functions() if self.use_compiled else None
        self.kernel.step(model, data, nstep, fns)

    def advance_records(self, model, data, plan, rows, times, start, stop):
        fns = step_functions() if self.use_compiled else None
        if fns is None:
            return None
        return self.kernel.records(model, data, plan, rows, times, start, stop, fns)

    def forward(self, model, data) -> None:
        self.kernel.forward(model, data)

    def contact_forces(self, model, data):
        return self.kernel.contact_forces(model, data)

    def plate_sums(self, model, data):
        return self.kernel.stats.copy()

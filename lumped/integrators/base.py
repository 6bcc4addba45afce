"""The interface of a lumped integrator (:mod:`lumped.integrators`)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


class Integrator:
    """Integrates ``y' = lumped.model.rhs(t, y, p)`` over sample times; one subclass per method.

    ``name``: its registry name. ``compiled_rhs``: it calls the compiled right-hand side (the tooth-pair mesh,
    ``stiffness_model = "ltca"``, is refused by the others: its Python right-hand side evaluates every tooth pair in
    Python). ``default_rtol``: its tolerance when the caller gives none.
    """

    name: str = ""
    compiled_rhs: bool = True
    default_rtol: float = 1e-6

    def first_use_compiles(self) -> bool:
        """Whether the next call compiles (or loads from numba's cache) before it integrates."""
        return False

    def integrate(self, p, t_out: np.ndarray, y0: np.ndarray, *, rtol: float, scale: np.ndarray,
                  limits: np.ndarray, advance: Callable[[float], None] | None, substeps: int, jac_every: int,
                  max_newton: int) -> tuple[np.ndarray, dict]:
        """(Y (n_t, 2 n_dof) at ``t_out`` (n_t,) from ``y0``, info). ``scale`` (2 n_dof,): typical magnitudes of the
        state (:func:`lumped.solve.state_scale`); ``limits`` (n_dof,): the runaway bounds of ``|q|``; ``advance(dt)``:
        called as the integration passes samples (the progress bar). ``substeps``, ``jac_every``, ``max_newton``:
        the fixed-step implicit methods' options. A divergence raises :class:`reducer.errors.SolverError`."""
        raise NotImplementedError


_REASONS = {1: "the state became non-finite (NaN/inf)",
            2: "the motion ran away (deviation beyond the eccentricity or one tooth pitch)",
            3: "the implicit solver's Newton iteration failed"}


def check_divergence(status: int, t_stop: float, y: np.ndarray | None, p, limits: np.ndarray) -> None:
    """Raise :class:`reducer.errors.SolverError` for a status other than 0 (1 non-finite state, 2 runaway beyond
    ``limits``, 3 Newton failed), naming the simulated time and, from the state ``y`` there, the coordinate."""
    if status == 0:
        return
    from lumped import model
    from reducer.errors import SolverError

    names = model.dof_names(p.n_plates, support_crank=model.support_crank_name(p))
    where = ""
    if y is not None:
        n = len(names)
        bad = np.flatnonzero(~np.isfinite(y))
        if bad.size:  # the first coordinate (or rate) that became non-finite
            j = int(bad[0])
            where = f"; first non-finite: {names[j] if j < n else 'the rate of ' + names[j - n]}"
        else:
            ratio = np.abs(y[:n]) / limits
            j = int(np.argmax(ratio))
            where = f"; largest deviation in {names[j]} = {y[j]:.3g} ({ratio[j]:.3g} x its runaway bound)"
    raise SolverError(f"lumped run diverged at t = {t_stop:.6g} s: {_REASONS[status]}{where}")

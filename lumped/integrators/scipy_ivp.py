"""``"rk45"``, ``"lsoda"``, ``"radau"``: scipy.integrate's solvers, stepped here and sampled by their dense output.

``"rk45"`` is the reference: ``scipy.integrate.RK45`` (the paper's method) with the Python/numpy right-hand side
:func:`lumped.model.rhs`. Explicit, so its step is stability-limited by the bearing damping (largest real eigenvalue
of the linearised first-order system about -7.5e5 1/s for the paper's design, i.e. steps of a few microseconds).
``"lsoda"`` and ``"radau"`` are scipy's stiff integrators with the compiled right-hand side and finite-difference
Jacobian (:mod:`lumped.compiled`), for comparison by measurement (benchmarks/lumped_speed.py); their per-step Python
overhead keeps them slower than sdirk. The absolute tolerance is ``1e-3 rtol`` times the state's scale.
"""

from __future__ import annotations

import numpy as np

from lumped import model
from lumped.compiled import jacobian_compiled, rhs_compiled
from lumped.integrators.base import Integrator, check_divergence
from reducer.errors import SolverError


class ScipyMethod(Integrator):
    """One of scipy's ``OdeSolver`` classes (``solver``, its name in scipy.integrate), stepped over the samples.

    Divergence is judged on *accepted* steps only (an explicit method's rejected trial stages may be far off).
    The fixed-step options (``substeps``, ``jac_every``, ``max_newton``) do not apply."""

    solver = ""

    def functions(self, p, scale):
        """(fun(t, y), jac(t, y) or None) that the solver calls."""
        return (lambda t, y: rhs_compiled(t, y, p)), (lambda t, y: jacobian_compiled(t, y, p, scale))

    def integrate(self, p, t_out, y0, *, rtol, scale, limits, advance, substeps, jac_every, max_newton):
        import scipy.integrate

        fun, jac = self.functions(p, scale)
        atol = 1e-3 * rtol * scale
        kw = {"jac": jac} if jac is not None else {}
        solver = getattr(scipy.integrate, self.solver)(fun, float(t_out[0]), y0, float(t_out[-1]), rtol=rtol,
                                                       atol=atol, **kw)
        n_dof = y0.size // 2
        Y = np.empty((t_out.size, y0.size))
        Y[0] = y0
        k = 1
        while k < t_out.size:
            msg = solver.step()
            if solver.status == "failed":
                raise SolverError(f"lumped run ({self.name}) failed at t = {solver.t:.6g} s: {msg}")
            y = solver.y
            if not np.all(np.isfinite(y)):
                check_divergence(1, solver.t, y, p, limits)
            if np.any(np.abs(y[:n_dof]) > limits):
                check_divergence(2, solver.t, y, p, limits)
            j = k
            while j < t_out.size and t_out[j] <= solver.t:
                j += 1
            if j > k:
                dense = solver.dense_output()
                Y[k:j] = dense(t_out[k:j]).T
                if advance is not None:
                    advance(t_out[j - 1] - t_out[k - 1])
                k = j
            if solver.status == "finished" and k < t_out.size:
                Y[k:] = solver.y
                k = t_out.size
        return Y, {"rhs_evaluations": int(solver.nfev), "rtol": rtol}


class RK45(ScipyMethod):
    """The reference: scipy's RK45 with the numpy right-hand side (no Jacobian)."""

    name = "rk45"
    solver = "RK45"
    compiled_rhs = False

    def functions(self, p, scale):
        return (lambda t, y: model.rhs(t, y, p)), None


class LSODA(ScipyMethod):
    name = "lsoda"
    solver = "LSODA"


class Radau(ScipyMethod):
    name = "radau"
    solver = "Radau"

"""The 12-DOF nonlinear lumped-parameter model of the three-ring reducer (paper section 2), see docs/lumped-model.md.

Modules: :mod:`lumped.model` (coordinates, parameters, the one definition of the equations of motion, M/K/C),
:mod:`lumped.stiffness` (harmonic and Ishikawa mesh stiffness), :mod:`lumped.modal` (Eq. 15-16; its named
variants in :mod:`lumped.variants`),
:mod:`lumped.solve` (the run contract, steady statistics), :mod:`lumped.integrators` (the integrators by name:
RK45 reference, compiled SDIRK fast path, LSODA, Radau), :mod:`lumped.compiled` (the numba twins),
:mod:`lumped.plots` (figures from result files).

Imports reducer only; never mbsim, never comparison.
"""

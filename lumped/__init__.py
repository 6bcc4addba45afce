"""The 12-DOF lumped-parameter model of the reducer (paper section 2), its integrators and its modal analysis: the fast
reference solver (docs/lumped-model.md). Floor 2: imports reducer only, never mbsim, fe, comparison or above.
"""

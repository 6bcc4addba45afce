"""Finite-element truth for the tooth pairs of W and a ring plate (docs/fe-validation.md); scikit-fem and gmsh are the
optional extra ``[fe]``. Floor 2, beside lumped and mbsim: imports reducer only.
"""

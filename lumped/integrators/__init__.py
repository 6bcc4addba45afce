"""The lumped model's time integrators, one module per method, chosen by name from :mod:`lumped.integrators.registry`
(the plain-data list of their names); :data:`lumped.solve.METHODS` maps each name to its
integrator. Adding one: a module here with an :class:`lumped.integrators.base.Integrator` class, and its entry in
:data:`lumped.integrators.registry.ENTRIES`.

This package's ``__init__`` imports nothing, so that the registry loads without numba or scipy.
"""

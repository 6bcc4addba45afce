"""The lumped model's time integrators, one module a method, named in the plain-data list of
:mod:`lumped.integrators.registry` (:data:`lumped.solve.METHODS` maps each name to its integrator); imports nothing.
"""

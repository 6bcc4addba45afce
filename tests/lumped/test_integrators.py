"""The integrator registry (lumped/integrators/registry.py): one entry per integrator, the plain-data list that
every other list of method names comes from, and a registry module that loads without numba or scipy."""

from __future__ import annotations

import subprocess
import sys

import pytest

from lumped.integrators import registry
from reducer.errors import DesignError


def test_every_entry_loads_a_class_that_says_what_its_entry_says():
    from lumped import solve
    from lumped.integrators.base import Integrator

    assert tuple(solve.METHODS) == registry.names()
    for e in registry.ENTRIES:
        cls = registry.load(e.name)
        assert issubclass(cls, Integrator)
        assert cls.name == e.name
        assert isinstance(solve.METHODS[e.name], cls)
    assert solve.DEFAULT_METHOD == registry.DEFAULT
    assert sum(e.default for e in registry.ENTRIES) == 1


def test_the_registry_imports_neither_numba_nor_scipy():
    probe = ("import sys; import lumped.integrators.registry as r; r.names(); "
             "print(sorted(m for m in ('numba', 'scipy') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.strip() == "[]"


def test_an_unknown_method_is_refused_naming_the_registered_ones():
    from lumped import solve
    from lumped.model import build_params
    from reducer.design import DEFAULT_DESIGN, load_design

    with pytest.raises(DesignError, match=r"'euler' is not allowed; one of \('sdirk', 'rk45', 'lsoda', 'radau'\)"):
        registry.entry("euler")
    design = load_design(DEFAULT_DESIGN)
    case = design.case("paper").with_changes(duration_s=0.03)
    with pytest.raises(DesignError, match="'euler' is not allowed"):
        solve.integrate(build_params(design, case), [0.0, 1e-4], method="euler")


def test_the_lumped_command_offers_exactly_the_registered_methods():
    import argparse

    from cli import lumped as cmd

    parser = argparse.ArgumentParser()
    cmd.register(parser.add_subparsers())
    sub = parser._subparsers._group_actions[0].choices["lumped"]
    method = next(a for a in sub._actions if a.dest == "method")
    assert tuple(method.choices) == registry.names()
    assert method.default == registry.DEFAULT

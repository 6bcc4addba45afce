"""The lumped model's integrators by name, as plain data: the one list that every other list of method names comes
from.

An entry says where an integrator's class lives (``module``, ``class_name``: :func:`load` imports it only when it
is asked for), the one line that describes it in the commands' help (``description``), and which one is the
default of the library and the commands (``default``, exactly one). :data:`lumped.solve.METHODS` is derived from
:data:`ENTRIES`, and so are ``threering lumped --method``'s choices, default and help (tests/lumped/test_integrators.py
holds them equal). This module imports neither numba nor scipy (the test
holds it to that too, and that each registered class says what its entry says), so the command line can build its
parser from it without loading a solver.

Adding an integrator: a module ``lumped/integrators/<name>.py`` with its :class:`~lumped.integrators.base.Integrator`
class, and one entry in :data:`ENTRIES` (docs/lumped-model.md, section 5).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass

from reducer.errors import DesignError


@dataclass(frozen=True)
class MethodEntry:
    """One integrator: its name (``lumped.solve.run(method=...)``, ``threering lumped --method``), its class
    (``module``, ``class_name``) and its line of help."""

    name: str
    module: str
    class_name: str
    description: str
    default: bool = False


ENTRIES: tuple[MethodEntry, ...] = (
    MethodEntry("sdirk", "lumped.integrators.sdirk", "SDIRK", default=True,
                description="2-stage L-stable SDIRK, compiled with numba, fixed substeps per sample (the fast path)"),
    MethodEntry("rk45", "lumped.integrators.scipy_ivp", "RK45",
                description="scipy's RK45 with the numpy right-hand side (the paper's method; the reference, slow)"),
    MethodEntry("lsoda", "lumped.integrators.scipy_ivp", "LSODA",
                description="scipy's LSODA with the compiled right-hand side and Jacobian"),
    MethodEntry("radau", "lumped.integrators.scipy_ivp", "Radau",
                description="scipy's Radau with the compiled right-hand side and Jacobian"),
)
REGISTRY: dict[str, MethodEntry] = {e.name: e for e in ENTRIES}
DEFAULT: str = next(e.name for e in ENTRIES if e.default)


def entry(name: str) -> MethodEntry:
    """The entry registered as ``name`` (DesignError naming the registered ones otherwise)."""
    try:
        return REGISTRY[name]
    except (KeyError, TypeError):
        raise DesignError(f"lumped solver method {name!r} is not allowed; one of {names()}") from None


def names() -> tuple[str, ...]:
    """Every registered integrator, in the registry's order."""
    return tuple(REGISTRY)


def load(name: str):
    """The integrator class registered as ``name`` (imports its module)."""
    e = entry(name)
    return getattr(importlib.import_module(e.module), e.class_name)

"""The names of the tooth-pair compliance models and the default (no numba: the command line's parsers read them
before any solver is imported). :mod:`reducer.compliance` holds the models themselves."""

from __future__ import annotations

from reducer.errors import DesignError

COMPLIANCE_MODELS = ("potential_energy", "fe")
"""The tooth-pair compliance models: ``"potential_energy"`` (independent teeth:
:func:`reducer.compliance.pair_compliance`) and ``"fe"`` (:class:`reducer.compliance.FEPairLaw`: FE single-pair laws
and the FE coupling between pairs)."""
DEFAULT_COMPLIANCE_MODEL = "potential_energy"
"""The compliance model of the lumped tooth-pair mesh, the involute contact and the tooth-pair statics when none is
chosen (``compliance_model=None``, the command line's ``--compliance-model``); docs/fe-validation.md section 4."""


def check_compliance_model(name: str | None) -> str:
    """``name`` (None: :data:`DEFAULT_COMPLIANCE_MODEL`), checked to be one of :data:`COMPLIANCE_MODELS`."""
    name = DEFAULT_COMPLIANCE_MODEL if name is None else name
    if name not in COMPLIANCE_MODELS:
        raise DesignError(f"compliance_model: {name!r} is not allowed; must be one of {COMPLIANCE_MODELS}")
    return name

"""The tooth-pair compliance model of a study's runs (``threering montecarlo`` / ``sweep --compliance-model``).

The compliance model (:data:`reducer.compliance_models.COMPLIANCE_MODELS`) is read only by the runs that evaluate
the tooth pairs (:func:`evaluates_tooth_pairs`: the lumped solver with the LTCA mesh, ``stiffness_model`` "ltca"
or "ltca_linear", and MuJoCo's involute contact); a run with a Table-2 mesh (a spring of the design's ``k_m``) or
a convex-piece contact has none and ignores it, as ``threering compare``'s Table-2 columns do. So
:func:`run_options` gives the model to those runs only, and only when it was chosen: the options are part of the
run cache's key (:func:`studies.cache.cache_key`) and of a Monte Carlo study's key, so a study that does not choose
one keeps the keys it had, and a Table-2 run's cached result serves it with or without the option.

:func:`check_study` refuses, before any run, a study under ``"fe"`` (chosen, or the default
:data:`~reducer.compliance_models.DEFAULT_COMPLIANCE_MODEL` resolved now, not assumed) that evaluates the tooth
pairs and varies a field the FE pair law depends on (:data:`reducer.digest.FE_LAW_FIELDS`): the law's tables are
computed per tooth geometry (minutes of FE each, :mod:`reducer.fe_law_tables`) and only the shipped designs' are
committed, so the first such sample would otherwise stop the study after the nominal run, with the runs before it
spent. The nominal design's own table is checked there too. docs/montecarlo.md, docs/sweeps.md.
"""

from __future__ import annotations

from reducer.errors import DesignError

TOOTH_PAIR_STIFFNESS_MODELS = ("ltca", "ltca_linear")
"""The lumped mesh stiffness models that evaluate the tooth pairs (and so the compliance model): ``ltca`` at the
state, ``ltca_linear`` through its tables made by the LTCA (:func:`lumped.model.build_params`)."""
TOOTH_PAIR_CONTACTS = ("involute",)
"""The MuJoCo contacts that evaluate the tooth pairs (:mod:`mbsim.contacts.involute`); the convex-piece contacts
(mesh, planar) are calibrated to the design's k_m and have no tooth-pair compliance."""


def evaluates_tooth_pairs(solver: str, options: dict, design) -> bool:
    """Whether the run of ``solver`` with ``options`` (its ``run`` keywords) on ``design`` evaluates the tooth
    pairs: the lumped solver with a :data:`TOOTH_PAIR_STIFFNESS_MODELS` mesh (``stiffness_model``, else the
    design's ``mesh.stiffness_model``), MuJoCo with a :data:`TOOTH_PAIR_CONTACTS` contact."""
    if solver == "lumped":
        return (options.get("stiffness_model") or design.mesh.stiffness_model) in TOOTH_PAIR_STIFFNESS_MODELS
    return solver == "mbsim" and options.get("contact_model") in TOOTH_PAIR_CONTACTS


def run_options(solver: str, options: dict, design, compliance_model: str | None) -> dict:
    """``options`` with ``compliance_model`` added when it was chosen (not None) and the run evaluates the tooth
    pairs; otherwise ``options`` unchanged (the run's key stays the one of a run without the option)."""
    if compliance_model is None or not evaluates_tooth_pairs(solver, options, design):
        return dict(options)
    return {**options, "compliance_model": compliance_model}


def effective_model(runs, design, compliance_model: str | None) -> str | None:
    """The compliance model the study's ``runs`` ((solver, options) pairs) evaluate: ``compliance_model`` or, when
    None, the default resolved now (:func:`reducer.compliance_models.check_compliance_model`); None when no run
    evaluates the tooth pairs (the model does not matter)."""
    from reducer.compliance_models import check_compliance_model

    model = check_compliance_model(compliance_model)  # a bad name is refused even when no run reads it
    if not any(evaluates_tooth_pairs(solver, dict(options), design) for solver, options in runs):
        return None
    return model


def fe_law_field(path: tuple[str, ...], design) -> str | None:
    """The attribute name of the design-file field ``path`` (TOML keys, ``("output_gear", "tip_shortening")``) when
    the FE pair law depends on it (:data:`reducer.digest.FE_LAW_FIELDS`), else None."""
    import dataclasses

    from reducer.digest import FE_LAW_FIELDS

    if len(path) != 2 or path[0] not in FE_LAW_FIELDS:
        return None
    section = getattr(design, path[0], None)
    if section is None or not dataclasses.is_dataclass(section):
        return None
    attr = next((f.name for f in dataclasses.fields(section) if f.metadata.get("key") == path[1]), path[1])
    return attr if attr in FE_LAW_FIELDS[path[0]] else None


def check_study(design, runs, compliance_model: str | None, *, varied=(), option: str = "--vary") -> str | None:
    """Refuse before any run a study whose runs evaluate the tooth pairs under ``"fe"`` (:func:`effective_model`)
    and that varies a field of the FE pair law (``varied``: (name as typed, TOML path) pairs), or whose nominal
    ``design`` has no committed FE pair-law table: :class:`DesignError` in one line naming the field and offering
    ``--compliance-model potential_energy``. Returns the effective model (None: no run evaluates the pairs)."""
    model = effective_model(runs, design, compliance_model)
    if model != "fe":
        return model
    how = "--compliance-model fe" if compliance_model is not None else "compliance model 'fe' (the default)"
    for name, path in varied:
        if fe_law_field(tuple(path), design) is not None:
            raise DesignError(
                f"{option} {name}: not allowed with {how}: the FE pair law's tables are computed per tooth geometry "
                "(the gears' teeth, face widths, body radii, E and nu) and none is committed for a varied one; "
                "vary it with --compliance-model potential_energy")
    from reducer.fe_law_tables import has_packaged, pair_law_of

    if not has_packaged(design):  # the nominal design's own table: refused now (pair_law_of's line), not at a run
        pair_law_of(design, "fe")
    return model

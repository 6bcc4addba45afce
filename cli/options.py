"""The options shared by the commands, each written once: ``--design``, the case and its overrides (``--case``,
``--rpm``, ``--torque``, ``--duration``), ``--out``, ``--json``, ``--settle``, ``--no-cache``, the tooth contact
(choices and help from :mod:`mbsim.contacts.registry`) and the lumped support crank; the checks of their values as
typed, and the case they resolve to. Degrees and r/min live here (the user's edge); SI inside.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
from pathlib import Path

from comparison.solvers import SUPPORT_CRANKS
from mbsim.contacts import registry as contacts
from reducer.design import DEFAULT_DESIGN, load_design
from reducer.errors import DesignError
from reducer.units import rad_per_s_to_rpm, rpm_to_rad_per_s

OWNED_OUT_HELP = ("; other files in it are left alone, and a file of an output's name that threering did not write "
                  "there is refused, not overwritten (docs/reliability.md)")


def add_design_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--design", type=Path, default=DEFAULT_DESIGN, metavar="PATH",
        help=f"design file (TOML); default: {DEFAULT_DESIGN.name} shipped under models/designs/",
    )


def add_case_option(parser: argparse.ArgumentParser, *, default_case: str | None, help: str | None = None) -> None:
    """--case NAME (an operating case of the design)."""
    parser.add_argument("--case", default=default_case,
                        help=help or f"operating case of the design (default {default_case})")


def add_operating_point_options(parser: argparse.ArgumentParser) -> None:
    """--rpm N and --torque T: the input speed and the load of the case, overridden."""
    parser.add_argument("--rpm", type=float, default=None, metavar="N",
                        help="input crank speed in r/min (overrides the case)")
    parser.add_argument("--torque", type=float, default=None, metavar="T",
                        help="load torque in N m (overrides the case)")


def add_duration_option(parser, *, help: str = "simulated time in s (overrides the case)") -> None:
    """--duration D (``parser`` may be a mutually exclusive group)."""
    parser.add_argument("--duration", type=float, default=None, metavar="D", help=help)


def add_case_options(parser: argparse.ArgumentParser, *, default_case: str,
                     duration_help: str = "simulated time in s (overrides the case)") -> None:
    """--case NAME, --rpm N, --torque T, --duration D (overrides of the design's case)."""
    add_case_option(parser, default_case=default_case)
    add_operating_point_options(parser)
    add_duration_option(parser, help=duration_help)


def add_out_option(parser: argparse.ArgumentParser, *, holds: str, default: Path | None = None,
                   required: bool = False) -> None:
    """--out DIR: the command's owned output folder (docs/reliability.md), ``holds`` saying what it writes there."""
    parser.add_argument("--out", type=Path, default=default, required=required, metavar="DIR",
                        help=holds + OWNED_OUT_HELP)


def add_json_option(parser: argparse.ArgumentParser, *, what: str = "the summary") -> None:
    """--json: print ``what`` as JSON on stdout instead of the text."""
    parser.add_argument("--json", action="store_true", help=f"print {what} as JSON")


def add_settle_option(parser: argparse.ArgumentParser) -> None:
    """--settle S: settling time after the ramp before the steady window of the statistics."""
    parser.add_argument("--settle", type=float, default=None, metavar="S",
                        help="settling time after the ramp before the steady window, s (default 0.02)")


def add_no_cache_option(parser: argparse.ArgumentParser, *, help: str) -> None:
    """--no-cache: recompute every run, keep no OUT/cache."""
    parser.add_argument("--no-cache", action="store_true", help=help)


def contact_help(choices, default: str | None) -> str:
    """What each of ``choices`` is, from its registry entry, the default marked."""
    return "; ".join(f"{n}{' (default)' if n == default else ''}: {contacts.entry(n).description}" for n in choices)


def add_contact_option(parser: argparse.ArgumentParser, flag: str = "--contact", *, choices=None,
                       default: str | None = contacts.DEFAULT, marked: str | None = None,
                       what: str = "tooth contact") -> None:
    """``flag`` (--contact, --mbsim-contact): a tooth contact model of the registry (``choices``: all by default);
    ``marked``: the one the help calls the default (default: ``default``)."""
    choices = tuple(choices or contacts.names())
    parser.add_argument(flag, choices=choices, default=default,
                        help=f"{what}; one of the registry's (docs/mbsim-model.md, 'Contact models'): "
                        + contact_help(choices, marked or default))


def add_compliance_option(parser: argparse.ArgumentParser, *, what: str, note: str = "") -> None:
    """--compliance-model: the tooth-pair compliance (reducer.compliance.COMPLIANCE_MODELS) of ``what``; ``note``:
    what else the command says about it (appended to the help)."""
    from reducer.compliance_models import COMPLIANCE_MODELS, DEFAULT_COMPLIANCE_MODEL

    parser.add_argument("--compliance-model", choices=COMPLIANCE_MODELS, default=None,
                        help=f"tooth-pair compliance of {what}: potential_energy (independent teeth) or fe (the "
                        "design's committed FE pair law, docs/fe-validation.md section 4; a design without one is "
                        f"refused); default {DEFAULT_COMPLIANCE_MODEL}" + (f"; {note}" if note else ""))


STUDY_COMPLIANCE_NOTE = ("a run with a Table-2 mesh (a spring of the design's k_m) or a convex-piece MuJoCo contact "
                         "has no tooth pairs and ignores it")
"""What ``--compliance-model`` of a study does to the runs without tooth pairs (as compare's Table-2 columns)."""


def add_timestep_option(parser: argparse.ArgumentParser) -> None:
    """--timestep S of the MuJoCo prototype (vp, view)."""
    parser.add_argument("--timestep", type=float, default=None, metavar="S",
                        help="MuJoCo timestep (default: the contact model's own, 2e-5 s for involute, 1e-5 s for mesh "
                        "and planar)")


def add_slices_option(parser: argparse.ArgumentParser) -> None:
    """--slices N: the convex tooth pieces' radial slices (vp, view)."""
    parser.add_argument("--slices", type=int, default=None, metavar="N",
                        help="radial slices per plate tooth of the convex pieces (default: the fewest meeting the 3 um "
                        "hull tolerance, 3 for the shipped design); other values calibrate the contact first (a few "
                        "static runs)")


def add_support_crank_option(parser: argparse.ArgumentParser, *, help: str) -> None:
    """--lumped-support-crank free|prescribed: the lumped variant (the first, free, by default)."""
    parser.add_argument("--lumped-support-crank", choices=SUPPORT_CRANKS, default=SUPPORT_CRANKS[0], help=help)


def check_number(option: str, value: float | None, unit: str = "", *, minimum: float | None = None,
                 above: float | None = None, maximum: float | None = None) -> float | None:
    """``value`` of command-line ``option`` when finite and in range, else DesignError naming the option as
    typed, in the user's units (None passes: the option was not given)."""
    if value is None:
        return None
    unit_text = f" {unit}" if unit else ""
    rules = [f"> {above:g}{unit_text}" if above is not None else None,
             f">= {minimum:g}{unit_text}" if minimum is not None else None,
             f"<= {maximum:g}{unit_text}" if maximum is not None else None]
    allowed = "a finite number " + " and ".join(r for r in rules if r) if any(rules) else "a finite number"
    ok = math.isfinite(value) and (above is None or value > above) and (minimum is None or value >= minimum) and (
        maximum is None or value <= maximum)
    if not ok:
        raise DesignError(f"{option} {value:g}: not allowed; must be {allowed}")
    return value


def check_settle(args: argparse.Namespace) -> float:
    """--settle as typed (default :data:`comparison.metrics.DEFAULT_SETTLE_S`), refused unless finite and >= 0."""
    from comparison.metrics import DEFAULT_SETTLE_S

    settle = DEFAULT_SETTLE_S if args.settle is None else args.settle
    if not (math.isfinite(settle) and settle >= 0):
        raise DesignError(f"--settle: {settle:g} s is not allowed; a finite number >= 0")
    return settle


def check_study_duration(args: argparse.Namespace) -> None:
    """--duration of a study (sweep, montecarlo) as typed: a finite number > 0 when given."""
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise DesignError(f"--duration: {args.duration:g} s is not allowed; a finite number > 0")


def check_case_options(args: argparse.Namespace) -> None:
    """--rpm, --torque, --duration checked as typed (before any design value is derived from them)."""
    check_number("--rpm", getattr(args, "rpm", None), "r/min", above=0)
    check_number("--torque", getattr(args, "torque", None), "N m", minimum=0)
    check_number("--duration", getattr(args, "duration", None), "s", above=0)


def require_steady_window(args: argparse.Namespace, design, case, case_name: str, *, start_s: float,
                          what: str) -> None:
    """Refuse, before the run, a duration whose steady window (from ``start_s`` to the end) holds less than
    one mesh cycle: its statistics would be those of the start-up, not of a steady state."""
    from reducer.kinematics import mesh_frequency_hz

    period = 1.0 / mesh_frequency_hz(design, case.input_speed_rad_per_s)
    if case.duration_s - start_s >= period:
        return
    given = getattr(args, "duration", None)
    source = f"--duration {given:g} s" if given is not None else f"case {case_name}'s duration of {case.duration_s:g} s"
    raise DesignError(
        f"{source} is too short for {what}: its steady window {start_s:.4g}-{case.duration_s:.4g} s (after the "
        f"ramp of {case.ramp_time_s:.4g} s) must hold one mesh cycle of {period:.3g} s at "
        f"{rad_per_s_to_rpm(case.input_speed_rad_per_s):g} r/min; lengthen --duration")


def require_sampling(args: argparse.Namespace, design, case, *, rate_hz: float, what: str) -> None:
    """Refuse a speed whose mesh frequency the output sampling ``rate_hz`` cannot resolve (4 samples per mesh
    cycle at least): the statistics of such a run would be aliased, not measured."""
    from reducer.kinematics import mesh_frequency_hz

    f_mesh = mesh_frequency_hz(design, case.input_speed_rad_per_s)
    if 4 * f_mesh <= rate_hz:
        return
    rpm = rad_per_s_to_rpm(case.input_speed_rad_per_s)
    limit = rpm * rate_hz / (4 * f_mesh)
    source = f"--rpm {args.rpm:g}" if getattr(args, "rpm", None) is not None else f"the case's {rpm:g} r/min"
    raise DesignError(f"{source}: too fast for {what}, sampled at {rate_hz:g} Hz (mesh frequency {f_mesh:.4g} Hz "
                      f"needs >= 4 samples per cycle); at most {limit:.4g} r/min")


def resolve_case(args: argparse.Namespace, *, steady_start=None, what: str = "the run", checks=None):
    """(design, case_name, case) with the command-line overrides applied and validated.

    ``steady_start(case) -> s``: where the command's steady window starts; when given, a duration too short
    for one mesh cycle in it is refused here (:func:`require_steady_window`). ``checks(design, case)``: the
    command's further checks (sampling, memory). Both run before anything is logged.
    """
    check_case_options(args)
    design = load_design(args.design)
    case = design.case(args.case)
    changes = {}
    ramp_note = None
    if getattr(args, "rpm", None) is not None:
        changes["input_speed_rad_per_s"] = rpm_to_rad_per_s(args.rpm)
    if getattr(args, "torque", None) is not None:
        changes["load_torque_N_m"] = args.torque
    if getattr(args, "duration", None) is not None:
        changes["duration_s"] = args.duration
        if case.ramp_time_s >= args.duration:
            changes["ramp_time_s"] = args.duration / 4
            ramp_note = (args.duration, case.ramp_time_s, args.duration / 4)
    if changes:
        case = case.with_changes(**changes)
    if steady_start is not None:
        require_steady_window(args, design, case, args.case, start_s=steady_start(case), what=what)
    if checks is not None:
        checks(design, case)
    if ramp_note is not None:
        logging.getLogger(__name__).warning(
            "--duration %g s is not longer than the case's ramp of %g s; ramping over %g s instead", *ramp_note)
    return design, args.case, case


def print_json(obj: object) -> None:
    json.dump(obj, sys.stdout, indent=2, sort_keys=False, default=float)
    sys.stdout.write("\n")

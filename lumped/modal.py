"""Modal analysis of the linearised model (paper Eq. 15-16): K phi = omega^2 M phi, and its damped roots.

M and K come from :func:`lumped.model.mass_matrix` and :func:`lumped.model.stiffness_matrix` (mean mesh
stiffness, clearances closed, at crank angle ``theta_c``; the frequencies do not depend on theta_c because
every plate's bearing stiffness is isotropic in translation and the output bearing is isotropic: turning all
lines of action together is a rotation of the whole system).

Classification (from the mass-weighted participation of the output gear W, summed over each cluster of
equal frequencies so that degenerate pairs are classified as a whole). "Does not" means below
:data:`DOMINANCE_RATIO` of the other share, "at rest" below :data:`PARTICIPATION_TOL` of the kinetic energy
(for the 12-DOF model of a cyclically symmetric design these shares are exactly zero, to round-off):

``"output torsion"``
    W rotates and does not translate (the rotational modes of a cyclically symmetric gear set).
``"translational"``
    W translates and does not rotate; they come in degenerate pairs for a cyclically symmetric design.
``"plate"``
    W is at rest; only the plates move (for the shipped design each plate translating normal to its line of
    action, on its two bearings only: one frequency sqrt(2 k_b / m_p) with multiplicity N). With the free
    support crank (``support_crank="free"``, 13 modes) the support crank may move with them.
``"support crank"``
    (free support crank only) more than half of the kinetic energy is in the support crank's rotation.
``"mixed"``
    anything else (designs without the symmetry; with the free support crank, modes that its weak coupling
    gives a small share of both W's translation and rotation).

Damping (:func:`damped_roots`): the roots lambda of the state-space eigenproblem of M q'' + C q' + K q = 0
with the design's damping matrix C (:func:`lumped.model.damping_matrix`: bearing and mesh dampers). Each
undamped mode (cluster) is given the roots whose displacement part projects most onto it (mass-weighted); a
complex pair -zeta omega_n +- i omega_n sqrt(1 - zeta^2) gives zeta = -Re(lambda) / |lambda|, two real roots
lambda_1, lambda_2 an *overdamped* mode with omega_n^2 = lambda_1 lambda_2 and zeta = -(lambda_1 + lambda_2) /
(2 omega_n) > 1: such a mode does not ring, and its undamped frequency is no resonance. With Table 2's bearing
damping (2.1e5 and 2.3e5 N s/m) 11 of the 12 modes of the shipped design are overdamped; the variant
``light_bearing_damping`` shows the resonant system (docs/lumped-model.md, "Damping").

Variants (``variant=``; the default is the design as written): interpretations of Table 2 explored to see
whether one reproduces Table 1. None is used by default; see docs/lumped-model.md for the numbers.

``support_crank``: "prescribed" (the paper's 12 DOF, default) or "free" (13 DOF with the support crank's
rotation ``phi_s``, inertia ``crankshaft.inertia``), see :mod:`lumped.model`. The free crank couples the plates
(through their support bearings) and splits the degenerate pairs of the 12-DOF model slightly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from lumped import model
from lumped.variants import VARIANTS  # noqa: F401 - re-exported: the variants' data (light, for the parser)
from reducer.errors import DesignError

# Table 1 of the paper (Hz): characteristic equation, finite element, experiment (first five orders).
PAPER_TABLE1_HZ = {
    "characteristic_equation": (529.83, 976.51, 1487.14, 1727.93, 1862.31),
    "finite_element": (501.77, 935.32, 1447.3, 1650.2, 1860.9),
    "experiment": (582.0, 977.0, 1487.0, 1747.0, 1839.0),
}


CLUSTER_RTOL = 1e-6
PARTICIPATION_TOL = 1e-3
DOMINANCE_RATIO = 1e-2


@dataclass(frozen=True)
class ModalResult:
    """Frequencies (n_dof,) ascending in Hz, mass-normalised shapes (n_dof, n_dof) in columns, classes; per
    undamped mode the damping ratio and overdamped flag from the damped roots (:func:`damped_roots`), and the
    damped frequency Im(lambda) / 2 pi (0 for an overdamped mode)."""

    frequencies_hz: np.ndarray
    shapes: np.ndarray
    classes: tuple[str, ...]
    multiplicity: tuple[int, ...]
    dof_names: tuple[str, ...]
    variant: str
    damping_ratios: np.ndarray
    overdamped: tuple[bool, ...]
    damped_frequencies_hz: np.ndarray

    def distinct(self) -> list[dict[str, object]]:
        """One entry per cluster of equal frequencies: frequency_hz, class, multiplicity."""
        out, k = [], 0
        while k < len(self.frequencies_hz):
            m = self.multiplicity[k]
            out.append({"frequency_hz": float(np.mean(self.frequencies_hz[k : k + m])), "class": self.classes[k],
                        "multiplicity": m, "damping_ratio": float(np.mean(self.damping_ratios[k : k + m])),
                        "overdamped": bool(any(self.overdamped[k : k + m]))})
            k += m
        return out

    def as_dict(self) -> dict[str, object]:
        return {
            "variant": self.variant,
            "frequencies_hz": [float(f) for f in self.frequencies_hz],
            "modes": [{"class": c, "multiplicity": m} for c, m in zip(self.classes, self.multiplicity, strict=True)],
            "distinct": self.distinct(),
            "damping_ratios": [float(z) for z in self.damping_ratios],
            "overdamped": [bool(o) for o in self.overdamped],
            "damped_frequencies_hz": [float(f) for f in self.damped_frequencies_hz],
            "dof_names": list(self.dof_names),
            "shapes": self.shapes.tolist(),
        }


def variant_params(p: model.ModelParams, variant: str) -> model.ModelParams:
    if variant not in VARIANTS:
        raise DesignError(f"modal variant {variant!r} is not allowed; one of {tuple(VARIANTS)}")
    factors = VARIANTS[variant][1]
    return p._replace(**{k: getattr(p, k) * f for k, f in factors.items()})


def _clusters(freqs: np.ndarray) -> list[list[int]]:
    groups: list[list[int]] = []
    for k, f in enumerate(freqs):
        if groups and abs(f - freqs[groups[-1][0]]) <= CLUSTER_RTOL * max(abs(f), 1.0):
            groups[-1].append(k)
        else:
            groups.append([k])
    return groups


def classify(M: np.ndarray, shapes: np.ndarray, group: list[int], *, support_index: int | None = None) -> str:
    """Class of a cluster of modes from the output gear's kinetic-energy share (W is DOFs 0, 1, 2) and, when
    ``support_index`` is given (the free support crank's DOF), the support crank's."""
    phi = shapes[:, group]
    energy = (np.diag(M)[:, None] * phi**2).sum(axis=1) / len(group)  # mass-normalised: sums to 1
    if support_index is not None and energy[support_index] > 0.5:
        return "support crank"
    trans = energy[0] + energy[1]
    rot = energy[2]
    if trans + rot < PARTICIPATION_TOL:
        return "plate"
    if trans < DOMINANCE_RATIO * rot:
        return "output torsion"
    if rot < DOMINANCE_RATIO * trans:
        return "translational"
    return "mixed"


@dataclass(frozen=True)
class DampedModes:
    """Per undamped mode (in the order of the undamped frequencies): damping ratio zeta, overdamped flag,
    natural frequency omega_n from the roots (rad/s), damped frequency Im(lambda) (rad/s, 0 when overdamped)
    and the two roots assigned to the mode."""

    damping_ratios: np.ndarray
    overdamped: np.ndarray
    natural_rad_s: np.ndarray
    damped_rad_s: np.ndarray
    roots: np.ndarray  # (n_dof, 2) complex


def state_roots(M: np.ndarray, K: np.ndarray, C: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues (2n,) and displacement parts of the eigenvectors (n, 2n) of M q'' + C q' + K q = 0, from
    the generalized first-order form [[C, M], [M, 0]] y' = [[-K, 0], [0, M]] y with y = (q, q')."""
    n = M.shape[0]
    Z = np.zeros((n, n))
    A = np.block([[-K, Z], [Z, M]])
    B = np.block([[C, M], [M, Z]])
    lam, vec = scipy.linalg.eig(A, B)
    return lam, vec[:n, :]


def _pair_zeta(r: np.ndarray) -> tuple[float, float, float]:
    """(zeta, omega_n, omega_d) of the two roots of one mode."""
    a, b = r
    if abs(a.imag) > 0 or abs(b.imag) > 0:
        wn = float(abs(a))
        return float(-a.real / wn), wn, float(abs(a.imag))
    wn = math.sqrt(float(a.real * b.real))
    return float(-(a.real + b.real) / (2.0 * wn)), wn, 0.0


def damped_roots(M: np.ndarray, K: np.ndarray, C: np.ndarray, shapes: np.ndarray,
                 groups: list[list[int]] | None = None) -> DampedModes:
    """Damping of each undamped mode from the state-space roots (module docstring): ``shapes`` are the
    mass-normalised undamped modes (columns), ``groups`` their clusters of equal frequency (default: each mode
    alone). Roots are assigned to clusters (capacity 2 per mode) by the largest mass-weighted projection of
    their displacement part (an optimal assignment, :func:`scipy.optimize.linear_sum_assignment`); within a
    cluster, complex pairs go first, the real roots are paired slowest with fastest."""
    from scipy.optimize import linear_sum_assignment

    n = M.shape[0]
    groups = groups if groups is not None else [[k] for k in range(n)]
    lam, u = state_roots(M, K, C)
    if not np.all(np.isfinite(lam)):
        raise DesignError("damped modal analysis: the state-space eigenproblem has infinite roots")
    scale = max(float(np.max(np.abs(lam))), 1.0)
    lam = np.where(np.abs(lam.imag) <= 1e-9 * scale, lam.real + 0j, lam)
    eta = shapes.T @ M @ u
    share = np.abs(eta) ** 2
    share /= share.sum(axis=0, keepdims=True)
    cluster_share = np.array([[share[grp, j].sum() for grp in groups] for j in range(2 * n)])  # (2n, n_groups)
    assigned: list[list[complex]] = [[] for _ in groups]
    # complex pairs first (one mode each, by their upper root), then the real roots (two per remaining mode)
    upper = [j for j in range(2 * n) if lam[j].imag > 0]
    modes = [g for g, grp in enumerate(groups) for _ in grp]
    rows, cols = linear_sum_assignment(-cluster_share[np.ix_(upper, modes)]) if upper else ([], [])
    free = list(modes)
    for r, c in zip(rows, cols, strict=True):
        assigned[modes[c]] += [complex(lam[upper[r]]), complex(lam[upper[r]]).conjugate()]
    for c in sorted(cols, reverse=True):
        free.pop(c)
    real = [j for j in range(2 * n) if lam[j].imag == 0]
    slots = [g for g in free for _ in range(2)]
    rows, cols = linear_sum_assignment(-cluster_share[np.ix_(real, slots)]) if real else ([], [])
    for r, c in zip(rows, cols, strict=True):
        assigned[slots[c]].append(complex(lam[real[r]]))
    zeta = np.zeros(n)
    over = np.zeros(n, dtype=bool)
    wn = np.zeros(n)
    wd = np.zeros(n)
    roots = np.zeros((n, 2), dtype=complex)
    for grp, rs in zip(groups, assigned, strict=True):
        upper = sorted((r for r in rs if r.imag > 0), key=lambda r: abs(r))
        real = sorted((r for r in rs if r.imag == 0), key=lambda r: -r.real)  # slowest first
        pairs = [np.array([r, r.conjugate()]) for r in upper]
        while len(real) >= 2:
            pairs.append(np.array([real.pop(0), real.pop(-1)]))
        if len(pairs) != len(grp):
            raise DesignError(f"damped modal analysis: the roots of the modes {grp} do not pair")
        pairs.sort(key=lambda pr: _pair_zeta(pr)[1])
        for k, pr in zip(grp, pairs, strict=True):
            zeta[k], wn[k], wd[k] = _pair_zeta(pr)
            over[k] = bool(np.all(pr.imag == 0))
            roots[k] = pr
    return DampedModes(zeta, over, wn, wd, roots)


def modal_analysis(design=None, *, params: model.ModelParams | None = None, variant: str = "design",
                   theta_c: float = 0.0, support_crank: str = "prescribed") -> ModalResult:
    """Natural frequencies and modes of ``design`` (or of ready ``params``) in the chosen Table-2 ``variant``.

    ``support_crank`` ("prescribed" | "free") builds the params from ``design``; ready ``params`` carry their own.
    Returns n_dof = 3 + 3 N frequencies (+1 with the free support crank).
    """
    if params is None:
        if design is None:
            raise DesignError("modal_analysis needs a design or params")
        case = next(iter(design.cases.values()))
        params = model.build_params(design, case, support_crank=support_crank)
    p = variant_params(params, variant)
    M = model.mass_matrix(p)
    K = model.stiffness_matrix(p, theta_c=theta_c)
    w2, shapes = scipy.linalg.eigh(K, M)
    if np.any(w2 <= 0):
        raise DesignError(f"stiffness matrix is not positive definite (smallest omega^2 = {w2.min():.3g})")
    freqs = np.sqrt(w2) / (2.0 * math.pi)
    classes: list[str] = [""] * len(freqs)
    mult = [0] * len(freqs)
    for group in _clusters(freqs):
        cls = classify(M, shapes, group, support_index=M.shape[0] - 1 if p.support_free else None)
        for k in group:
            classes[k] = cls
            mult[k] = len(group)
    # a sign convention for readability: the largest component of each shape is positive
    for k in range(shapes.shape[1]):
        j = int(np.argmax(np.abs(shapes[:, k])))
        if shapes[j, k] < 0:
            shapes[:, k] *= -1
    names = model.dof_names(p.n_plates, support_crank=model.support_crank_name(p))
    damped = damped_roots(M, K, model.damping_matrix(p, theta_c=theta_c), shapes, _clusters(freqs))
    return ModalResult(freqs, shapes, tuple(classes), tuple(mult), names, variant, damped.damping_ratios,
                       tuple(bool(o) for o in damped.overdamped), damped.damped_rad_s / (2.0 * math.pi))

"""The named modal variants of ``threering modal --variant`` (:func:`lumped.modal.variant_params` applies them):
plain data, so that the command line can offer the choices without importing the modal analysis (scipy.linalg)."""

from __future__ import annotations

VARIANTS: dict[str, tuple[str, dict[str, float]]] = {
    "design": ("the design as written (default)", {}),
    "stiffness_1e7": (
        "every stiffness row of Table 2 (kb of W and of the plates, km) read in 1e7 N/m instead of 1e8 N/m",
        {"k_out": 0.1, "k_pb": 0.1, "k_mesh": 0.1},
    ),
    "stiffness_1e7_one_output_bearing": (
        "as stiffness_1e7, and Table 2's kb of W taken as the whole output shaft (one bearing, not count)",
        {"k_out": 0.05, "k_pb": 0.1, "k_mesh": 0.1},
    ),
    "light_bearing_damping": (
        "[assumed] bearing damping 1/100 of Table 2 (2.1e3 and 2.3e3 N s/m, a few percent of critical on the "
        "bearing modes): the resonant system; stiffness and mesh damping as written",
        {"c_out": 0.01, "c_pb": 0.01},
    ),
}

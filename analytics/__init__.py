"""BladeCut analytics: Prony viscoelastic materials and their fitting, the Stage I half-space
stresses and displacements under a blade-edge load (correspondence principle), principal and
Tresca stress fields, damage-initiation prediction and plots.

Conventions: SI units (m, s, Pa, N); x along the blade length (slicing direction), y across the
blade, z pointing into the material; tension-positive stress; Voigt order [xx, yy, zz, yz, xz, xy].
"""

from analytics import damage, halfspace, hereditary, stress
from analytics.fitting import PronyFit, fit_prony, read_relaxation_csv
from analytics.materials import (
    CHICKEN_LIGAMENT_N1,
    CHICKEN_LIGAMENT_N2,
    CHICKEN_LIGAMENT_N3,
    DEFAULT_TISSUE,
    PRESETS,
    PronyMaterial,
    preset,
)

__all__ = [
    "CHICKEN_LIGAMENT_N1",
    "CHICKEN_LIGAMENT_N2",
    "CHICKEN_LIGAMENT_N3",
    "DEFAULT_TISSUE",
    "PRESETS",
    "PronyFit",
    "PronyMaterial",
    "damage",
    "fit_prony",
    "halfspace",
    "hereditary",
    "preset",
    "read_relaxation_csv",
    "stress",
]

"""Sign conventions: the project's slope convention and the paper's Table 2.

The project uses ONE convention (docs/model.md): the slope theta below the
horizontal direction of travel (nose down positive), alpha = theta - gamma
(nose below the velocity positive) and omega = d theta/dt (nose-down pitching
positive), as in the paper's experiment section.

The paper's Table 2 (optimal initial pitch rate for a given angle of attack)
reproduces only in the aerodynamic convention, where the angle of attack is
positive with the nose ABOVE the velocity and the rate positive nose UP: both
signs are flipped relative to the slope convention. These functions make the
mapping explicit wherever Table 2 is compared.
"""

from __future__ import annotations

import numpy as np

# The paper's Table 2, in its own (aerodynamic) convention.
TABLE2_ALPHA_AERO_DEG = (-10.0, -5.0, 0.0, 5.0, 10.0)
TABLE2_OMEGA_AERO_RADS = (2.3144, 1.0845, -0.2468, -1.6628, -3.1377)
TABLE2_SPEED_MS = 20.0
TABLE2_SLOPE_DEG = 60.0


def aero_to_slope(alpha_aero, omega_aero):
    """(alpha, rate) in the aerodynamic convention -> slope convention.

    alpha_slope = -alpha_aero, omega_slope = -omega_aero (any units, arrays ok).
    """
    return -np.asarray(alpha_aero, float), -np.asarray(omega_aero, float)


def slope_to_aero(alpha_slope, omega_slope):
    """Inverse of :func:`aero_to_slope` (the mapping is an involution)."""
    return -np.asarray(alpha_slope, float), -np.asarray(omega_slope, float)


def table2_in_slope_convention():
    """The paper's Table 2 mapped to the slope convention.

    Returns (alpha_deg, omega_rads) arrays: the entry angle of attack and the
    optimal initial pitch rate, both in the project's convention, for
    V = 20 m/s and theta = 60 deg.
    """
    return aero_to_slope(TABLE2_ALPHA_AERO_DEG, TABLE2_OMEGA_AERO_RADS)

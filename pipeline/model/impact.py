"""Entry models of the first milliseconds: the water pile-up at the nose, and
the base term of a truncated stern after full immersion.

Pure numerics, SI units.

Pile-up (Wagner 1932)
---------------------
Water struck by a blunt body rises around it, so the body is wetted beyond
the geometric intersection with the undisturbed surface. Wagner's condition
for the wetted half-width c(t) of a body whose contour above its lowest point
is z = f(r), at penetration depth h:

    2-D (Wagner 1932):               int_0^{pi/2} f(c sin phi) dphi        = (pi/2) h
    axisymmetric (Shiffman & Spencer 1951; Scolan & Korobkin 2001):
                                     int_0^{pi/2} f(c sin phi) sin phi dphi = h

For a wedge or a cone of deadrise beta, f = r tan beta, the geometric
intersection is c_g = h / tan beta and the conditions give c = k c_g with the
pile-up factor

    k = pi/2 = 1.571 (2-D wedge),   k = 4/pi = 1.273 (cone).

von Karman's momentum model (1929) is k = 1 (no pile-up). The model's
``entry_model = "wagner"`` wets the nose k times faster than the geometric
crossing at the tip, the gain falling to 1 at the shoulder
(:func:`pileup_wetted_length`); behind it the wetted length keeps the lead it
has gained.

Base term (slender-body theory, Munk 1924; Jones 1946)
------------------------------------------------------
After full immersion a body with a truncated stern of radius R_b sheds the
cross-flow momentum of its base section into the wake at the axial speed u:
with the sectional added mass m_b = rho pi R_b^2 and the normal velocity of
the base s_b = w - omega xi_b (xi_b = -x_cg, the base about the CG),

    Y_base = -u m_b s_b,   M_base = -xi_b Y_base   (nose-down positive),

the end term the added-mass rate of Eq. 14 carries at the waterline while
the body goes in (there the rate of the end is the immersion rate;
:func:`base_loads`). In steady flight it is the slender-body lift of a
truncated body, 2 alpha q S_b.
"""

from __future__ import annotations

import math

import numpy as np

# pile-up factors of the wetted length: wedge / cone against the geometric
# intersection (closed forms of the Wagner conditions above)
PILEUP_NONE = 1.0                    # von Karman (1929)
PILEUP_CONE = 4.0 / math.pi          # axisymmetric Wagner, cone (Shiffman & Spencer 1951)
PILEUP_WEDGE = math.pi / 2.0         # 2-D Wagner, wedge (Wagner 1932)
# the factors a model may take: from no pile-up to somewhat beyond the 2-D wedge
PILEUP_BOUNDS = (PILEUP_NONE, 2.0)

_PHI, _W = np.polynomial.legendre.leggauss(48)
_PHI = 0.25 * math.pi * (_PHI + 1.0)          # Gauss points on (0, pi/2)
_W = 0.25 * math.pi * _W


def wagner_condition(f, c: float, axisymmetric: bool) -> float:
    """Left side of Wagner's condition over the equivalent depth [m]:
    (2/pi) int f(c sin phi) dphi (2-D) or int f(c sin phi) sin phi dphi
    (axisymmetric), for a contour f [m -> m] and wetted half-width c [m]."""
    z = np.asarray(f(c * np.sin(_PHI)), float)
    if axisymmetric:
        return float(np.sum(_W * z * np.sin(_PHI)))
    return float(np.sum(_W * z)) * 2.0 / math.pi


def wagner_half_width(f, h_m: float, axisymmetric: bool, c_max_m: float = 1e3) -> float:
    """Wetted half-width c [m] at penetration depth h [m] from Wagner's
    condition (bisection; f must increase with r)."""
    if h_m <= 0:
        return 0.0
    lo, hi = 0.0, c_max_m
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if wagner_condition(f, mid, axisymmetric) < h_m:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def nose_length(shape) -> float:
    """Length of the nose [m]: from the last station at the maximum radius to the tip."""
    x = np.linspace(0.0, shape.length_m, 20001)
    r = shape.radius(x)
    at_max = np.nonzero(r >= shape.max_radius_m * (1.0 - 1e-9))[0]
    return float(shape.length_m - x[at_max[-1]])


def pileup_wetted_length(lg, dlg, k, l_nose, xp):
    """Wetted length from the nose with Wagner pile-up [m] and its rate [m/s].

    lg, dlg : geometric wetted length from the tip [m] and its rate [m/s]
    k : pile-up factor (PILEUP_*); l_nose : nose length [m]

    At the tip the nose wets k times faster than the geometric crossing
    (Wagner); the lead of the pile-up stops growing when the geometric
    waterline reaches the shoulder, where the contour turns parallel to the
    axis and the flow leaves the body (there is no deadrise left to pile
    water against). With x = lg / l_nose:

        l = lg + (k - 1) l_nose (x - x^2 / 2)   (x < 1),
        l = lg + (k - 1) l_nose / 2             (x >= 1),

    so dl/dlg = 1 + (k - 1)(1 - x) falls from k to 1 and the wetted length,
    its rate and the added-mass rate of Eq. 14 stay continuous.
    """
    x = xp.minimum(lg / l_nose, 1.0)
    lead = (k - 1.0) * l_nose * (x - 0.5 * x * x)
    gain = 1.0 + (k - 1.0) * (1.0 - x)
    return lg + lead, gain * dlg


def base_loads(r2_base, u, w, omega, x_cg, kpi):
    """Base term of a truncated stern after full immersion (slender-body theory).

    r2_base : R_b^2 [m^2]; u, w [m/s], omega [rad/s]; x_cg [m from the tail];
    kpi : rho pi [kg/m^3]. Returns (Y [N], M [N m], nose-down positive):
    Y = -u rho pi R_b^2 (w + omega x_cg), acting at the base xi_b = -x_cg, so
    M = -xi_b Y = x_cg Y.
    """
    s_b = w + omega * x_cg                     # w - omega xi_b, xi_b = -x_cg
    y = -u * kpi * r2_base * s_b
    return y, x_cg * y

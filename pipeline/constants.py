"""Physical constants used in more than one place of waterentry (SI units).

Every module that needs one of these imports it from here; none is written
twice.
"""

#: Standard gravity [m/s^2] (CGPM 1901): specific forces are reported in g = G0.
G0 = 9.80665

#: Default local gravity of the model [m/s^2] (the paper's g).
G_MS2 = 9.81

#: Default water density [kg/m^3] (fresh water, the paper's rho_0).
WATER_DENSITY_KGM3 = 1000.0

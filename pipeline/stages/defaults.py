"""The validation's default Monte Carlo size and seed, in a module of their own so that
a command can show them in its help without loading the stages (OpenCV, SciPy)."""

DEFAULT_MC = 200
DEFAULT_SEED = 20240607

"""waterentry: water-entry tests of slender vehicles.

Layers (imports go downward only):

- ``pipeline.model``: pure numerics of the water-entry model (SI units, no I/O, no cv2).
- ``pipeline.kinematics``, ``pipeline.sensors``, ``pipeline.compare``: measurement numerics.
- ``pipeline.vision``: everything that touches OpenCV.
- ``pipeline.synth``: synthetic runs with exact ground truth.
- ``pipeline.report``: figures, HTML and PDF.
- ``pipeline.commands`` and ``pipeline.stages``: file I/O and wiring; one module per CLI command.
"""

__version__ = "0.1.0"

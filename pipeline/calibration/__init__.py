"""Calibration of the model's named coefficients on runs (``waterentry fit``).

Pure numerics: :mod:`~pipeline.calibration.problem` (a run's weighted
residuals and their Jacobian, by batches of simulations) and
:mod:`~pipeline.calibration.estimate` (least squares, standard errors,
identifiability, bootstrap over runs, leave-one-run-out). The run side (the
stages that measure a track, the Dask tasks) is :mod:`pipeline.stages.fit`.
"""

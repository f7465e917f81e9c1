"""Parametric studies and entry control: sweeps, overturn, the Eq. 26 optimum.

Drivers of the ``sweep`` and ``optimize`` commands. Every study integrates all
of its cases in one call (:func:`simulate_cases`: the model's batch
integrator from :data:`BATCH_MIN_CASES` cases on, its faster single-case path
below); the optimisation
advances all entry cases (golden section and the Brent cross-check) in
lockstep, one such call per iteration (:func:`pipeline.model.control.lockstep`).

Modules: :mod:`~pipeline.studies.setup` (:class:`StudySetup`, Table 2),
:mod:`~pipeline.studies.cases` (:class:`CaseSet`, :func:`simulate_cases`,
overturn), :mod:`~pipeline.studies.sweep`, :mod:`~pipeline.studies.optimize`,
:mod:`~pipeline.studies.output` (case CSVs, provenance). The model objects
come from :mod:`pipeline.adapter`.

Conventions (the project's slope convention, docs/studies.md): slope angle
theta below the horizontal direction of travel (nose-down +), path angle
gamma of the CG velocity below the horizontal, angle of attack
alpha = theta - gamma (nose below the velocity +), pitch rate omega = dtheta/dt.
An entry case at speed V, slope theta0, angle of attack alpha0 therefore
enters along gamma0 = theta0 - alpha0.

The paper's Table 2 is in the aerodynamic convention (both signs flipped);
:data:`PAPER_TABLE2` holds it as printed and :func:`paper_table2_project`
maps it.
"""

from pipeline.studies.cases import (BATCH_MIN_CASES, CASE_COLUMNS, EXTRA_CASE_COLUMNS,
                                    OVERTURN_DOWN_DEG, OVERTURN_UP_DEG, SUMMARY_COLUMNS, CaseSet,
                                    case_frame, case_name, entry_velocity, full_immersion_time,
                                    model_body, overturn_index, simulate_cases, summarise)
from pipeline.studies.optimize import (ObjectivePool, OptimizeResult, default_workers,
                                       objective_batch, optimize_text, run_optimize,
                                       write_optimize)
from pipeline.studies.setup import (EXPERIMENT_VEHICLE, OPTIMIZE_DT_S, PAPER_SLOPE_RADS_PER_DEG,
                                    PAPER_TABLE2, StudySetup, least_squares_slope, make_setup,
                                    paper_omega_project, paper_slope_project,
                                    paper_table2_project)
from pipeline.studies.sweep import SweepResult, run_sweep, sweep_text, write_sweep

__all__ = [
    "BATCH_MIN_CASES", "CASE_COLUMNS", "EXTRA_CASE_COLUMNS", "OVERTURN_DOWN_DEG",
    "OVERTURN_UP_DEG", "SUMMARY_COLUMNS", "CaseSet", "case_frame", "case_name", "entry_velocity",
    "full_immersion_time", "model_body", "overturn_index", "simulate_cases", "summarise",
    "ObjectivePool", "OptimizeResult", "default_workers", "objective_batch", "optimize_text",
    "run_optimize", "write_optimize", "EXPERIMENT_VEHICLE", "OPTIMIZE_DT_S",
    "PAPER_SLOPE_RADS_PER_DEG", "PAPER_TABLE2", "StudySetup", "least_squares_slope",
    "make_setup", "paper_omega_project", "paper_slope_project", "paper_table2_project",
    "SweepResult", "run_sweep", "sweep_text", "write_sweep",
]

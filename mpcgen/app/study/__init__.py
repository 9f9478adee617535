"""Constrained GPC studies: sweeps over problem fields, metrics per run, tables, plots, a report.

A study file (``problems/studies/NAME.toml``) names a base problem and a
sweep::

    name = "tank_constrained"
    base = "../tank_ogpc_constrained.toml"      # relative to the study file

    [sweep]
    mode = "grid"                                # every combination ("list": the i-th of each)
    fields = { "constraints.u_max" = [0.6, 0.8], "controller.lam" = [0.1, 1.0] }
    labels = { "controller.lam" = ["lam 0.1", "lam 1"] }   # optional, per field

    [monte_carlo]
    seeds = 3                                    # runs per setting with simulation.seed = 0, 1, 2

    [report]
    metrics = ["iae", "overshoot_pct", "settling_time"]
    extra = ["pole_loci", "gain_characteristics"]  # optional analysis figures

A swept value may be a whole table (``"controller" = [{type = "ogpc", ...},
{type = "clarke", ...}]``).  Each run rebuilds the problem from the base file
with the overrides, validates it with the problem schema (errors name the
study file, the run and the key), simulates it and computes its metrics.

Runs go to local processes (``workers``) or to an existing Dask distributed
cluster (``scheduler``); results are ordered by run index, so both give the
same table.  The output folder gets ``runs.csv`` (per run the swept values
and their labels, the aggregate metrics and those of every output and input,
with units in the headers), PNG plots and ``report.md``: the responses of
every setting overlaid (grouped by the first swept field), one panel per
output and input with its bounds drawn, the input and constraint activity
(when each input sits at a bound, how much it moves), bars of the metrics
(per channel and aggregate for several channels), and the figures named in
``report.extra`` (see :data:`mpcgen.app.study.figures.EXTRA_FIGURES`), each
with a sentence computed from its numbers; those numbers also go to
``figures.json``.  Values are absolute, bounds are shifted into the same
frame, times are in the model's time unit; settings are ranked by the
aggregates of :data:`mpcgen.app.scenario.AGGREGATES` (the sum of the IAEs
over the outputs, ...).
"""

from .report import LOWER_IS_BETTER, write_study_outputs
from .runner import run_one, run_study
from .schema import EXTRA_FIGURES, StudyFile, expand_runs, load_study, run_problem_of, setting_names
from ...errors import StudyError

__all__ = ["StudyError", "StudyFile", "EXTRA_FIGURES", "load_study", "expand_runs", "setting_names",
           "run_problem_of", "run_one", "run_study", "write_study_outputs", "LOWER_IS_BETTER"]

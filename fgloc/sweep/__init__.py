"""Monte Carlo sweeps over simulation and estimator parameters.

``load_sweep(path, seeds=None) -> SweepPlan`` (:mod:`~fgloc.sweep.spec`);
``run_sweep(plan, out_dir, workers=None, scheduler=None) -> SweepRun`` (:mod:`~fgloc.sweep.runner`:
serial, local process pool or Dask; resumable through ``results.jsonl``,
:mod:`~fgloc.sweep.results`); ``run_job(job) -> rows`` (:mod:`~fgloc.sweep.job`);
``aggregate`` / ``crossing`` (:mod:`~fgloc.sweep.aggregate`); ``write_report``
(:mod:`~fgloc.sweep.summary`, table, plots and markdown with the headline answers).
"""
from fgloc.sweep.aggregate import CellStats, Crossing, aggregate, crossing
from fgloc.sweep.job import METRICS, run_job, score
from fgloc.sweep.results import ResultsLog
from fgloc.sweep.runner import SweepRun, pending_jobs, run_sweep
from fgloc.sweep.spec import (PARAMETERS, Headline, Job, RunSpec, SweepConfig, SweepPlan, derive_seed, expand,
                              load_sweep, parameter)
from fgloc.sweep.summary import write_report

__all__ = ["CellStats", "Crossing", "aggregate", "crossing", "METRICS", "run_job", "score", "ResultsLog", "SweepRun",
           "pending_jobs", "run_sweep", "PARAMETERS", "Headline", "Job", "RunSpec", "SweepConfig", "SweepPlan",
           "derive_seed", "expand", "load_sweep", "parameter", "write_report"]

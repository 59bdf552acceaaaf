"""Analysis: sweep runs and curves from MLflow into pandas, statistics, the paper's claims."""

from swarmcomm.analysis.claims import Claim, check_claims, check_supplement_claims, paper_claims
from swarmcomm.analysis.load import (
    HistoryCache,
    cell_runs_by_key,
    curve_metrics,
    has_runs,
    metric_histories,
    recorded_sweeps,
    runs_of,
    size_return_metrics,
    sweep_runs,
)
from swarmcomm.analysis.runs import (
    RunDetails,
    artifact_json,
    checkpoint_names,
    checkpoint_policy,
    run_details,
)
from swarmcomm.analysis.stats import (
    bootstrap_ci,
    compare,
    departures,
    final_performance,
    final_trend,
    final_values,
    iqm,
    learning_curves,
    plateau_gains,
)

__all__ = [
    "Claim",
    "RunDetails",
    "artifact_json",
    "checkpoint_names",
    "checkpoint_policy",
    "run_details",
    "bootstrap_ci",
    "check_claims",
    "check_supplement_claims",
    "curve_metrics",
    "compare",
    "departures",
    "final_performance",
    "final_trend",
    "plateau_gains",
    "final_values",
    "has_runs",
    "iqm",
    "learning_curves",
    "HistoryCache",
    "metric_histories",
    "paper_claims",
    "recorded_sweeps",
    "size_return_metrics",
    "sweep_runs",
    "cell_runs_by_key",
    "runs_of",
]

"""Evaluation support: running, recording, scoring and reporting episodes (DESIGN section 5).

What lives where:

- :mod:`~policies.evaluation.rollout`: one episode of a named policy in a registered env
  (:class:`EpisodeSpec`, :data:`POLICIES`, :func:`make_env`, :func:`make_policy`,
  :func:`run_episode`).
- :mod:`~policies.evaluation.records`: the episode recorded step by step (:class:`EpisodeRecord`,
  :class:`StepRecord`, :func:`footprint_gap`).
- :mod:`~policies.evaluation.metrics`: comfort, jerk and safety metrics of one episode
  (:class:`EpisodeMetrics`, :func:`episode_metrics`, :func:`sign_changes`).
- :mod:`~policies.evaluation.audit`: the filter's safety audit, false filters
  (:class:`FalseFilter`, :func:`false_filters`, :func:`count_by_reason`).
- :mod:`~policies.evaluation.stats`: means, spreads and Wilson intervals over episodes
  (:class:`Summary`, :func:`summarize`, :func:`wilson_interval`).
- :mod:`~policies.evaluation.plotting`: the paper's figures from records
  (:func:`comparison_figure`, :func:`draw_scene`, :func:`draw_behavior`,
  :func:`draw_filtering`).
- :mod:`~policies.evaluation.report`: summary rows, tables, the audit section and the output
  files (:func:`summary_rows`, :func:`format_table`, :func:`format_audit`,
  :func:`write_outputs`, :func:`check_out`).
- :mod:`~policies.evaluation.cli`: the ``evaluate.py`` / ``rs-gym-evaluate`` command line
  (``main``, the worker pool, SIGINT/SIGTERM); not imported here.
"""

from typing import Any

from policies.evaluation.audit import FalseFilter, count_by_reason, false_filters
from policies.evaluation.metrics import EpisodeMetrics, episode_metrics, sign_changes
from policies.evaluation.records import EpisodeRecord, StepRecord, footprint_gap
from policies.evaluation.report import (
    check_out,
    format_audit,
    format_table,
    summary_rows,
    write_outputs,
)
from policies.evaluation.rollout import (
    POLICIES,
    SB3_PREFIX,
    EpisodeSpec,
    Predictor,
    make_env,
    make_policy,
    run_episode,
)
from policies.evaluation.stats import Summary, summarize, wilson_interval

# The figures need matplotlib, which importing the package (e.g. for the metrics during
# training) should not load: the plotting names are imported on first access.
_PLOTTING = ("comparison_figure", "draw_behavior", "draw_filtering", "draw_scene")


def __getattr__(name: str) -> Any:
    """Return a plotting function from :mod:`policies.evaluation.plotting` on first access."""
    if name in _PLOTTING:
        from policies.evaluation import plotting

        return getattr(plotting, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "POLICIES",
    "SB3_PREFIX",
    "EpisodeMetrics",
    "EpisodeRecord",
    "EpisodeSpec",
    "FalseFilter",
    "Predictor",
    "StepRecord",
    "Summary",
    "check_out",
    "comparison_figure",
    "count_by_reason",
    "draw_behavior",
    "draw_filtering",
    "draw_scene",
    "episode_metrics",
    "false_filters",
    "footprint_gap",
    "format_audit",
    "format_table",
    "make_env",
    "make_policy",
    "run_episode",
    "sign_changes",
    "summarize",
    "summary_rows",
    "wilson_interval",
    "write_outputs",
]

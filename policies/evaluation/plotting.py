"""Figures like the paper's Fig. 5: bird's-eye snapshots, behavior and filtering graphs.

Drawn with matplotlib from :class:`policies.evaluation.records.EpisodeRecord` data alone (paths,
footprints and the filter's reachability areas), so they need no simulator. This is the only
module of :mod:`policies.evaluation` that imports matplotlib; it builds ``Figure`` objects
directly (no pyplot state, no GUI backend), which the caller saves with ``fig.savefig``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import shapely
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Patch as PatchArtist
from matplotlib.patches import Polygon as PolygonPatch

from policies.evaluation.records import EpisodeRecord, StepRecord
from rs_gym.agent import Agent
from rs_gym.footprint import footprint_corners

__all__ = ["REASON_STYLE", "comparison_figure", "draw_behavior", "draw_filtering", "draw_scene"]

EGO_COLOR = "#2ca02c"
OTHER_COLOR = "#d62728"
AREA_COLOR = (0.84, 0.15, 0.16, 0.25)
# Why the planner did not see an agent (records.FILTER_REASONS): colour and label.
REASON_STYLE = {
    "shadowed": ("#5e3c99", "shadowed"),
    "out_of_reach": ("#f4a259", "out of reach"),
}


def _footprint(agent: Agent) -> np.ndarray:
    return footprint_corners(
        agent.position, agent.path.direction(agent.s), agent.length, agent.width
    )


def _draw_area(ax: Axes, geometry: shapely.Geometry) -> None:
    for part in getattr(geometry, "geoms", [geometry]):
        if part.is_empty or part.geom_type != "Polygon":
            continue
        ax.add_patch(
            PolygonPatch(np.asarray(part.exterior.coords), closed=True, fc=AREA_COLOR, ec="none")
        )


def draw_scene(
    ax: Axes,
    step: StepRecord,
    *,
    view: float = 45.0,
    center: Sequence[float] | None = None,
    title: str | None = None,
    y_down: bool = False,
) -> None:
    """Draw one step from above: paths, reachability areas, footprints, filtered marks.

    An agent the planner did not see is crossed out in the colour of its reason
    (``REASON_STYLE``: shadowed or out of reach, as in :func:`draw_filtering`).

    Args:
        ax: Target axes.
        step: The recorded step.
        view: Half width of the square view [m].
        center: Centre of the view; defaults to the ego's position.
        y_down: Draw the y axis pointing down, as screen coordinates (highway-env) do.
        title: Axes title; defaults to the step's time.
    """
    agents = (step.ego, *step.others)
    for agent in agents:
        ax.plot(*agent.path.points.T, color="0.75", lw=0.8, zorder=1)
    if step.result is not None:
        for geometry in step.result.areas.values():
            _draw_area(ax, geometry)
    reasons = step.reasons
    for agent in agents:
        color = EGO_COLOR if agent is step.ego else OTHER_COLOR
        ax.add_patch(
            PolygonPatch(_footprint(agent), closed=True, fc=color, ec="k", lw=0.6, zorder=3)
        )
        x, y = agent.position
        if agent.id in reasons:
            color = REASON_STYLE[reasons[agent.id]][0]
            ax.plot(x, y, marker="x", color="k", ms=11, mew=3.5, zorder=4)
            ax.plot(x, y, marker="x", color=color, ms=10, mew=2.0, zorder=4)
        ax.annotate(
            agent.id, (x, y), xytext=(4, 4), textcoords="offset points", fontsize=7, zorder=5
        )
    cx, cy = step.ego.position if center is None else center
    ax.set_xlim(cx - view, cx + view)
    ax.set_ylim((cy + view, cy - view) if y_down else (cy - view, cy + view))
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(title if title is not None else f"t = {step.time:.1f} s", fontsize=9)


def draw_behavior(ax_speed: Axes, ax_accel: Axes, records: Mapping[str, EpisodeRecord]) -> None:
    """Draw the ego's speed and acceleration over time, one line per system."""
    for label, record in records.items():
        t = record.series("time")
        ax_speed.plot(t, record.series("speed"), label=label)
        ax_accel.plot(t, record.series("acceleration"), label=label)
    ax_speed.set_ylabel("speed [m/s]")
    ax_accel.set_ylabel("acceleration [m/s$^2$]")
    ax_accel.set_xlabel("time [s]")
    ax_accel.axhline(0.0, color="0.6", lw=0.6)
    ax_speed.legend(fontsize=8)


def draw_filtering(ax: Axes, record: EpisodeRecord) -> None:
    """Draw the filtering graph (the paper's Fig. 5): which agent the planner did not see when.

    One row per other agent, a bar over every decision at which it was filtered, coloured by
    the reason (``REASON_STYLE``): *shadowed* (a third agent hid it) or *out of reach*
    (filtered even alone with the ego); a legend names the reasons that occur.
    """
    ids = record.other_ids
    t = record.series("time")
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.1
    handles = []
    for reason, (color, label) in REASON_STYLE.items():
        flags = record.filtered_matrix(reason)
        for k in range(len(ids)):
            on = np.nonzero(flags[:, k])[0]
            if on.size:
                ax.broken_barh([(t[i], dt) for i in on], (k - 0.35, 0.7), color=color)
        if flags.any():
            handles.append(PatchArtist(color=color, label=label))
    ax.set_yticks(range(len(ids)), ids)
    ax.set_ylim(-0.6, len(ids) + 0.2)  # a free band on top holds the legend
    if len(t):
        ax.set_xlim(t[0], t[-1] + dt)
    ax.set_xlabel("time [s]")
    ax.set_title("filtered (not seen by the planner)", fontsize=9)
    if handles:
        ax.legend(handles=handles, fontsize=7, loc="upper center", ncol=len(handles), frameon=False)


def comparison_figure(
    records: Mapping[str, EpisodeRecord],
    *,
    snapshot_times: Sequence[float] | None = None,
    title: str | None = None,
    y_down: bool = False,
) -> Figure:
    """Return a figure comparing systems on one scenario, like the paper's Fig. 5.

    One row per system: three bird's-eye snapshots centred on the ego's mean position over them
    (with reachability areas where the system ran the filter), then the filtering graph;
    below, the speed and acceleration of all systems over time.

    Args:
        records: ``{system label: episode record}``, e.g. baseline and risk shadowing.
        snapshot_times: Three times [s] for the snapshots; default: start, middle, end.
        title: Figure title.
        y_down: Draw the snapshots with the y axis pointing down (highway-env's screen view).

    Returns:
        The matplotlib figure (save it with ``fig.savefig(path)``).
    """
    rows = len(records)
    fig = Figure(figsize=(13, 3.1 * rows + 4.0), layout="constrained")
    grid = fig.add_gridspec(rows + 2, 4, height_ratios=[3.0] * rows + [1.6, 1.6])
    for r, (label, record) in enumerate(records.items()):
        steps = record.steps
        if not steps:
            continue
        times = record.series("time")
        wanted = snapshot_times if snapshot_times is not None else np.quantile(times, [0, 0.5, 1])
        shots = [steps[int(np.argmin(np.abs(times - when)))] for when in list(wanted)[:3]]
        center = np.mean([shot.ego.position for shot in shots], axis=0)
        for c, step in enumerate(shots):
            ax = fig.add_subplot(grid[r, c])
            heading = f"{label}, t = {step.time:.1f} s"
            draw_scene(ax, step, center=center, title=heading, y_down=y_down)
        draw_filtering(fig.add_subplot(grid[r, 3]), record)
    ax_speed = fig.add_subplot(grid[rows, :])
    ax_accel = fig.add_subplot(grid[rows + 1, :], sharex=ax_speed)
    draw_behavior(ax_speed, ax_accel, records)
    if title:
        fig.suptitle(title)
    return fig

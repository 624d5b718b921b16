"""A small demo of risk shadowing on the paper's examples: ``python -m rs_gym.demo``.

Prints, for each of the paper's reachability examples (Fig. 7, :func:`rs_gym.examples.
paper_examples`: four filter and four non-filter examples, two of each longitudinal following)
and the turning scene, which agents are shadowed, out of reach or relevant, and why.

``python -m rs_gym.demo --plot [FILE]`` also draws the eight Fig. 7 examples into one figure
(default ``docs/figures/paper_examples.png``, matplotlib): every agent's path (thin), its
reachability area (filled: green the ego, blue relevant, orange shadowed, grey out of reach),
its footprint now (outlined), the collision points (x), and per agent its reason and, for a
shadowed one, whose collision point ends its area.
"""

from __future__ import annotations

import argparse
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from rs_gym.examples import paper_examples, turning_example
from rs_gym.footprint import agent_footprints
from rs_gym.shadowing import ShadowingResult, risk_shadowing

__all__ = ["COLORS", "main", "plot_examples"]

#: Fill colour of a reachability area by the agent's reason (the ego: ``"ego"``).
COLORS = {
    "ego": "tab:green",
    "relevant": "tab:blue",
    "shadowed": "tab:orange",
    "out_of_reach": "tab:gray",
}
DEFAULT_FIGURE = FilePath("docs/figures/paper_examples.png")


def _draw(ax: Any, ego: Any, others: list[Any], result: ShadowingResult, title: str) -> None:
    agents = [ego, *others]
    areas = result.areas
    bodies = agent_footprints(agents)
    for k, (agent, body) in enumerate(zip(agents, bodies, strict=True)):
        reason = "ego" if agent.id == ego.id else result.reason[agent.id]
        color = COLORS[reason]
        lo, hi = result.reachability[agent.id]
        along = np.linspace(lo - 15.0, hi + 15.0, 60)
        xy = agent.path.position(along)
        ax.plot(xy[:, 0], xy[:, 1], color=color, lw=0.6, alpha=0.6)
        geometry = areas[agent.id]
        for part in getattr(geometry, "geoms", [geometry]):
            x, y = part.exterior.xy
            ax.fill(x, y, color=color, alpha=0.3, lw=0)
        x, y = body.exterior.xy
        ax.plot(x, y, color=color, lw=1.2)
        label = agent.id if reason == "ego" else f"{agent.id}: {reason.replace('_', ' ')}"
        blocker = result.blocked_by.get(agent.id)
        if reason == "shadowed" and blocker:
            label += f" ({blocker})"
        offset = (4, 4 + 10 * (k % 3)) if k % 2 == 0 else (4, -10 - 10 * (k % 3))
        ax.annotate(label, agent.position, fontsize=7, xytext=offset, textcoords="offset points")
        for point in result.collision_points.get(agent.id, ()):
            ax.plot(*point.xy, marker="x", color="k", ms=4, lw=0)
    ax.set_title(title, fontsize=9)
    ax.set_aspect("equal", adjustable="datalim")
    ax.tick_params(labelsize=6)


def plot_examples(path: FilePath = DEFAULT_FIGURE) -> FilePath:
    """Draw the eight Fig. 7 examples into ``path`` (see the module docstring)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    examples = paper_examples()
    fig, axes = plt.subplots(2, 4, figsize=(16, 7.5))
    for ax, (name, (is_filter, (ego, others))) in zip(axes.flat, examples.items(), strict=True):
        result = risk_shadowing(ego, others)
        kind = "filter" if is_filter else "non-filter"
        _draw(ax, ego, list(others), result, f"{name} ({kind} example)")
    from matplotlib.patches import Rectangle

    handles = [Rectangle((0, 0), 1, 1, color=color, alpha=0.4) for color in COLORS.values()]
    labels = ["ego", "relevant", "shadowed (blocker)", "out of reach"]
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=9)
    fig.suptitle(
        "Risk shadowing on the paper's reachability examples (Fig. 7); x: collision points"
    )
    fig.tight_layout(rect=(0, 0.04, 1, 0.97))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> None:
    """Run the filter on every example scene and print its explanation (``--plot``: draw)."""
    parser = argparse.ArgumentParser(description="Risk shadowing on the paper's examples.")
    parser.add_argument(
        "--plot",
        nargs="?",
        const=str(DEFAULT_FIGURE),
        default=None,
        metavar="FILE",
        help=f"also draw the Fig. 7 examples into FILE (default {DEFAULT_FIGURE})",
    )
    args = parser.parse_args(argv)
    scenes = {
        f"{name} ({'filter' if is_filter else 'non-filter'} example)": scene
        for name, (is_filter, scene) in paper_examples().items()
    }
    scenes["turning (filter example)"] = turning_example()
    for title, (ego, others) in scenes.items():
        result = risk_shadowing(ego, others)
        print(f"== {title}")
        print(f"   shadowed: {', '.join(result.shadowed) or '-'}")
        print(f"   out of reach: {', '.join(result.out_of_reach) or '-'}")
        print(f"   relevant: {', '.join(result.relevant) or '-'}")
        for line in result.summary().splitlines():
            print(f"   {line}")
        print()
    if args.plot is not None:
        print(f"wrote {plot_examples(FilePath(args.plot))}")


if __name__ == "__main__":
    main()

"""Risk shadowing on stock highway-env envs: false filters, filtered share and speed.

Per stock env and ego driver, runs N episodes (the env reset with ``seed + episode``) and at
every policy step (a *decision*) reads the scene with :class:`envs.stock.StockScene` and runs
each filter variant on it. The variants only observe (no policy uses their output), so all
of them are judged on the very same episodes:

- ``paper``: the adapter as it was, one path per vehicle (:meth:`StockScene.agents`) and
  :func:`rs_gym.risk_shadowing` with ``ShadowingConfig()`` (constant speed);
- ``behaviour``: the same paths, with the stock behaviour model
  (:data:`envs.stock.STOCK_BEHAVIOUR`: brake / speed up / pull away hypotheses);
- ``lanes``: lane-change hypotheses (:meth:`StockScene.hypotheses`), constant speed,
  :func:`rs_gym.multipath.risk_shadowing_hypotheses`;
- ``both``: lane-change hypotheses and the behaviour model: what ``envs.stock.wrap(env)``
  did by default before the ego's hypotheses and the footprint margin;
- ``ego``: ``both``, and the ego gets the same speed hypotheses (``wrap(env,
  ego_behaviour=STOCK_BEHAVIOUR)``): for a driver the filter does not know;
- ``ego_lanes``: ``both``, and the ego gets lane-change hypotheses too
  (``StockScene.hypotheses(ego_lane_changes=True)``);
- ``ego_all``: ``ego`` and ``ego_lanes`` together: the ego's speed and lane-change
  hypotheses;
- ``margin``: ``ego_all`` (the ego's lane changes where :func:`envs.stock.ego_changes_lanes`,
  which on these five envs adds paths only where there are adjacent lanes) with the footprint
  margin (:data:`envs.stock.STOCK_MARGIN`): what ``envs.stock.wrap(env)`` did by default
  before expiring shadows;
- ``expiring``: ``margin`` with ``expiring_shadows`` (``STOCK_CONFIG``: a sure stop is
  lifted where some hypothesis of the blocker leaves the way within the horizon,
  :func:`rs_gym.multipath.risk_shadowing_hypotheses`);
- ``arcs``: ``expiring`` with the ego's steering arcs where the action type steers the ego
  (:func:`envs.stock.ego_steering_range`: only ``intersection-v1`` of these five; elsewhere
  ``arcs`` is ``expiring``);
- ``default``: what ``envs.stock.wrap(env)`` does by default: ``arcs`` with the ego's speed
  hypotheses from its action type (:func:`envs.stock.ego_speed_model`: the fastest the
  action type lets the ego speed up, brake and go) instead of :data:`STOCK_BEHAVIOUR`.

``behaviour`` to ``ego_all`` run with ``STOCK_CONFIG`` less its margin and expiring shadows
(``margin=0``, ``expiring_shadows=False``, as before those came), so they isolate what each
kind of hypothesis does.

Ego drivers (``--ego``):

- ``random``: ``env.action_space.sample()`` (seeded with the episode's seed);
- ``idm``: after ``reset`` the ego vehicle is replaced by highway-env's own
  ``IDMVehicle`` in the same state (position, heading, speed, target lane, route and target
  speed; ``intersection-v1``'s continuous-action ego has no route nor target speed: it gets
  a route to a destination drawn as ``intersection-v0`` draws the ego's, ``o1``-``o3``, and
  its current speed), which drives with IDM
  (longitudinal) and MOBIL (lane changes), as every other vehicle of these envs does; the
  env's actions are still sent (and ignored by ``IDMVehicle.act``).

A *false filter* is the project's (:func:`policies.evaluation.audit.false_filters`, reused
as is): an agent filtered at a decision that comes within ``d_thr`` of the ego within the
filter's horizon afterwards. It is judged on the vehicles' real footprints (highway-env's
positions and headings, not the agents' paths: a lane-changing vehicle sits off its path)
at EVERY simulation frame (15 Hz on these envs), not only at the decisions (1 Hz), ego
crashes included. Only the frames where some vehicle is within ``d_thr`` of the ego are
handed to ``false_filters`` (the others cannot make a false filter), which keeps it fast.

Reported per (env, ego, variant): episodes, decisions, vehicles per decision, filtered
(share of the (vehicle, decision) pairs that are filtered), shadowed (share of the pairs
filtered as ``"shadowed"``), false filters as (decision, vehicle) entries and as episodes
with at least one, the filter's mean time per decision, and (per env and ego) the env's
time per step and the ego crashes.

Results go to a JSON file (``--json``, one row per (env, ego, variant, seed, episodes),
merged with earlier runs) and the markdown table is rebuilt from all its rows (``--out``).

    python scripts/audit_stock.py --envs intersection-v0 --ego random idm --episodes 200
    python scripts/audit_stock.py --envs highway-v0 --episodes 10 --variants paper both default
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pathlib
import time
import warnings
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import highway_env  # noqa: F401  (registers the stock ids)
import numpy as np
import shapely
from highway_env.vehicle.behavior import IDMVehicle
from highway_env.vehicle.controller import ControlledVehicle

from envs.stock import (
    EGO_ID,
    IDM_COMFORT_ACC_MAX,
    STOCK_BEHAVIOUR,
    STOCK_CONFIG,
    StockScene,
    ego_changes_lanes,
    ego_speed_model,
    ego_steering_range,
)
from policies.evaluation.audit import FalseFilter, false_filters
from policies.evaluation.records import EpisodeRecord, StepRecord
from rs_gym import Agent, Path, ShadowingConfig, ShadowingResult, risk_shadowing
from rs_gym.footprint import footprint_polygons
from rs_gym.multipath import HypothesesResult, risk_shadowing_hypotheses

STOCK_ENVS = ("intersection-v0", "intersection-v1", "roundabout-v0", "highway-v0", "merge-v0")
VARIANTS = (
    "paper",
    "behaviour",
    "lanes",
    "both",
    "ego",
    "ego_lanes",
    "ego_all",
    "margin",
    "expiring",
    "arcs",
    "default",
)
EGOS = ("random", "idm")
HERE = pathlib.Path(__file__).resolve().parents[1] / "docs" / "audit"  # its results
PAPER = ShadowingConfig()

Filter = Callable[[StockScene], ShadowingResult | HypothesesResult]
NO_MARGIN = dataclasses.replace(STOCK_CONFIG, margin=0.0, expiring_shadows=False)
LASTING = dataclasses.replace(STOCK_CONFIG, expiring_shadows=False)  # variant "margin"
FILTERS: dict[str, Filter] = {
    "paper": lambda scene: risk_shadowing(*scene.agents(), PAPER),
    "behaviour": lambda scene: risk_shadowing(*scene.agents(), NO_MARGIN),
    "lanes": lambda scene: risk_shadowing_hypotheses(*scene.hypotheses(), PAPER),
    "both": lambda scene: risk_shadowing_hypotheses(*scene.hypotheses(), NO_MARGIN),
    "ego": lambda scene: risk_shadowing_hypotheses(
        *scene.hypotheses(), NO_MARGIN, ego_behaviour=STOCK_BEHAVIOUR
    ),
    "ego_lanes": lambda scene: risk_shadowing_hypotheses(
        *scene.hypotheses(ego_lane_changes=True), NO_MARGIN
    ),
    "ego_all": lambda scene: risk_shadowing_hypotheses(
        *scene.hypotheses(ego_lane_changes=True), NO_MARGIN, ego_behaviour=STOCK_BEHAVIOUR
    ),
    "margin": lambda scene: risk_shadowing_hypotheses(
        *scene.hypotheses(ego_lane_changes=ego_changes_lanes(scene.env)),
        LASTING,
        ego_behaviour=STOCK_BEHAVIOUR,
    ),
    "expiring": lambda scene: risk_shadowing_hypotheses(
        *scene.hypotheses(ego_lane_changes=ego_changes_lanes(scene.env)),
        STOCK_CONFIG,
        ego_behaviour=STOCK_BEHAVIOUR,
    ),
    "arcs": lambda scene: risk_shadowing_hypotheses(
        *scene.hypotheses(
            ego_lane_changes=ego_changes_lanes(scene.env),
            ego_steering=ego_steering_range(scene.env),
        ),
        STOCK_CONFIG,
        ego_behaviour=STOCK_BEHAVIOUR,
    ),
    "default": lambda scene: risk_shadowing_hypotheses(
        *scene.hypotheses(
            ego_lane_changes=ego_changes_lanes(scene.env),
            ego_steering=ego_steering_range(scene.env),
        ),
        STOCK_CONFIG,
        ego_behaviour=ego_speed_model(scene.env),
    ),
}


def _pose_agent(key: str, obj: Any) -> Agent:
    """An agent standing where a highway-env object really is (its footprint, for judging)."""
    xy = np.asarray(obj.position, dtype=float)
    u = np.array([np.cos(obj.heading), np.sin(obj.heading)])
    path = Path([xy - u, xy + u])
    return Agent(key, path, s=1.0, speed=0.0, length=float(obj.LENGTH), width=float(obj.WIDTH))


class _Frames:
    """Records, at every simulation frame, the vehicles within ``d_thr`` of the ego."""

    def __init__(self, scene: StockScene, d_thr: float) -> None:
        self.scene, self.d_thr = scene, d_thr
        self.close: list[tuple[float, Agent, tuple[Agent, ...]]] = []

    def record(self, t: float) -> None:
        """Keep the frame at time ``t`` if a vehicle is within ``d_thr`` of the ego."""
        objects = self.scene.objects()
        keys = [k for k in objects if k != EGO_ID]
        if not keys:
            return
        ego = objects[EGO_ID]
        xy = np.array([objects[k].position for k in keys], dtype=float)
        size = np.array([(objects[k].LENGTH, objects[k].WIDTH) for k in keys], dtype=float)
        reach = 0.5 * (np.hypot(size[:, 0], size[:, 1]) + np.hypot(ego.LENGTH, ego.WIDTH))
        centre = np.hypot(*(xy - np.asarray(ego.position, dtype=float)).T)
        ask = np.nonzero(centre < reach + self.d_thr)[0]  # the others are surely further
        if not ask.size:
            return
        picked = [EGO_ID, *(keys[k] for k in ask.tolist())]
        heading = np.array([objects[k].heading for k in picked], dtype=float)
        u = np.stack([np.cos(heading), np.sin(heading)], axis=1)
        polygons = footprint_polygons(
            np.array([objects[k].position for k in picked], dtype=float),
            u,
            np.array([objects[k].LENGTH for k in picked], dtype=float),
            np.array([objects[k].WIDTH for k in picked], dtype=float),
        )
        gaps = shapely.distance(polygons[0], polygons[1:])
        near = [picked[k + 1] for k, gap in enumerate(gaps.tolist()) if gap < self.d_thr]
        if near:
            others = tuple(_pose_agent(k, objects[k]) for k in near)
            self.close.append((t, _pose_agent(EGO_ID, ego), others))


def _as_result(result: ShadowingResult | HypothesesResult) -> ShadowingResult:
    """The fields of a multi-path result that ``false_filters`` reads, as a ShadowingResult."""
    if isinstance(result, ShadowingResult):
        return result
    return ShadowingResult(
        ego=result.ego,
        filtered=result.filtered,
        relevant=result.relevant,
        reachability={},
        collision_points={},
        blocked_by={k: next((b for b in v if b), None) for k, v in result.blocked_by.items()},
        distances={},
        area_parts={},
        config=result.config,
        reason=result.reason,
    )


def _idm_ego(env: gym.Env) -> None:
    """Replace the ego by highway-env's IDMVehicle in the same state (module docstring)."""
    base: Any = env.unwrapped
    old = base.controlled_vehicles[0]
    road = base.road
    route = getattr(old, "route", None)
    new = IDMVehicle(
        road,
        old.position,
        heading=old.heading,
        speed=old.speed,
        target_lane_index=getattr(old, "target_lane_index", None) or old.lane_index,
        target_speed=getattr(old, "target_speed", old.speed),
        route=list(route) if route else None,
    )
    if not route and "destination" in base.config:  # intersection-v1: plan it as v0 does
        new.plan_route_to(base.config["destination"] or f"o{base.np_random.integers(1, 4)}")
    road.vehicles[road.vehicles.index(old)] = new
    base.controlled_vehicles[0] = new


# highway-env's intersection envs set these IDMVehicle class attributes at every reset
# (IntersectionEnv._make_vehicles: DISTANCE_WANTED 7, COMFORT_ACC_MAX 6, COMFORT_ACC_MIN -3) and
# never set them back, so every env made later in the same process drives its IDM vehicles
# with them. Each run starts from (and leaves) the values highway-env's class defines
# (highway_env/vehicle/behavior.py; literals, since the class may already be changed when
# this module is imported).
IDM_CLASS_DEFAULTS = {
    "DISTANCE_WANTED": 5.0 + ControlledVehicle.LENGTH,
    "COMFORT_ACC_MAX": IDM_COMFORT_ACC_MAX,
    "COMFORT_ACC_MIN": -5.0,
}


def restore_idm_defaults() -> None:
    """Set :data:`IDM_CLASS_DEFAULTS` back on ``IDMVehicle`` (what an intersection env changed)."""
    for name, value in IDM_CLASS_DEFAULTS.items():
        setattr(IDMVehicle, name, value)


def run(
    env_id: str, ego_kind: str, episodes: int, seed: int, variants: list[str]
) -> dict[str, Any]:
    """Run ``episodes`` episodes of ``env_id`` with one ego driver; judge every variant.

    The run is the same whatever ran before it in the process (:func:`restore_idm_defaults`
    before and after).
    """
    restore_idm_defaults()
    try:
        return _run(env_id, ego_kind, episodes, seed, variants)
    finally:
        restore_idm_defaults()


def _run(
    env_id: str, ego_kind: str, episodes: int, seed: int, variants: list[str]
) -> dict[str, Any]:
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*out of date.*")
        env = gym.make(env_id)
    base: Any = env.unwrapped
    scene = StockScene(env)
    frames = _Frames(scene, PAPER.d_thr)
    clock = [0.0]
    road_step: list[Any] = [None]

    def hooked_step(step_dt: float) -> None:
        road_step[0](step_dt)
        clock[0] += step_dt
        frames.record(clock[0])

    stats = {v: {"pairs": 0, "filtered": 0, "shadowed": 0, "ms": 0.0} for v in variants}
    found: dict[str, list[tuple[int, FalseFilter]]] = {v: [] for v in variants}
    t_env, steps, decisions, crashes = 0.0, 0, 0, 0
    cpu = time.process_time()
    for episode in range(episodes):
        env.reset(seed=seed + episode)
        env.action_space.seed(seed + episode)
        if ego_kind == "idm":
            _idm_ego(env)
        road_step[0] = base.road.step
        base.road.step = hooked_step
        clock[0] = 0.0
        frames.close = []
        frames.record(0.0)
        decided: dict[str, list[StepRecord]] = {v: [] for v in variants}
        while True:
            ego, others = scene.agents()
            me = _pose_agent(EGO_ID, scene.ego_vehicle)
            for v in variants:
                t0 = time.perf_counter()
                result = FILTERS[v](scene)
                stats[v]["ms"] += 1e3 * (time.perf_counter() - t0)
                stats[v]["pairs"] += len(others)
                stats[v]["filtered"] += len(result.filtered)
                stats[v]["shadowed"] += sum(
                    1 for k in result.filtered if result.reason[k] == "shadowed"
                )
                decided[v].append(
                    StepRecord(
                        time=clock[0],
                        speed=ego.speed,
                        acceleration=0.0,
                        jerk=0.0,
                        ego=me,
                        others=(),  # the judging frames come from _Frames
                        filtered=result.filtered,
                        result=_as_result(result),
                    )
                )
            decisions += 1
            if base.vehicle.crashed:
                break
            t1 = time.perf_counter()
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            t_env += time.perf_counter() - t1
            steps += 1
            if terminated or truncated:
                break
        crashes += bool(base.vehicle.crashed)
        close = [
            StepRecord(time=t, speed=0.0, acceleration=0.0, jerk=0.0, ego=me, others=near)
            for t, me, near in frames.close
        ]
        for v in variants:
            steps_v = sorted(decided[v] + close, key=lambda s: (s.time, s.result is None))
            record = EpisodeRecord(policy=v, scenario=env_id, seed=seed + episode, steps=steps_v)
            found[v] += [(seed + episode, item) for item in false_filters(record)]
    rows = []
    for v in variants:
        s = stats[v]
        hits = found[v]
        rows.append(
            {
                "env": env_id,
                "ego": ego_kind,
                "variant": v,
                "seed": seed,
                "episodes": episodes,
                "decisions": decisions,
                "vehicles": s["pairs"] / max(decisions, 1),
                "filtered": s["filtered"] / max(s["pairs"], 1),
                "shadowed": s["shadowed"] / max(s["pairs"], 1),
                "false_entries": len(hits),
                "false_episodes": len({ep for ep, _ in hits}),
                "false_shadowed": sum(1 for _, f in hits if f.reason == "shadowed"),
                "filter_ms": s["ms"] / max(decisions, 1),
                "step_ms": 1e3 * t_env / max(steps, 1),
                "crashes": crashes,
                "cpu_s": time.process_time() - cpu,
                "examples": [
                    f"seed {ep}, t={f.time:.0f} s: {f.agent} ({f.reason}"
                    + (f", blocked by {f.blocker}" if f.blocker else "")
                    + f"), within {f.gap:.2f} m of the ego at t={f.when:.2f} s"
                    for ep, f in hits[:3]
                ],
            }
        )
    return {"rows": rows}


NOTES = "<!-- notes: kept when the table is rebuilt -->"


def render(rows: list[dict[str, Any]], notes: str = "") -> str:
    """Return the results markdown: settings, the table of every row, the first failures.

    Args:
        rows: The stored rows (any order; sorted by env, ego and variant).
        notes: Hand-written text kept after the generated part (starting with :data:`NOTES`).
    """
    order = {k: n for n, k in enumerate(STOCK_ENVS + EGOS + VARIANTS)}
    rows = sorted(
        rows, key=lambda r: (order.get(r["env"], 99), order[r["ego"]], order[r["variant"]])
    )
    lines = [
        "# Risk shadowing on stock highway-env envs: false-filter audit",
        "",
        "Generated by `python scripts/audit_stock.py` (see its docstring for the method); the",
        "raw rows are in `stock_results.json`. Horizon"
        f" {PAPER.horizon:g} s, d_thr {PAPER.d_thr:g} m. Variants: `paper` = one path per vehicle,"
        " constant speed (`ShadowingConfig()`); `behaviour` = the same paths with"
        " `STOCK_BEHAVIOUR`; `lanes` = lane-change hypotheses, constant speed; `both` ="
        " lane-change hypotheses and `STOCK_BEHAVIOUR`; `ego` = `both` with the ego's own"
        " speed hypotheses; `ego_lanes` = `both` with the ego's lane-change hypotheses;"
        " `ego_all` = both of the ego's;"
        " these without the footprint margin and expiring shadows; `margin` = `ego_all` with"
        f" the margin ({STOCK_CONFIG.margin:g} m); `expiring` = `margin` with"
        " `expiring_shadows`; `arcs` = `expiring` with the ego's steering arcs where its"
        " action type steers (intersection-v1); `default` = `arcs` with the ego's speed"
        " hypotheses from its action type (`ego_speed_model`), what `envs.stock.wrap(env)`"
        " does by default. filtered / shadowed: share of the"
        " (vehicle, decision) pairs. False filters:"
        " (decision, vehicle) entries, and episodes with at least one. CPU s: process time"
        " of the whole (env, ego) run (all its variants).",
        "",
        "| env | ego | variant | episodes | decisions | vehicles/decision | filtered | shadowed"
        " | false filters (entries) | false filters (episodes) | of which shadowed"
        " | filter ms/decision | env ms/step | ego crashes | CPU s |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['env']} | {r['ego']} | {r['variant']} | {r['episodes']} | {r['decisions']}"
            f" | {r['vehicles']:.1f} | {r['filtered']:.1%} | {r['shadowed']:.1%}"
            f" | {r['false_entries']} | {r['false_episodes']}/{r['episodes']}"
            f" | {r['false_shadowed']} | {r['filter_ms']:.1f} | {r['step_ms']:.0f}"
            f" | {r['crashes']}/{r['episodes']} | {r.get('cpu_s', float('nan')):.0f} |"
        )
    examples = [
        f"- {r['env']}, {r['ego']} ego, {r['variant']}: " + "; ".join(r["examples"])
        for r in rows
        if r["examples"]
    ]
    if examples:
        lines += ["", "First false filters per row (seed, decision time, vehicle):", "", *examples]
    return "\n".join(lines) + "\n\n" + (notes or NOTES + "\n")


def main() -> None:
    """Parse the arguments, run, merge into the JSON file and rewrite the markdown table."""
    parser = argparse.ArgumentParser(
        description=(__doc__ or "").splitlines()[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--episodes", type=int, default=5, help="episodes per env and ego")
    parser.add_argument("--seed", type=int, default=0, help="first reset seed")
    parser.add_argument("--envs", nargs="+", default=list(STOCK_ENVS))
    parser.add_argument("--ego", nargs="+", choices=EGOS, default=list(EGOS))
    parser.add_argument(
        "--variants",
        nargs="+",
        choices=VARIANTS,
        default=["paper", "both", "margin", "expiring", "arcs", "default"],
        help="filter variants (module docstring; default: what envs.stock.wrap(env) does)",
    )
    parser.add_argument("--json", type=pathlib.Path, default=HERE / "stock_results.json")
    parser.add_argument("--out", type=pathlib.Path, default=HERE / "stock_results.md")
    args = parser.parse_args()
    stored: list[dict[str, Any]] = json.loads(args.json.read_text()) if args.json.exists() else []
    text = args.out.read_text() if args.out.exists() else ""
    notes = text[text.index(NOTES) :] if NOTES in text else ""
    for env_id in args.envs:
        for ego in args.ego:
            t0 = time.perf_counter()
            rows = run(env_id, ego, args.episodes, args.seed, args.variants)["rows"]
            keys = {(r["env"], r["ego"], r["variant"]) for r in rows}
            stored = [r for r in stored if (r["env"], r["ego"], r["variant"]) not in keys] + rows
            print(f"{env_id} {ego}: {time.perf_counter() - t0:.0f} s", flush=True)
            args.json.write_text(json.dumps(stored, indent=1))
            args.out.write_text(render(stored, notes))
    print(render(stored, notes))


if __name__ == "__main__":
    main()

"""Evaluate policies on the rs-gym scenarios: comfort, jerk and safety (the paper's section IV).

The default run (no arguments) is the paper's experiment: every scenario of both environments
from its nominal start, Risk Maps without ("risk-maps", the baseline) and with risk shadowing
("risk-maps-shadowing"), one episode each, written to ``results/``. The paper's system itself
(the filter and planner exactly as published, no additions) is the preset pair
``--policies risk-maps-paper risk-maps-shadowing-paper``.

The filtering columns ``shadowed`` and ``out of reach`` are fractions of (decision, other agent)
entries in which the planner did not see the agent, by the filter's reason; ``present``,
``n shadowed``, ``n out reach`` and ``relevant`` are mean numbers of agents per decision (see
:mod:`policies.evaluation.report`).

This module is the command line (``evaluate.py`` and the ``rs-gym-evaluate`` console script
call :func:`main`): the argument parsing, the episodes of a run, the worker pool (or, with
``--backend ray``, Ray tasks: :mod:`policies.evaluation.ray_backend`, the same outputs) and
the handling of SIGINT/SIGTERM. The tables, files and audit section are
:mod:`policies.evaluation.report`; one episode is
:func:`policies.evaluation.rollout.run_episode`. ``--out`` is relative to the current
directory (``results`` by default), so it runs from any folder.

Examples:
    python evaluate.py
    python evaluate.py --randomize --episodes 100 --workers 2 --out results/randomized
    python evaluate.py --randomize --episodes 100 --others-yield --out results/yielding
    python evaluate.py --scenarios truck_obstruction --policies risk-maps-shadowing --video
    python evaluate.py --policies risk-maps-paper risk-maps-shadowing-paper --out results/paper
    python evaluate.py --envs intersection --scenarios crowded_20 --randomize --others-yield
    python evaluate.py --envs dense --randomize --episodes 5 --out results/dense
    python evaluate.py --randomize --episodes 100 --backend ray --out results/randomized
    python evaluate.py --randomize --episodes 1000 --backend ray --ray-address auto
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import dataclasses
import multiprocessing
import re
import signal
import sys
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, TextIO

from tqdm import tqdm

from envs.dense import DenseIntersectionEnv
from envs.following import FollowingEnv
from envs.intersection import IntersectionEnv
from policies.evaluation.audit import false_filters
from policies.evaluation.records import EpisodeRecord
from policies.evaluation.report import (
    PARTIAL_EPISODES,
    OutputLocked,
    atomic_write,
    check_out,
    clear_outputs,
    format_audit,
    format_table,
    lock_out,
    output_files,
    summary_rows,
    write_outputs,
)
from policies.evaluation.rollout import POLICIES, SB3_PREFIX, EpisodeSpec, run_episode

__all__ = [
    "BACKENDS",
    "DEFAULT_ENVS",
    "DEFAULT_POLICIES",
    "DEFAULT_SCENARIOS",
    "INTERRUPTS",
    "SCENARIOS",
    "Interrupted",
    "RunResult",
    "episode_specs",
    "main",
    "parse_args",
    "run",
]

#: Every built-in scenario per environment (what ``--scenarios`` accepts). The dense
#: intersection's scenarios are its ego routes (``config["ego_route"]``).
SCENARIOS: dict[str, tuple[str, ...]] = {
    "intersection": tuple(IntersectionEnv.SCENARIOS),
    "following": tuple(FollowingEnv.SCENARIOS),
    "dense": tuple(DenseIntersectionEnv.SCENARIOS),
}
#: The scenarios run when ``--scenarios`` is not given: the paper's experiment (the crowded
#: intersection scenarios of :mod:`envs.crowded` run only when named); for ``--envs dense``
#: every ego route.
DEFAULT_SCENARIOS: dict[str, tuple[str, ...]] = {
    "intersection": tuple(IntersectionEnv.PAPER_SCENARIOS),
    "following": tuple(FollowingEnv.SCENARIOS),
    "dense": tuple(DenseIntersectionEnv.SCENARIOS),
}
#: The environments run when ``--envs`` is not given: the paper's (``dense`` only when named).
DEFAULT_ENVS = ("intersection", "following")
DEFAULT_POLICIES = ("risk-maps", "risk-maps-shadowing")


def _out_folder(text: str) -> Path:
    """``--out``'s type: a folder name that is not empty (``Path("")`` would be ``.``)."""
    if not text.strip():
        raise argparse.ArgumentTypeError(
            f"{text!r} is an empty folder name; give a folder, e.g. --out results"
        )
    return Path(text)


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """Parse and check the command line; exit with status 2 and a message when it is bad.

    Besides the syntax it checks, before any episode runs, that ``--out`` is writable, empty
    (unless ``--overwrite``) and not locked by another evaluation
    (:func:`policies.evaluation.report.check_out`), that every ``sb3:RUN_DIR`` holds a
    finished run (:func:`policies.sb3.check_run`) whose ``model.zip`` loads without running
    pickled code (or ``--trust-run``, :func:`policies.sb3.check_model_file`) and that every
    policy and scenario exists.

    Args:
        argv: The arguments (default: ``sys.argv[1:]``).

    Returns:
        The namespace, with ``scenarios`` filled in with the default scenarios of the chosen
        environments when not given.
    """
    parser = argparse.ArgumentParser(
        description=__doc__.splitlines()[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--envs",
        nargs="+",
        choices=sorted(SCENARIOS),
        default=list(DEFAULT_ENVS),
        help="environments (default: intersection following; dense: the dense intersection,"
        " rs_gym/intersection-dense-v0, whose scenarios are the ego routes)",
    )
    parser.add_argument(
        "--scenarios",
        nargs="+",
        default=None,
        help="scenarios (default: the paper's scenarios of the chosen environments, all but"
        " the crowded ones); valid: "
        + ", ".join(f"{env}: {'/'.join(names)}" for env, names in SCENARIOS.items()),
    )
    parser.add_argument(
        "--policies",
        nargs="+",
        default=list(DEFAULT_POLICIES),
        help=f"policies: {', '.join(POLICIES)}, sb3:RUN_DIR (default: %(default)s)",
    )
    parser.add_argument("--episodes", type=int, default=1, help="episodes per scenario and policy")
    parser.add_argument("--seed", type=int, default=0, help="seed of the first episode")
    parser.add_argument(
        "--randomize", action="store_true", help="perturb starts and speeds (from the seed)"
    )
    parser.add_argument(
        "--others-yield",
        action="store_true",
        help="scripted agents react to the ego too (default: they ignore it)",
    )
    parser.add_argument(
        "--out",
        type=_out_folder,
        default=Path("results"),
        help="output folder; it must be empty (or new) unless --overwrite is given",
    )
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace the results in a non-empty --out: the new files are written first, then"
        " the old outputs that the new run did not rewrite (stale figures, videos) are removed;"
        " other files there are left alone",
    )
    parser.add_argument(
        "--trust-run",
        action="store_true",
        help="trust the sb3:RUN_DIR folders: load pickled content of their model.zip that"
        " cannot be rebuilt from the run's settings (it runs as code; default: refused)",
    )
    parser.add_argument("--video", action="store_true", help="write a GIF per episode")
    parser.add_argument(
        "--workers",
        type=int,
        default=None,
        help="parallel episode processes of --backend local (default: 1)",
    )
    parser.add_argument(
        "--backend",
        choices=BACKENDS,
        default="local",
        help="local: --workers processes on this machine; ray: one Ray task per episode, on a"
        ' local Ray instance or the cluster of --ray-address (pip install -e ".[ray]")'
        " (default: %(default)s)",
    )
    parser.add_argument(
        "--ray-address",
        default=None,
        metavar="ADDR",
        help="with --backend ray: the cluster to run on (auto, HOST:6379, ray://HOST:10001;"
        " default: a new local Ray instance, or RAY_ADDRESS if set)",
    )
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error("--episodes must be >= 1")
    if args.backend == "ray":
        if args.workers is not None:
            parser.error(
                "--workers is for --backend local; with --backend ray every CPU of the Ray"
                " instance or cluster runs episodes"
            )
        from policies.evaluation.ray_backend import check_address, require_ray

        try:
            require_ray()
        except ModuleNotFoundError as exc:
            parser.error(f"--backend ray: {exc}")
        if args.ray_address is not None:
            try:
                check_address(args.ray_address)
            except ValueError as exc:
                parser.error(str(exc))
    elif args.ray_address is not None:
        parser.error("--ray-address needs --backend ray")
    if args.workers is None:
        args.workers = 1
    if args.workers < 1:
        parser.error("--workers must be >= 1")
    if args.seed < 0:
        parser.error(f"--seed must be >= 0 (a reset seed), got {args.seed}")
    try:
        check_out(args.out, overwrite=args.overwrite)
    except ValueError as exc:
        parser.error(str(exc))
    for name in args.policies:
        if name.startswith(SB3_PREFIX):
            from policies.sb3.run import check_model_file, check_run

            try:
                check_model_file(check_run(Path(name[len(SB3_PREFIX) :])), trust=args.trust_run)
            except (FileNotFoundError, ValueError) as exc:
                parser.error(f"{name}: {exc}")
        elif name not in POLICIES:
            parser.error(
                f"unknown policy {name!r}; valid: {', '.join(POLICIES)}, or {SB3_PREFIX}RUN_DIR"
            )
    valid = {s for env in args.envs for s in SCENARIOS[env]}
    for name in args.scenarios or ():
        if name not in valid:
            parser.error(f"unknown scenario {name!r} for {args.envs}; valid: {sorted(valid)}")
    if args.scenarios is None:
        args.scenarios = [s for env in args.envs for s in DEFAULT_SCENARIOS[env]]
    return args


def episode_specs(args: argparse.Namespace) -> list[EpisodeSpec]:
    """Return every episode of the run, in a fixed order.

    Args:
        args: :func:`parse_args` output.

    Returns:
        One spec per env, scenario, policy and seed (``args.seed`` onwards), in that nesting.
    """
    return [
        EpisodeSpec(env, scenario, policy, args.seed + k, args.randomize, args.others_yield)
        for env in args.envs
        for scenario in SCENARIOS[env]
        if args.scenarios is None or scenario in args.scenarios
        for policy in args.policies
        for k in range(args.episodes)
    ]


INTERRUPTS = (signal.SIGINT, signal.SIGTERM)  # stop the run, keep the finished episodes
#: The values of ``--backend``: a process pool on this machine, or Ray tasks.
BACKENDS = ("local", "ray")


Outcome = tuple[dict, EpisodeRecord | None, list[dict]]


def _outcome(
    spec: EpisodeSpec, keep: bool, video: bool, trust_run: bool = False
) -> tuple[Outcome, list | None]:
    """Run one episode: its metrics row, its record (if ``keep``), its false filters, frames."""
    frames: list | None = [] if video else None
    record = run_episode(spec, frames=frames, trust_run=trust_run)
    row = {
        "env": spec.env,
        "scenario": spec.scenario,
        "policy": spec.policy,
        "seed": spec.seed,
        "randomize": spec.randomize,
        "others_yield": spec.others_yield_to_ego,
        **record.metrics().as_dict(),
    }
    found = false_filters(record)
    row["false_filters"] = len(found)
    audit = [
        {key: row[key] for key in ("env", "scenario", "policy", "seed")} | dataclasses.asdict(f)
        for f in found
    ]
    return (row, record if keep else None, audit), frames


def _gif_name(spec: EpisodeSpec) -> str:
    policy = re.sub(r"[^A-Za-z0-9_.-]+", "_", spec.policy)  # sb3:runs/x -> sb3_runs_x
    return f"{spec.env}__{spec.scenario}__{policy}__{spec.seed}.gif"


Job = tuple[EpisodeSpec, bool, Path | None, bool]  # spec, keep its record, video dir, trust


def _write_gif(path: Path, data: bytes) -> None:
    def write(handle: IO[Any]) -> None:
        handle.write(data)

    atomic_write(path, write, binary=True)


def _run(job: Job) -> Outcome:
    """One episode of ``--backend local`` (in a worker process): the GIF is written there."""
    spec, keep, video_dir, trust_run = job
    outcome, frames = _outcome(spec, keep, video_dir is not None, trust_run)
    if frames and video_dir is not None:  # frames is None without a video_dir
        _write_gif(video_dir / _gif_name(spec), _gif_bytes(frames))
    return outcome


def _run_ray(job: tuple[EpisodeSpec, bool, bool, bool]) -> tuple[Outcome, bytes | None]:
    """One episode of ``--backend ray`` (a Ray task): the GIF comes back to the driver.

    The task may run on another node of a cluster, so it writes nothing itself (so it can be
    retried: an episode is a pure function of its spec).
    """
    spec, keep, video, trust_run = job
    outcome, frames = _outcome(spec, keep, video, trust_run)
    return outcome, _gif_bytes(frames) if frames else None


def _gif_bytes(frames: list, fps: int = 10) -> bytes:
    import io

    from PIL import Image

    images = [Image.fromarray(frame) for frame in frames]
    buffer = io.BytesIO()
    images[0].save(
        buffer,
        format="GIF",
        save_all=True,
        append_images=images[1:],
        duration=1000 // fps,
        loop=0,
    )
    return buffer.getvalue()


class Interrupted(Exception):
    """Raised in the main process by SIGINT or SIGTERM: stop, keep what is done.

    Attributes:
        signum: The signal.
        again: A second signal that came while the run was stopping, or None.
    """

    def __init__(self, signum: int, again: int | None = None) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum
        self.again = again


class StopNow(BaseException):
    """Raised by a signal while the results are written: stop at once (:func:`main`).

    A BaseException, as KeyboardInterrupt is, so that no ``except Exception`` of a library
    swallows it; the files are written through temporary files, so none is left truncated.
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _raise_interrupted(signum: int, frame: object) -> None:
    raise Interrupted(signum)


def _raise_stop_now(signum: int, frame: object) -> None:
    raise StopNow(signum)


def _ignore_interrupts() -> None:
    """Worker initializer: the main process alone handles Ctrl-C and SIGTERM."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


@dataclass
class RunResult:
    """What :func:`run` produced: every finished episode, in job order.

    Attributes:
        rows: One metrics row per finished episode.
        figures: The records of each scenario's first episode, by policy.
        audit: Every false filter (:func:`policies.evaluation.audit.false_filters`), rows of
            :data:`policies.evaluation.report.AUDIT_FIELDS`.
        planned: The number of episodes the run was to have.
        interrupted: The signal that stopped the run early, or None.
        videos: The GIFs written (``--video``).
        lost: ``--backend ray``: why Ray stopped giving results (the cluster is gone), or
            None; the episodes finished before are kept.
        again: A second SIGINT/SIGTERM that came while the run was stopping (a user or a
            scheduler insisting): :func:`main` then stops without writing the summaries, the
            finished episodes staying in ``episodes.partial.csv``; None otherwise.
        failed: The write that stopped the run (e.g. a GIF or ``episodes.partial.csv`` on a
            full disk), or None; the episodes finished before are kept.
    """

    rows: list[dict] = field(default_factory=list)
    figures: dict[tuple[str, str], dict] = field(default_factory=dict)
    audit: list[dict] = field(default_factory=list)
    planned: int = 0
    interrupted: int | None = None
    videos: list[Path] = field(default_factory=list)
    lost: str | None = None
    again: int | None = None
    failed: OSError | None = None


class _Writer:
    """Appends finished episodes to ``episodes.partial.csv`` and to a :class:`RunResult`.

    The file is opened with the first finished episode: a run stopped before leaves the
    folder as it was (an old ``episodes.csv`` is never touched here; :func:`main` replaces
    it through a temporary file at the end).
    """

    def __init__(self, path: Path, result: RunResult, specs: Sequence[EpisodeSpec]) -> None:
        self.path = path
        self.handle: TextIO | None = None
        self.result = result
        self.specs = specs
        self.writer: csv.DictWriter | None = None

    def close(self) -> None:
        """Close the file (if an episode opened it)."""
        if self.handle is not None:
            self.handle.close()

    def add(self, index: int, outcome: Outcome) -> None:
        """Write the outcome of job ``index`` (a row of the partial file, flushed at once)."""
        row, record, found = outcome
        spec = self.specs[index]
        if self.writer is None or self.handle is None:
            self.handle = open(self.path, "w", newline="")
            self.writer = csv.DictWriter(self.handle, fieldnames=list(row))
            self.writer.writeheader()
        self.result.rows.append(row)  # kept for the final files even if this write fails
        self.result.audit.extend(found)
        if record is not None:
            self.result.figures.setdefault((spec.env, spec.scenario), {})[spec.policy] = record
        self.writer.writerow(row)
        self.handle.flush()


def _run_on_ray(
    args: argparse.Namespace,
    jobs: Sequence[Job],
    writer: _Writer,
    bar: tqdm,
) -> None:
    """Run the jobs as Ray tasks; write them in job order as the finished ones allow.

    On an interruption every finished episode is kept: those after a gap (a task still
    running) are written after the others, still in job order.
    """
    from policies.evaluation import ray_backend

    finished: dict[int, tuple[Outcome, bytes | None]] = {}
    written = 0

    def flush(upto: int | None) -> None:
        nonlocal written
        for k in sorted(finished):
            if upto is not None and k != written:
                break
            outcome, gif = finished.pop(k)
            video_dir = jobs[k][2]
            if gif is not None and video_dir is not None:
                _write_gif(video_dir / _gif_name(jobs[k][0]), gif)
                writer.result.videos.append(video_dir / _gif_name(jobs[k][0]))
            writer.add(k, outcome)
            written = k + 1

    # The signals set a flag that the task loop checks: raised inside Ray's wait, the
    # exception would come out as a SystemError.
    seen: list[int] = []

    def record(signum: int, frame: object) -> None:
        seen.append(signum)

    for sig in INTERRUPTS:
        signal.signal(sig, record)
    ray_jobs = [(spec, keep, video_dir is not None, trust) for spec, keep, video_dir, trust in jobs]
    try:
        with ray_backend.connect(getattr(args, "ray_address", None)) as resources:
            for sig in INTERRUPTS:  # ray.init installs a SIGTERM handler of its own
                signal.signal(sig, record)
            bar.set_postfix_str(f"ray, {resources.get('CPU', 0):g} CPUs")
            tasks = ray_backend.as_completed(_run_ray, ray_jobs, stop=lambda: bool(seen))
            with contextlib.closing(tasks) as outcomes:
                for k, outcome in outcomes:
                    finished[k] = outcome
                    bar.update()
                    flush(upto=written)
    finally:
        flush(upto=None)
    if seen:
        raise Interrupted(seen[0], seen[1] if len(seen) > 1 else None)


def run(args: argparse.Namespace, specs: Sequence[EpisodeSpec] | None = None) -> RunResult:
    """Run every episode (in parallel with ``--workers`` or ``--backend ray``).

    The results equal the serial run's. Each finished episode's row is appended to
    ``<out>/episodes.partial.csv`` at once (in job order), so a killed run keeps every
    episode finished; an old ``episodes.csv`` is left as it is (:func:`main` replaces it,
    through a temporary file, and removes the partial file). SIGINT (Ctrl-C) and SIGTERM
    stop the run within a few seconds (the workers are terminated, the Ray tasks
    cancelled) and return what is done, with :attr:`RunResult.interrupted` set; a second
    signal while it stops is recorded (:attr:`RunResult.again`), not raised in the middle
    of the clean-up. A failed write (a full disk) stops the run the same way, with
    :attr:`RunResult.failed` set.

    Args:
        args: :func:`parse_args` output (``backend`` and ``ray_address`` may be missing:
            the local backend).
        specs: The episodes (default: :func:`episode_specs` of ``args``).

    Returns:
        The finished episodes' rows, figure records and false filters.
    """
    specs = episode_specs(args) if specs is None else list(specs)
    video_dir = args.out / "videos" if args.video else None
    if video_dir is not None:
        video_dir.mkdir(parents=True, exist_ok=True)
    trust = bool(getattr(args, "trust_run", False))
    jobs: list[Job] = [(spec, spec.seed == args.seed, video_dir, trust) for spec in specs]
    result = RunResult(planned=len(jobs))
    previous = {sig: signal.signal(sig, _raise_interrupted) for sig in INTERRUPTS}
    bar = tqdm(total=len(jobs), desc="episodes", unit="ep", file=sys.stderr)
    pool = None
    writer = _Writer(args.out / PARTIAL_EPISODES, result, specs)
    try:
        if getattr(args, "backend", "local") == "ray":
            from policies.evaluation.ray_backend import ClusterLost

            try:
                _run_on_ray(args, jobs, writer, bar)
            except ClusterLost as exc:
                result.lost = str(exc)
            return result
        outcomes: Iterator[Outcome]
        if args.workers == 1:
            outcomes = map(_run, jobs)
        else:
            pool = multiprocessing.get_context("spawn").Pool(
                args.workers, initializer=_ignore_interrupts
            )
            outcomes = pool.imap(_run, jobs)
        for k, outcome in enumerate(outcomes):
            writer.add(k, outcome)
            if video_dir is not None:
                result.videos.append(video_dir / _gif_name(specs[k]))
            bar.update()
    except Interrupted as stop:
        result.interrupted, result.again = stop.signum, stop.again
        _record_again(result)
        print(
            f"{signal.Signals(stop.signum).name}: stopping (a second signal stops at once,"
            " without the summaries)",
            file=sys.stderr,
        )
    except ConnectionError:  # --backend ray: no cluster; main says so
        raise
    except OSError as exc:  # a GIF or the partial file on a full disk (or a worker's write)
        _record_again(result)
        result.failed = exc
    finally:
        with contextlib.suppress(OSError):
            writer.close()
        if pool is not None:
            if result.interrupted is None and result.failed is None:
                pool.close()
            else:
                pool.terminate()
            pool.join()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        bar.close()
    return result


def _record_again(result: RunResult) -> None:
    """While the run stops: a further SIGINT/SIGTERM is recorded, not raised mid-clean-up."""

    def record(signum: int, frame: object) -> None:
        if result.again is None:
            result.again = signum

    for sig in INTERRUPTS:
        signal.signal(sig, record)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the evaluation and print the summary table (the ``rs-gym-evaluate`` entry point).

    The output folder is locked for the whole run (:func:`policies.evaluation.report.lock_out`:
    a second evaluation into it stops with an error). Nothing finished is lost: the outputs
    are written through temporary files, an old result is replaced only with
    ``--overwrite`` (and then only once the new files are complete), and a run stopped
    before any episode finished leaves the folder as it was.

    Args:
        argv: The arguments (default: ``sys.argv[1:]``).

    Returns:
        0; 1 when the Ray cluster was lost during the run (the finished episodes are
        written); 2 on bad input, a locked ``--out``, no Ray cluster or a failed write (a
        full disk: the message names the file and where the finished episodes are); or
        128 + the signal number when SIGINT (130) or SIGTERM (143) stopped the run (the
        episodes finished by then are summarized and written all the same). A second
        signal while the run stops, or a signal while the results are written, stops at
        once with 128 + its number: the finished episodes are then in
        ``episodes.partial.csv`` (or already in ``episodes.csv``), every file written is
        complete.
    """
    args = parse_args(argv)
    try:
        with lock_out(args.out):
            return _main_locked(args)
    except OutputLocked as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


def _main_locked(args: argparse.Namespace) -> int:
    """:func:`main` once the output folder is locked."""
    if not args.overwrite:
        try:  # the folder may have filled since parse_args looked (another run, just ended)
            check_out(args.out, overwrite=False, probe_lock=False)
        except ValueError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
    # Outside the episodes (run() handles them), a signal stops at once: files are atomic.
    previous = {sig: signal.signal(sig, _raise_stop_now) for sig in INTERRUPTS}
    result: RunResult | None = None
    try:
        result = run(args)
        return _report(args, result)
    except ConnectionError as exc:  # --backend ray: no cluster at --ray-address (or auto)
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except StopNow as stop:
        rows = len(result.rows) if result is not None else 0
        print(
            f"{stop}: stopped at once, before the results were all written;"
            f" {_kept(args.out, rows)}",
            file=sys.stderr,
        )
        return 128 + stop.signum
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _kept(out: Path, rows: int) -> str:
    """Where the finished episodes are, for the messages of a stopped or failed write."""
    partial = out / PARTIAL_EPISODES
    if partial.exists():
        return f"the {rows} finished episode(s) are in {partial}; every file there is whole"
    if (out / "episodes.csv").exists() and rows:
        return f"the {rows} finished episode(s) are in {out / 'episodes.csv'}"
    return f"no episode had finished; nothing written to {out}"


def _report(args: argparse.Namespace, result: RunResult) -> int:
    """Write the outputs of a finished (or stopped) run and print the tables."""
    if result.again is not None:
        first = signal.Signals(result.interrupted or result.again).name
        print(
            f"{signal.Signals(result.again).name} again while stopping after {first}: stopped"
            f" at once, without the summaries; {_kept(args.out, len(result.rows))}",
            file=sys.stderr,
        )
        return 128 + (result.interrupted or result.again)
    lost = (
        f"error: {result.lost}: stopped after {len(result.rows)} of {result.planned} episodes"
        if result.lost is not None
        else None
    )
    if result.failed is not None:
        lost = (
            f"error: --out {args.out}: a write failed ({_describe(result.failed)}): stopped"
            f" after {len(result.rows)} of {result.planned} episodes; free space and run again"
        )
    if not result.rows:
        old = " (its old results are unchanged)" if output_files(args.out) else ""
        if lost is not None:
            print(f"{lost}; nothing written to {args.out}{old}", file=sys.stderr)
            return 2 if result.failed is not None else 1
        print(f"interrupted before any episode finished; nothing written to {args.out}{old}")
        return 128 + (result.interrupted or 0)
    entries = summary_rows(result.rows)
    try:
        written = write_outputs(args.out, result.rows, entries, result.figures, result.audit)
    except OSError as exc:
        if lost is not None:
            print(lost, file=sys.stderr)
        print(
            f"error: --out {args.out}: cannot write the results ({_describe(exc)});"
            f" {_kept(args.out, len(result.rows))}; the summary is printed below; free space"
            " and run again",
            file=sys.stderr,
        )
        print(format_table(entries))
        return 2
    if args.overwrite:  # nothing stale is left: the old outputs this run did not rewrite
        clear_outputs(args.out, keep=[*written, *result.videos])
    print(format_table(entries))
    print()
    print(format_audit(result.rows, result.audit))
    print(
        f"\nwrote {args.out}/episodes.csv, summary.csv, summary.json, summary.md,"
        " false_filters.csv and figures"
    )
    if lost is not None:
        print(f"{lost}; the finished ones are summarized above and written", file=sys.stderr)
        return 2 if result.failed is not None else 1
    if result.interrupted is not None:
        name = signal.Signals(result.interrupted).name
        print(
            f"{name}: stopped after {len(result.rows)} of {result.planned} episodes; the"
            " finished ones are summarized above",
            file=sys.stderr,
        )
        return 128 + result.interrupted
    return 0


def _describe(exc: OSError) -> str:
    """An OSError on one line: its reason and file (``No space left on device: x.gif``)."""
    reason = exc.strerror or str(exc) or type(exc).__name__
    return f"{reason}: {exc.filename}" if exc.filename else reason

"""Write the manifest of the RL runs under a folder (``experiments/dense_v1/manifest.yml``).

One entry per run folder: its arm (``plain``, ``shadowing``, ``reach``, ``mask``:
:func:`policies.sb3.training.run_kind`), seed, folder (relative to the manifest), the
``train.py`` command that made it (rebuilt from ``args.yml``), the steps of its final model
(or, unfinished, of its latest checkpoint: ``python train.py --resume FOLDER`` continues it),
the commit it was started from (``versions.yml``; ``dirty`` if the tree had uncommitted
changes) and the library versions.

Run: ``python scripts/rl_manifest.py [experiments/dense_v1]``.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import yaml

from policies.sb3 import read_args
from policies.sb3.training import latest_model, run_kind, saved_timesteps


def command(args: dict[str, Any]) -> str:
    """The ``train.py`` command line of a run's arguments."""
    parts = ["python train.py", f"--env {args['env']}", f"--algo {args['algo']}"]
    parts.append(f"--extractor {args.get('extractor', 'mlp')}")
    if args.get("scenarios"):
        parts.append("--scenario " + " ".join(args["scenarios"]))
    if args.get("randomize"):
        parts.append("--randomize")
    if args.get("shadowing"):
        parts.append("--shadowing")
        if args.get("blank", "filtered") != "filtered":
            parts.append(f"--blank {args['blank']}")
    if not args.get("ego_hypotheses", True):
        parts.append("--no-ego-hypotheses")
    if args.get("env_options"):
        parts.append(
            "--env-options " + " ".join(f"{k}={v}" for k, v in args["env_options"].items())
        )
    if args.get("hp"):
        parts.append("--hp " + " ".join(f"{k}={v}" for k, v in args["hp"].items()))
    for key in ("timesteps", "seed", "eval_freq", "eval_episodes", "checkpoint_freq"):
        parts.append(f"--{key.replace('_', '-')} {args[key]}")
    parts.append(f"--torch-threads {args.get('torch_threads', 1)}")
    return " ".join(parts)


def entry(folder: Path, root: Path) -> dict[str, Any]:
    args = read_args(folder)
    versions = yaml.safe_load((folder / "versions.yml").read_text())
    final = folder / "model.zip"
    model = final if final.exists() else latest_model(folder)[0]
    return {
        "arm": run_kind(args),
        "seed": int(args["seed"]),
        "folder": str(folder.relative_to(root)),
        "finished": final.exists(),
        "steps": saved_timesteps(model) if model is not None else 0,
        "target_steps": int(args["timesteps"]),
        "command": command(args),
        "commit": str(versions.get("git_commit"))
        + (" (dirty)" if versions.get("git_dirty") else ""),
        "versions": {k: v for k, v in versions.items() if k not in ("git_commit", "git_dirty")},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("root", type=Path, nargs="?", default=Path("experiments/dense_v1"))
    args = parser.parse_args()
    runs = sorted(p for p in (args.root / "runs").iterdir() if (p / "args.yml").exists())
    entries = sorted((entry(p, args.root) for p in runs), key=lambda e: (e["arm"], e["seed"]))
    text = yaml.safe_dump({"runs": entries}, sort_keys=False, width=1000)
    tmp = args.root / "manifest.yml.tmp"
    tmp.write_text(text)
    tmp.replace(args.root / "manifest.yml")
    print(text)


if __name__ == "__main__":
    main()

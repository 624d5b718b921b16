"""Train a stable-baselines3 agent on an rs-gym env, with or without risk shadowing.

The command line is :func:`policies.sb3.cli.main` (also installed as ``rs-gym-train``);
``python train.py --help`` lists the options, examples and exit statuses.
"""

from policies.sb3.cli import main

if __name__ == "__main__":
    raise SystemExit(main())

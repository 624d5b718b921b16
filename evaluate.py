"""Evaluate policies on the rs-gym scenarios: comfort, jerk and safety (the paper's section IV).

A thin script: the command line is :mod:`policies.evaluation.cli` (also installed as the
``rs-gym-evaluate`` console script); ``python evaluate.py --help`` lists the options. The default
run (no arguments) is the paper's experiment, written to ``results/`` in the current directory.

Examples:
    python evaluate.py
    python evaluate.py --randomize --episodes 100 --workers 2 --out results/randomized
    python evaluate.py --policies risk-maps-paper risk-maps-shadowing-paper --out results/paper
"""

from policies.evaluation.cli import main

if __name__ == "__main__":
    raise SystemExit(main())

"""A small demo of risk shadowing on the paper's examples: ``python -m rs_gym.demo``.

Prints, for the introduction example (a car obstructed by a truck), the same scene with the
truck already past the car's road, and the two longitudinal following examples, which agents
are filtered and why.
"""

from __future__ import annotations

from rs_gym.examples import following_example, truck_example
from rs_gym.shadowing import risk_shadowing

__all__ = ["main"]


def main() -> None:
    """Run the filter on every example scene and print its explanation."""
    scenes = {
        "truck example (paper Fig. 1): the truck obstructs the fast car": truck_example(),
        "truck already past the car's road": truck_example(truck_passed=True),
        "longitudinal following, the middle car brakes strongly (2 m/s)": following_example(
            middle_speed=2.0
        ),
        "longitudinal following, similar speeds (12 m/s)": following_example(middle_speed=12.0),
    }
    for title, (ego, others) in scenes.items():
        result = risk_shadowing(ego, others)
        print(f"== {title}")
        print(f"   filtered: {', '.join(result.filtered) or '-'}")
        print(f"   relevant: {', '.join(result.relevant) or '-'}")
        for line in result.summary().splitlines():
            print(f"   {line}")
        print()


if __name__ == "__main__":
    main()

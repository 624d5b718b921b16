"""A small demo of risk shadowing on the paper's examples: ``python -m rs_gym.demo``.

Prints, for each of the paper's reachability examples (Fig. 7, :func:`rs_gym.examples.
paper_examples`: four filter and four non-filter examples, two of each longitudinal following)
and the turning scene, which agents are shadowed, out of reach or relevant, and why.
"""

from __future__ import annotations

from rs_gym.examples import paper_examples, turning_example
from rs_gym.shadowing import risk_shadowing

__all__ = ["main"]


def main() -> None:
    """Run the filter on every example scene and print its explanation."""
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


if __name__ == "__main__":
    main()

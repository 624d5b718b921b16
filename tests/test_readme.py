"""The README's Python snippets run as printed, and its links point at files that exist."""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_snippet_runs(index: int) -> None:
    namespace: dict[str, object] = {}
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*out of date.*")
        exec(compile(BLOCKS[index], f"README.md python block {index}", "exec"), namespace)


def test_the_filter_snippet_says_what_it_prints() -> None:
    namespace: dict[str, object] = {}
    exec(compile(BLOCKS[0], "README.md python block 0", "exec"), namespace)
    result = namespace["result"]
    assert result.filtered == ("front", "truck")  # type: ignore[attr-defined]
    assert dict(result.reason) == {  # type: ignore[attr-defined]
        "middle": "relevant",
        "front": "shadowed",
        "truck": "out_of_reach",
    }


def test_links_exist_and_stay_inside_the_repo() -> None:
    root = README.parent
    for target in re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", README.read_text()):
        if target.startswith("http"):
            continue
        path = (root / target).resolve()
        assert path.is_relative_to(root), target
        assert path.exists(), target


def test_the_readme_is_a_front_door() -> None:
    assert len(README.read_text().splitlines()) <= 250

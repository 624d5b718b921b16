"""Compiled (numba) kernels for the filter's small-scene hot paths; numpy stays the reference.

At a few agents the filter's arithmetic is microseconds, and what a call costs is the fixed
price of some hundred numpy calls on arrays of a few dozen numbers. These kernels do the same
closed-form steps in one compiled loop each:

- :func:`scene_entries`: the culling of :func:`rs_gym.encounter.collision_encounters`
  in a small scene (separating-axis gaps on every (pair, time) entry, the closed-form
  rectangle distances of the pairs that do not surely overlap, the first-vertex test of the
  ones that do) and the choice of the entries that shapely measures;
- :func:`rectangles_near`: rounds 2 and 3 of the overlap check
  (:func:`rs_gym.shadowing._areas_near`).

Exactness. The kernels only decide *which* distances shapely measures and which areas are
proven near or apart; every value a result holds still comes from shapely or from the same
numpy code, or is computed with the same operations (the poses: bit for bit). Their
closed-form gaps are the numpy formulas, operation for operation and without fast-math; they
differ from numpy's by a few ulps where the two round differently (at most 3.6e-15 m on
20,000 random rectangle pairs at 50 m coordinates), far inside the rounding allowance that
every decision already has (``slack`` = 1e-9 x (1 + the largest coordinate)).
``tests/test_fast_paths.py`` checks the results against the exhaustive shapely computation
with the kernels on and off, ``tests/test_kernels.py`` the two paths against each other.

The switch. numba is a dependency, but the numpy paths run without it: :data:`ENABLED` is
False where numba cannot be imported (not installed, or an install that does not match numpy:
then with a warning) or the environment variable ``RS_GYM_NUMBA`` is ``"0"``. Assigning
``rs_gym._kernels.ENABLED`` switches the paths at run time (the tests and benchmarks compare
both that way).

Loading. This module imports nothing heavy: numba and the kernels
(:mod:`rs_gym._kernels_numba`) are imported when :data:`ENABLED` or a kernel is first read,
i.e. at the first filter call, so ``import rs_gym`` does not pay numba's import (about 0.45 s).
The kernels are compiled on their first call and cached on disk (``cache=True``: in
``__pycache__`` next to the module, or numba's user cache where that is read-only, or
``NUMBA_CACHE_DIR``): about 11 s once per install, then under a second per process to load.
"""

from __future__ import annotations

import importlib.util
import os
import warnings
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # at run time, loaded by __getattr__ on first use
    from rs_gym._kernels_numba import (
        areas_near,
        closest_rows,
        entry_corners,
        fill_distances,
        first_points,
        poses,
        rectangles_near,
        scene_entries,
    )

__all__ = [
    "ENABLED",
    "areas_near",
    "closest_rows",
    "entry_corners",
    "fill_distances",
    "first_points",
    "poses",
    "rectangles_near",
    "scene_entries",
]

#: Whether the compiled kernels are used; resolved on first read (module docstring).
ENABLED: bool


def _load() -> bool:
    """Import the kernels; return whether they can be used (see the module docstring)."""
    if os.environ.get("RS_GYM_NUMBA", "1") == "0":
        return False
    try:
        import rs_gym._kernels_numba  # noqa: F401  (numba, and the kernels' definitions)
    except ImportError as exc:
        if importlib.util.find_spec("numba") is not None:
            warnings.warn(
                f"numba is installed but cannot be imported ({exc}); the filter runs its numpy"
                " paths (same results, slower). Reinstall numba to match numpy, or set"
                " RS_GYM_NUMBA=0 to silence this",
                RuntimeWarning,
                stacklevel=3,
            )
        return False
    return True


def __getattr__(name: str) -> Any:
    """Resolve :data:`ENABLED` and the kernels on first use, then keep them as attributes."""
    if name == "ENABLED":
        value: Any = _load()
    elif name in __all__:
        from rs_gym import _kernels_numba

        value = getattr(_kernels_numba, name)
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value
    return value

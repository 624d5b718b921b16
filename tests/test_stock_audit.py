"""The false-filter audit of stock highway-env envs (scripts/audit_stock.py)."""

from __future__ import annotations

import subprocess
import sys
from typing import Any

from highway_env.vehicle.behavior import IDMVehicle
from stock_audit_script import load

TIMING = ("filter_ms", "step_ms", "cpu_s")


def _outcome(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [{k: v for k, v in row.items() if k not in TIMING} for row in rows]


def test_a_run_does_not_depend_on_the_envs_run_before_it() -> None:
    audit = load()
    before = dict(audit.IDM_CLASS_DEFAULTS)
    fresh = audit.run("roundabout-v0", "idm", 1, 0, ["paper", "default"])["rows"]
    audit.run("intersection-v0", "idm", 1, 0, ["paper"])  # it sets IDMVehicle's constants
    assert {name: getattr(IDMVehicle, name) for name in before} == before
    again = audit.run("roundabout-v0", "idm", 1, 0, ["paper", "default"])["rows"]
    assert _outcome(again) == _outcome(fresh)
    assert [row["variant"] for row in fresh] == ["paper", "default"]


def test_the_idm_defaults_are_highway_envs_own() -> None:
    """The literals match a fresh highway-env (another process: this one's class may be changed)."""
    from envs.stock import IDM_COMFORT_ACC_MAX, STOCK_BEHAVIOUR

    code = (
        "from highway_env.vehicle.behavior import IDMVehicle as V;"
        "print(V.DISTANCE_WANTED, V.COMFORT_ACC_MAX, V.COMFORT_ACC_MIN)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    fresh = [float(x) for x in out.stdout.split()]
    defaults = load().IDM_CLASS_DEFAULTS
    assert [defaults[k] for k in ("DISTANCE_WANTED", "COMFORT_ACC_MAX", "COMFORT_ACC_MIN")] == fresh
    assert STOCK_BEHAVIOUR.speed_up == STOCK_BEHAVIOUR.pull_away == IDM_COMFORT_ACC_MAX == fresh[1]


def test_every_variant_is_a_filter_of_the_scene() -> None:
    audit = load()
    assert set(audit.FILTERS) == set(audit.VARIANTS)
    assert audit.NO_MARGIN.margin == 0.0 and audit.STOCK_CONFIG.margin > 0.0
    # the hypothesis variants isolate the hypotheses: no margin, lasting stops; "margin" adds
    # the margin, "default" (wrap's STOCK_CONFIG) expiring shadows on top
    assert not audit.NO_MARGIN.expiring_shadows and not audit.LASTING.expiring_shadows
    assert audit.LASTING.margin == audit.STOCK_CONFIG.margin
    assert audit.STOCK_CONFIG.expiring_shadows

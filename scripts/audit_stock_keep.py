r"""Audit the stock filter with the kept acceleration: scripts/audit_stock.py plus ``keep``.

``keep`` is the audit's ``both`` (lane-change hypotheses and
:data:`envs.stock.STOCK_BEHAVIOUR`, no footprint margin) with ``keep_acceleration=True``, so
that the ``Agent.acceleration`` the stock adapter now fills (highway-env's applied
acceleration) adds a hypothesis. Not shipped as a default; this measures what it would
change. The audit's own code runs unchanged; results go where ``--json`` / ``--out`` say
(keep them out of ``docs/audit/``, whose table is that script's).

Example:
    python scripts/audit_stock_keep.py --envs intersection-v0 --ego random idm --episodes 20 \\
        --variants both keep --json /tmp/audit_keep.json --out /tmp/audit_keep.md
"""

from __future__ import annotations

import dataclasses
import importlib.util
from pathlib import Path

from envs.stock import STOCK_BEHAVIOUR, STOCK_CONFIG
from rs_gym.multipath import risk_shadowing_hypotheses

AUDIT = Path(__file__).resolve().parent / "audit_stock.py"
KEEP = dataclasses.replace(
    STOCK_CONFIG,
    margin=0.0,  # as the audit's "both" (no margin, lasting stops)
    expiring_shadows=False,
    behaviour=dataclasses.replace(STOCK_BEHAVIOUR, keep_acceleration=True),
)

if __name__ == "__main__":
    spec = importlib.util.spec_from_file_location("audit_stock", AUDIT)
    assert spec is not None and spec.loader is not None
    audit = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(audit)
    audit.FILTERS["keep"] = lambda scene: risk_shadowing_hypotheses(*scene.hypotheses(), KEEP)
    audit.VARIANTS = (*audit.VARIANTS, "keep")
    audit.main()

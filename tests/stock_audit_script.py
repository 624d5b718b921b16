"""The stock false-filter audit script (scripts/audit_stock.py), loaded once for the tests."""

from __future__ import annotations

import importlib.util
import sys
from functools import cache
from pathlib import Path
from types import ModuleType

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "audit_stock.py"


@cache
def load() -> ModuleType:
    """Return ``scripts/audit_stock.py`` as a module (a script, not a package module)."""
    spec = importlib.util.spec_from_file_location("stock_audit", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["stock_audit"] = module
    spec.loader.exec_module(module)
    return module

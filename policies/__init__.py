"""Hand-written agents: Risk Maps with and without risk shadowing, simple references."""

from policies.base import EnvPolicy
from policies.reference import ConstantSpeedPolicy
from policies.risk_maps import RiskMapsPolicy

__all__ = ["ConstantSpeedPolicy", "EnvPolicy", "RiskMapsPolicy"]

"""Verification of plans in an independent physics engine (MuJoCo)."""

from hashi_plan.sim.scene import ServoModel
from hashi_plan.verify.simulate import Verification, VerifyOptions, verify_plan

__all__ = ["ServoModel", "Verification", "VerifyOptions", "verify_plan"]

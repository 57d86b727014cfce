"""hashi-plan: optimisation-based in-hand manipulation planning for the HASHI chopstick gripper."""

__version__ = "0.1.0"

from hashi_plan.errors import HashiPlanError, LimitError
from hashi_plan.robot.model import Robot, load_robot

__all__ = ["HashiPlanError", "LimitError", "Robot", "__version__", "load_robot"]

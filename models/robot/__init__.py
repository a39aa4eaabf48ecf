"""The T2 Snake-3 robot as a parametric design (Table I defaults)."""
from models.robot.design import RobotDesign

__all__ = ["RobotDesign"]

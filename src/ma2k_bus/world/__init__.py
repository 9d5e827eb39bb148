"""The world: obstacles, collision models, motion validation and scenario files."""

from ma2k_bus.world.collision import (DEFAULT_MOTION_RESOLUTION, CertifiedMotionValidator, CSpaceBoxes, MotionValidator,
                                      SampledMotionValidator, StateValidator, WholeArmModel,
                                      WristCentreModel)
from ma2k_bus.world.geometry import Box, World
from ma2k_bus.world.scenario import SHIPPED, Scenario, load_scenario, scenario_from_dict

__all__ = ["DEFAULT_MOTION_RESOLUTION", "SHIPPED", "Box", "CSpaceBoxes", "CertifiedMotionValidator", "MotionValidator",
           "SampledMotionValidator", "Scenario", "StateValidator", "WholeArmModel", "World", "WristCentreModel",
           "load_scenario", "scenario_from_dict"]

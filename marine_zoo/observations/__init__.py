"""Observation types. Importing this package registers every built-in type with the factory."""

from marine_zoo.observations import kinematics, lidar, pixels  # noqa: F401  (register their types)
from marine_zoo.observations.base import OBSERVATIONS, ObservationType, make_observation, register

__all__ = ["OBSERVATIONS", "ObservationType", "make_observation", "register"]

"""Observation types. Importing this package registers every built-in type with the factory."""

from marine_zoo.observations import kinematics, lidar  # noqa: F401  (register their types; pixels on first use)
from marine_zoo.observations.base import (
    OBSERVATIONS,
    ObservationType,
    make_observation,
    observation_names,
    register,
)

__all__ = ["OBSERVATIONS", "ObservationType", "make_observation", "observation_names", "register"]

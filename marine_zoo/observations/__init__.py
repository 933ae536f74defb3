"""Observation types. Importing this package registers every built-in type with the factory."""

from marine_zoo.observations import kinematics  # noqa: F401  (registers "kinematics")
from marine_zoo.observations.base import OBSERVATIONS, ObservationType, make_observation, register

__all__ = ["OBSERVATIONS", "ObservationType", "make_observation", "register"]

"""marine_zoo: PettingZoo ship collision-avoidance environments on pymunk physics.

>>> import marine_zoo
>>> env = marine_zoo.parallel_env(task="D")
>>> observations, infos = env.reset(seed=0)
"""

from marine_zoo.env import MarineZooEnv, env, parallel_env, raw_env
from marine_zoo.own_ship import OwnShipEnv, register_envs
from marine_zoo.spec import ACTIONS, BENCHMARK_TASKS, DYNAMICS, STRAIGHT_ACTION, TASKS, TaskSpec, get_task
from marine_zoo.vector import MarineZooVectorEnv, vector_env

__all__ = [
    "ACTIONS",
    "BENCHMARK_TASKS",
    "DYNAMICS",
    "STRAIGHT_ACTION",
    "TASKS",
    "MarineZooEnv",
    "MarineZooVectorEnv",
    "OwnShipEnv",
    "TaskSpec",
    "env",
    "get_task",
    "parallel_env",
    "raw_env",
    "vector_env",
]

register_envs()

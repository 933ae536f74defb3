"""marine_zoo: PettingZoo ship collision-avoidance environments on pymunk physics.

>>> import marine_zoo
>>> env = marine_zoo.parallel_env(task="D")
>>> observations, infos = env.reset(seed=0)

Importing the package registers the Gymnasium ids (their entry points are strings, so this loads no env)
and the task specs; the env classes and factories load their modules on first use (PEP 562), so that a
light module (`marine_zoo.validation`, `marine_zoo.fileio`) imported alone does not pull in pymunk,
PettingZoo and numba.
"""

import copyreg
import importlib
import sys
import types

import gymnasium as gym

from marine_zoo.lazy import lazy_names
from marine_zoo.spec import (
    ACTIONS,
    BATCHED_TASKS,
    BENCHMARK_TASKS,
    DYNAMICS,
    STRAIGHT_ACTION,
    TASKS,
    TaskSpec,
    get_task,
)

#: the public names loaded on first use, and the module of each
_LAZY = {
    "MarineZooEnv": "marine_zoo.env",
    "env": "marine_zoo.env",
    "parallel_env": "marine_zoo.env",
    "raw_env": "marine_zoo.env",
    "OwnShipEnv": "marine_zoo.own_ship",
    "MarineZooVectorEnv": "marine_zoo.vector",
    "vector_env": "marine_zoo.vector",
    "MixedVectorEnv": "marine_zoo.vector_mix",
    "mixed_vector_env": "marine_zoo.vector_mix",
}

__all__ = [
    "ACTIONS",
    "BATCHED_TASKS",
    "BENCHMARK_TASKS",
    "DYNAMICS",
    "STRAIGHT_ACTION",
    "TASKS",
    "MarineZooEnv",
    "MarineZooVectorEnv",
    "MixedVectorEnv",
    "OwnShipEnv",
    "TaskSpec",
    "env",
    "get_task",
    "mixed_vector_env",
    "parallel_env",
    "raw_env",
    "vector_env",
]


__getattr__, __dir__ = lazy_names(globals(), _LAZY)


class _Package(types.ModuleType):
    """This package's module type. The import system binds each submodule it loads as an attribute of its
    package, and the submodule `marine_zoo.env` has the name of the function `env`: whichever module loads
    it first, ``marine_zoo.env`` stays the function."""

    def __setattr__(self, name: str, value) -> None:
        if name in _LAZY and isinstance(value, types.ModuleType):
            return  # `__getattr__` gives the public name
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package
# A module is pickled by name; cloudpickle (Ray, RLlib env creators that name `marine_zoo`) finds the
# reducer of `types.ModuleType` by exact type, so this subclass names its own.
copyreg.pickle(_Package, lambda module: (importlib.import_module, (module.__name__,)))


def register_envs() -> None:
    """Register ``marine_zoo/Task{A..D}-v0``, ``marine_zoo/Task{A..D}Large-v0`` and the tasks kept apart
    from them (``marine_zoo/TaskImazu-v0``, ``marine_zoo/TaskEncounters-v0``, ``marine_zoo/TaskEmpty-v0``,
    ``marine_zoo/TaskCoast-v0``)
    with Gymnasium.

    Without Gymnasium's passive env checker (``disable_env_checker=True``; ``gymnasium.make(...,
    disable_env_checker=False)`` puts it back): in Gymnasium 1.4 a first ``reset`` that raises (a scenario
    refused for a bad value) leaves the checker holding no reset data, and the next successful ``step``
    fails inside it with ``TypeError: cannot unpack non-iterable NoneType object``. The env passes
    Gymnasium's full ``check_env`` (tests/test_own_ship_env.py)."""
    for name in (*TASKS, *BENCHMARK_TASKS):
        env_id = f"marine_zoo/Task{name}-v0"
        if env_id not in gym.registry:
            # `gymnasium.make_vec` builds the batched env of the tasks it runs (`BATCHED_TASKS`)
            vector = "marine_zoo.vector:MarineZooVectorEnv" if name in BATCHED_TASKS else None
            gym.register(env_id, entry_point="marine_zoo.own_ship:OwnShipEnv", vector_entry_point=vector,
                         kwargs={"task": name}, disable_env_checker=True)  # fmt: skip


register_envs()

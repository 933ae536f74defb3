"""agents: the paper's double + dueling DQN, belief-based transfer, and the evaluation protocol.

>>> from agents import DQNAgent, DQNConfig, evaluate
>>> agent = DQNAgent(env.observation_space, env.action_space, DQNConfig.cpu())
>>> agent.learn(env, total_steps=100_000)
>>> evaluate(agent, env, episodes=500).success_rate

PQN on the batched env (docs/agents.md, "PQN"; the same agent class, evaluated the same way):

>>> envs = marine_zoo.vector_env("D", num_envs=32, autoreset_mode="same_step")
>>> agent = DQNAgent(envs.single_observation_space, envs.single_action_space, DQNConfig.pqn())
>>> agent.learn(envs, total_steps=1_500_000)

Several ships learning together through the ParallelEnv (docs/multi-agent.md):

>>> from agents import learn_parallel, evaluate_multi
>>> par = marine_zoo.parallel_env(task="D", learning_targets=2, end_on_own_done=False)
>>> agent = DQNAgent(par.observation_space("own_ship"), par.action_space("own_ship"), DQNConfig.cpu())
>>> learner = learn_parallel(par, agent, total_steps=100_000, share="all")
>>> evaluate_multi(learner, par, episodes=500).all_ships_success
"""

from agents.config import DQNConfig
from agents.dqn import DQNAgent
from agents.evaluation import (
    EvaluationResult,
    MultiEvaluationResult,
    StopWhenMastered,
    evaluate,
    evaluate_multi,
    evaluate_multi_with_references,
    evaluate_with_references,
    format_multi_table,
    format_table,
)
from agents.multi import SHARE_MODES, ParallelLearner, learn_parallel
from agents.planner import PlannerPolicy
from agents.policies import RandomPolicy, StraightPolicy
from agents.schedule import BeliefSchedule
from agents.transfer import Expert, TransferConfig

__all__ = [
    "BeliefSchedule",
    "DQNAgent",
    "DQNConfig",
    "EvaluationResult",
    "Expert",
    "MultiEvaluationResult",
    "ParallelLearner",
    "PlannerPolicy",
    "RandomPolicy",
    "SHARE_MODES",
    "StopWhenMastered",
    "StraightPolicy",
    "TransferConfig",
    "evaluate",
    "evaluate_multi",
    "evaluate_multi_with_references",
    "evaluate_with_references",
    "format_multi_table",
    "format_table",
    "learn_parallel",
]

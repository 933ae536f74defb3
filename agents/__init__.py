"""agents: the paper's double + dueling DQN, belief-based transfer, and the evaluation protocol.

>>> from agents import DQNAgent, DQNConfig, evaluate
>>> agent = DQNAgent(env.observation_space, env.action_space, DQNConfig.cpu())
>>> agent.learn(env, total_steps=100_000)
>>> evaluate(agent, env, episodes=500).success_rate
"""

from agents.config import DQNConfig
from agents.dqn import DQNAgent
from agents.evaluation import (
    EvaluationResult,
    StopWhenMastered,
    evaluate,
    evaluate_with_references,
    format_table,
)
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
    "PlannerPolicy",
    "RandomPolicy",
    "StopWhenMastered",
    "StraightPolicy",
    "TransferConfig",
    "evaluate",
    "evaluate_with_references",
    "format_table",
]

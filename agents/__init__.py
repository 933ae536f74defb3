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

A policy shipped with the package (docs/zoo.md):

>>> from agents import pretrained
>>> pretrained("D").predict(obs, deterministic=True)

The public names load their modules on first use (PEP 562), so that a light module (`agents.schedule`,
which the curriculum manager reads Eq. 11's defaults from) imported alone does not pull in torch.
"""

from marine_zoo.lazy import lazy_names

#: the public names loaded on first use, and the module of each
_LAZY = {
    "BeliefSchedule": "agents.schedule",
    "DQNAgent": "agents.dqn",
    "DQNConfig": "agents.dqn_config",
    "EvaluationResult": "agents.evaluation",
    "Expert": "agents.transfer",
    "MultiEvaluationResult": "agents.multi_evaluation",
    "ParallelLearner": "agents.multi",
    "PlannerPolicy": "agents.planner",
    "RandomPolicy": "agents.policies",
    "SHARE_MODES": "agents.multi",
    "StopWhenMastered": "agents.probes",
    "StraightPolicy": "agents.policies",
    "TransferConfig": "agents.transfer",
    "evaluate": "agents.evaluation",
    "evaluate_multi": "agents.multi_evaluation",
    "evaluate_multi_with_references": "agents.multi_evaluation",
    "evaluate_with_references": "agents.evaluation",
    "format_multi_table": "agents.tables",
    "format_table": "agents.tables",
    "learn_parallel": "agents.multi",
    "pretrained": "agents.dqn",
}

__all__ = sorted(_LAZY)


__getattr__, __dir__ = lazy_names(globals(), _LAZY)

"""The `marine-zoo` subcommands, one module each (see `curriculum.cli`), and the argument types they share.

The types check a flag's value when it is parsed, with the project's messages, so that ``--seed -1``
fails as ``argument --seed: must be an int >= 0, got -1`` (exit status 2) before anything runs.
`checkpoint_argument` reads what every command that loads a trained policy is given: a checkpoint
file, a run directory, or ``zoo:NAME``, a policy shipped with the package (`agents.zoo`).

A flag that several commands take is defined once, by its ``add_*`` function here (``--task``, ``--obs``,
``--reward``, ``--device``, ``--threads``), so that it has one spelling and one set of choices everywhere;
a command gives only its default and help. A retired spelling (``--obs-type``) is kept by `add_flag` as a
hidden alias that stores into the same argument and prints one deprecation line on stderr.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import NamedTuple

# not `zoo`: importing the `zoo` command module binds that name in this package
from agents import zoo as model_zoo
from marine_zoo.validation import check_finite, check_int


def _arg_type(parse, check, *bounds, **options):
    """An argparse type: ``parse`` the text, then ``check`` it (argparse puts the flag's name first)."""

    def convert(text: str):
        try:
            value = parse(text)
        except ValueError:
            value = text  # not even a number: the check names it as given
        try:
            return check("", value, *bounds, **options)
        except ValueError as e:
            raise argparse.ArgumentTypeError(str(e).strip()) from None

    return convert


#: the largest learner seed: torch.manual_seed takes [0, 2**64 - 1]
SEED_MAX = 2**64 - 1


def _check_seed(name: str, value) -> int:
    check_int(name, value, 0)
    if value > SEED_MAX:
        raise ValueError(f"{name} must be an int in [0, 2**64 - 1], got {value!r}")
    return value


positive_int = _arg_type(int, check_int, 1)
#: a learner's seed (``--seed`` of train and curriculum run); an episode seed (evaluate, record) has no top
learner_seed = _arg_type(int, _check_seed)
non_negative_int = _arg_type(int, check_int, 0)
probability = _arg_type(float, check_finite, 0.0, 1.0)
positive_number = _arg_type(float, check_finite, 0.0, lo_open=True)
non_negative_number = _arg_type(float, check_finite, 0.0)
success_rate = _arg_type(float, check_finite, 0.0, 1.0, lo_open=True)


class DeprecatedFlag(argparse.Action):
    """A retired spelling of ``flag``, hidden from ``--help``: it stores its value into ``flag``'s
    argument, and the first time it is given prints ``PROG: warning: OLD is deprecated; use FLAG``."""

    def __init__(self, option_strings, dest, flag: str, **kwargs):
        super().__init__(option_strings, dest, **kwargs)
        self.flag = flag
        self.warned = False

    def __call__(self, parser, namespace, values, option_string=None):
        if not self.warned:
            self.warned = True
            print(f"{parser.prog}: warning: {option_string} is deprecated; use {self.flag}", file=sys.stderr)
        setattr(namespace, self.dest, values)


def add_flag(parser: argparse.ArgumentParser, flag: str, *, old: tuple[str, ...] = (), **kwargs):
    """``parser.add_argument(flag, **kwargs)``, and each spelling in ``old`` as a hidden `DeprecatedFlag`
    of it, with the same type and choices."""
    action = parser.add_argument(flag, **kwargs)
    for spelling in old:
        parser.add_argument(
            spelling, action=DeprecatedFlag, flag=flag, dest=action.dest, type=action.type,
            choices=action.choices, metavar=action.metavar, default=argparse.SUPPRESS, help=argparse.SUPPRESS,
        )  # fmt: skip
    return action


def add_task(parser: argparse.ArgumentParser, **kwargs):
    """``--task``: one of the tasks a policy is trained or evaluated on (`marine_zoo.spec.POLICY_TASKS`)."""
    from marine_zoo.spec import POLICY_TASKS

    return add_flag(parser, "--task", choices=POLICY_TASKS, **kwargs)


def add_obs(parser: argparse.ArgumentParser, **kwargs):
    """``--obs``: the observation type (``--obs-type``, deprecated, is the same argument)."""
    from marine_zoo.observations import observation_names

    return add_flag(parser, "--obs", old=("--obs-type",), choices=observation_names(), **kwargs)


def add_reward(parser: argparse.ArgumentParser, **kwargs):
    """``--reward``: the reward design (`marine_zoo.rewards.REWARDS`)."""
    from marine_zoo.rewards import REWARDS

    return add_flag(parser, "--reward", choices=tuple(REWARDS), **kwargs)


def add_device(parser: argparse.ArgumentParser):
    """``--device``: the torch device a policy runs on."""
    return add_flag(parser, "--device", default="auto", help="cpu, cuda or auto (default)")


def add_threads(parser: argparse.ArgumentParser, **kwargs):
    """``--threads``: how many CPU threads torch uses."""
    return add_flag(parser, "--threads", type=positive_int, **kwargs)


class Checkpoint(NamedTuple):
    """A resolved checkpoint argument: what `agents.DQNAgent.load` reads, and what it was trained on."""

    path: Path  #: a checkpoint file or run directory
    trained: dict  #: its ``task``, ``obs`` and ``reward`` as far as known (`curriculum.rundir.trained_on`)


def checkpoint_argument(text: str, what: str = "CHECKPOINT", others: tuple[str, ...] = ()) -> Checkpoint:
    """The checkpoint ``text`` names: ``zoo:NAME`` (a shipped policy, its task, obs and reward from the
    zoo's index), else an existing checkpoint file or run directory. Anything else raises a ValueError
    naming the argument ``what`` and what it may be: ``others`` (a command's own choices) first."""
    if text.startswith(model_zoo.PREFIX):
        name = text.removeprefix(model_zoo.PREFIX)
        return Checkpoint(model_zoo.weights(name), model_zoo.trained_on(name))
    path = Path(text)
    if not path.exists():
        choices = (*others, "an existing checkpoint file or run directory",
                   f"a shipped policy {model_zoo.PREFIX}NAME ({', '.join(model_zoo.names())})")  # fmt: skip
        raise ValueError(f"{what} {text!r} is neither " + ", nor ".join(choices))
    from curriculum.rundir import trained_on  # torch: not for the commands that load no policy

    return Checkpoint(path, trained_on(path))

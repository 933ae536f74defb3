"""Q-networks: a CNN for uint8 image stacks, an MLP for vectors, both with a dueling head.

The paper's CNN is "the same network as the original DQN paper", Mnih et al. (2013), "Playing Atari with
Deep Reinforcement Learning": conv 16 8x8 stride 4, conv 32 4x4 stride 2, fully connected 256, each with a
ReLU (``network="mnih2013"``, the default). The Nature DQN's (Mnih et al. 2015: conv 32 8x8/4, conv 64
4x4/2, conv 64 3x3/1, fc 512) is ``network="nature"``.

A network is a torso (its hidden layers) and a `DuelingHead`. A CNN's torso may end in an MLP
(``cnn_head_sizes``) between its fully connected layer and the head; the auxiliary head reads the fully
connected layer, before that MLP. ``QNetwork.layers()`` lists the layers
in forward order, the head counting as the last one; "copy expert, first n layers" copies exactly
the first n entries of that list.
"""

from __future__ import annotations

import numpy as np
import torch
from gymnasium import spaces
from torch import nn


class DuelingHead(nn.Module):
    """Q(s, a) = V(s) + A(s, a) - mean_a' A(s, a') (Wang et al. 2016, Eq. 9)."""

    def __init__(self, features: int, n_actions: int):
        super().__init__()
        self.value = nn.Linear(features, 1)
        self.advantage = nn.Linear(features, n_actions)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return aggregate_dueling(self.value(x), self.advantage(x))


def aggregate_dueling(value: torch.Tensor, advantage: torch.Tensor) -> torch.Tensor:
    """Mean-centred advantages on top of the state value: (B, 1) and (B, n) give (B, n)."""
    return value + advantage - advantage.mean(dim=1, keepdim=True)


#: how a CNN reads a uint8 pixel p, as (offset + p) * scale: "ink" (255 - p) / 255 (open water is 0) or
#: "raw" p / 255 (`agents.dqn_config.DQNConfig.pixel_input` says why ink is the default)
PIXEL_INPUTS = {"ink": (-255.0, -1.0 / 255.0), "raw": (0.0, 1.0 / 255.0)}


class QNetwork(nn.Module):
    """A torso and a dueling head; with ``aux_outputs`` also a linear head (``aux``) on the output of
    the torso's first ``aux_at`` modules (all of them by default), read by `forward_with_aux` only
    (`DQNConfig.aux_kinematics`: it learns to estimate the kinematics rows from the CNN's features, so
    acting never needs it)."""

    def __init__(
        self,
        torso: nn.Sequential,
        features: int,
        n_actions: int,
        pixel_input: str | None = None,
        aux_outputs: int = 0,
        aux_at: int | None = None,
        aux_features: int | None = None,
    ):
        super().__init__()
        self.torso = torso
        self.head = DuelingHead(features, n_actions)
        self.aux_at = len(torso) if aux_at is None else aux_at
        self.aux = nn.Linear(aux_features or features, aux_outputs) if aux_outputs else None
        # uint8 pixels are mapped to floats here, so that replay can keep them as bytes
        self.offset, self.scale = PIXEL_INPUTS[pixel_input] if pixel_input is not None else (0.0, None)

    def _input(self, obs: torch.Tensor) -> torch.Tensor:
        x = obs.float()
        if self.scale is not None:
            x = (x + self.offset) * self.scale
        return x

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.head(self.torso(self._input(obs)))

    def forward_with_aux(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The Q-values and the auxiliary head's outputs from one pass through the torso."""
        perceived = self.torso[: self.aux_at](self._input(obs))
        return self.head(self.torso[self.aux_at :](perceived)), self.aux(perceived)

    def layers(self) -> list[nn.Module]:
        """The parameterised layers in forward order; the dueling head is the last."""
        return [m for m in self.torso if isinstance(m, (nn.Linear, nn.Conv2d))] + [self.head]

    def norms(self) -> list[nn.Module | None]:
        """Per entry of `layers`, the LayerNorm (GroupNorm after a conv) right after it, else None."""
        out: list[nn.Module | None] = []
        for m in self.torso:
            if isinstance(m, (nn.Linear, nn.Conv2d)):
                out.append(None)
            elif isinstance(m, (nn.LayerNorm, nn.GroupNorm)):
                out[-1] = m
        return [*out, None]


#: image networks: their conv layers (filters, kernel, stride), their fully connected width, and the least
#: image side they take
CNNS = {
    "mnih2013": (((16, 8, 4), (32, 4, 2)), 256, 20),
    "nature": (((32, 8, 4), (64, 4, 2), (64, 3, 1)), 512, 36),
}


def build_q_network(
    observation_space: spaces.Space,
    n_actions: int,
    hidden_sizes: tuple[int, ...],
    layer_norm: bool = False,
    network: str = "mnih2013",
    pixel_input: str = "ink",
    aux_outputs: int = 0,
    cnn_head_sizes: tuple[int, ...] = (),
) -> QNetwork:
    """The ``network`` CNN (`CNNS`) for a uint8 (C, H, W) Box, an MLP with ``hidden_sizes`` for a 1-D Box.
    ``layer_norm`` puts a LayerNorm after each hidden layer (PQN's: it keeps TD learning stable without a
    target network; a conv layer's normalises over its channels and positions); `QNetwork.layers` still
    lists the Linear and Conv2d layers, so copy expert works across both. ``aux_outputs`` > 0 adds the
    auxiliary head of a CNN (`QNetwork`), on its fully connected layer; ``cnn_head_sizes`` are the hidden
    layers of an MLP between that layer and the dueling head (none: the paper's network)."""
    if not isinstance(observation_space, spaces.Box):
        raise ValueError(f"observation space must be a gymnasium Box, got {observation_space!r}")
    shape = observation_space.shape
    if observation_space.dtype == np.uint8 and len(shape) == 3:
        if network not in CNNS:
            raise ValueError(f"unknown network {network!r}; allowed: {sorted(CNNS)}")
        if pixel_input not in PIXEL_INPUTS:
            raise ValueError(f"unknown pixel_input {pixel_input!r}; allowed: {sorted(PIXEL_INPUTS)}")
        convs, width, least = CNNS[network]
        if min(shape[1:]) < least:
            raise ValueError(
                f"image observations must be at least {least} x {least} for the {network} CNN, got {shape}"
            )
        torso, channels = nn.Sequential(), shape[0]
        for filters, kernel, stride in convs:
            norm = [nn.GroupNorm(1, filters)] if layer_norm else []  # one group: LayerNorm over (C, H, W)
            torso.extend([nn.Conv2d(channels, filters, kernel_size=kernel, stride=stride), *norm, nn.ReLU()])
            channels = filters
        torso.append(nn.Flatten())
        with torch.no_grad():
            flat = torso(torch.zeros(1, *shape)).shape[1]
        torso.extend(_mlp(flat, (width,), layer_norm))
        aux_at, aux_features = len(torso), width
        torso.extend(_mlp(width, cnn_head_sizes, layer_norm))
        features = cnn_head_sizes[-1] if cnn_head_sizes else width
        return QNetwork(torso, features, n_actions, pixel_input, aux_outputs, aux_at, aux_features)
    for what, value in (("an auxiliary head", aux_outputs), ("cnn_head_sizes", cnn_head_sizes)):
        if value:
            raise ValueError(f"{what} is for a CNN reading pixels, not observation space {observation_space}")
    if len(shape) == 1:
        layers = _mlp(shape[0], hidden_sizes, layer_norm)
        return QNetwork(nn.Sequential(*layers), hidden_sizes[-1] if hidden_sizes else shape[0], n_actions)
    raise ValueError(
        f"observation space {observation_space} is not supported: "
        "allowed are a 1-D Box (vector, MLP) or a uint8 (C, H, W) Box (pixels, a CNN)"
    )


def _mlp(width: int, sizes: tuple[int, ...], layer_norm: bool) -> list[nn.Module]:
    """Linear layers of ``sizes`` from ``width`` inputs, each followed by its LayerNorm (``layer_norm``)
    and a ReLU."""
    layers: list[nn.Module] = []
    for h in sizes:
        layers += [nn.Linear(width, h), *([nn.LayerNorm(h)] if layer_norm else []), nn.ReLU()]
        width = h
    return layers


def q_network_for(config, observation_space: spaces.Space, n_actions: int) -> QNetwork:
    """`build_q_network` with a `agents.dqn_config.DQNConfig`'s fields (``aux_kinematics``: an auxiliary
    head as wide as the default kinematics rows, what a pixel batch's ``kinematics_view={}`` writes)."""
    aux = kinematics_view_space().shape[0] if config.aux_kinematics else 0
    return build_q_network(
        observation_space,
        n_actions,
        config.hidden_sizes,
        config.layer_norm,
        config.network,
        config.pixel_input,
        aux,
        config.cnn_head_sizes,
    )


def kinematics_view_space() -> spaces.Box:
    """The space of the default kinematics row (`marine_zoo.observations.kinematics`), what a pixel batch's
    ``kinematics_view={}`` writes."""
    from marine_zoo.observations.kinematics import KinematicsObservation

    return KinematicsObservation(1.0, 1.0).space


def copy_layers(source: QNetwork, target: QNetwork, n: int | None = None) -> None:
    """Copy the first ``n`` layers (all when None) of ``source`` into ``target``; the rest keep their init."""
    src, dst = source.layers(), target.layers()
    if len(src) != len(dst):
        raise ValueError(f"networks differ: source has {len(src)} layers, target {len(dst)}")
    n = len(src) if n is None else n
    if not 1 <= n <= len(src):
        raise ValueError(f"copy_layers must be in [1, {len(src)}] for this network, got {n!r}")
    for s, d in zip(src[:n], dst[:n], strict=True):
        d.load_state_dict(s.state_dict())
    # a layer's LayerNorm goes with it where both networks have one (a dqn expert has none to give)
    for s, d in zip(source.norms()[:n], target.norms()[:n], strict=True):
        if s is not None and d is not None:
            d.load_state_dict(s.state_dict())


def acting_q(nets, x: torch.Tensor) -> torch.Tensor:
    """The Q-values a policy acts on: its one network's, or with two learners (``double="two_networks"``:
    each network learns and the pair acts on the sum) the sum of both."""
    q = nets[0](x)
    for net in nets[1:]:
        q = q + net(x)
    return q


def double_dqn_target(
    rewards: torch.Tensor,
    terminated: torch.Tensor,
    gamma: float | torch.Tensor,
    q_next_select: torch.Tensor,
    q_next_evaluate: torch.Tensor,
) -> torch.Tensor:
    """y = r + gamma * (1 - terminated) * Q_eval(s', argmax_a Q_select(s', a)).

    ``gamma`` is one discount or one per sample (gamma^k for a k-step return, see `agents.replay`).

    The selecting net picks the next action and the other values it (double DQN). A terminated
    transition does not bootstrap; a truncated one does (its ``terminated`` is False).
    """
    best = q_next_select.argmax(dim=1, keepdim=True)
    next_value = q_next_evaluate.gather(1, best).squeeze(1)
    return rewards + gamma * (1.0 - terminated.float()) * next_value

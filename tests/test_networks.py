"""Q-networks: the dueling aggregation, double-DQN targets, the CNN's scaling, layer copies."""

import numpy as np
import pytest
import torch
from gymnasium import spaces

from agents.networks import DuelingHead, aggregate_dueling, build_q_network, copy_layers, double_dqn_target

PIXELS = spaces.Box(0, 255, (4, 84, 84), np.uint8)
VECTOR = spaces.Box(-1.0, 1.0, (6,), np.float32)


def test_dueling_aggregation_is_value_plus_mean_centred_advantage():
    value = torch.tensor([[1.0], [-2.0]])
    advantage = torch.tensor([[1.0, 2.0, 3.0], [0.0, 0.0, 6.0]])
    q = aggregate_dueling(value, advantage)
    assert torch.equal(q, torch.tensor([[0.0, 1.0, 2.0], [-4.0, -4.0, 2.0]]))
    assert torch.allclose(q.mean(dim=1, keepdim=True), value)  # the mean Q is the state value


def test_dueling_head_uses_its_value_and_advantage_streams():
    head = DuelingHead(2, 3)
    with torch.no_grad():
        head.value.weight.copy_(torch.tensor([[1.0, 0.0]]))
        head.value.bias.zero_()
        head.advantage.weight.copy_(torch.tensor([[0.0, 1.0], [0.0, 2.0], [0.0, 3.0]]))
        head.advantage.bias.zero_()
    q = head(torch.tensor([[5.0, 1.0]]))  # V = 5, A = (1, 2, 3)
    assert torch.allclose(q, torch.tensor([[4.0, 5.0, 6.0]]))


def test_double_dqn_target_selects_with_one_net_and_values_with_the_other():
    rewards = torch.tensor([1.0, 1.0, -1.0])
    terminated = torch.tensor([False, False, True])
    select = torch.tensor([[0.0, 9.0], [5.0, 0.0], [0.0, 9.0]])  # picks a=1, a=0, a=1
    evaluate = torch.tensor([[10.0, 2.0], [3.0, 7.0], [100.0, 100.0]])
    y = double_dqn_target(rewards, terminated, 0.5, select, evaluate)
    # row 0: the evaluator's own max (10) is ignored, the selected action's value 2 is used
    assert torch.allclose(y, torch.tensor([1.0 + 0.5 * 2.0, 1.0 + 0.5 * 3.0, -1.0]))


@pytest.mark.parametrize("network", ["mnih2013", "nature"])
@pytest.mark.parametrize(("pixel_input", "floats"), [("ink", lambda x: (255.0 - x) / 255.0),
                                                     ("raw", lambda x: x / 255.0)])  # fmt: skip
def test_cnn_maps_uint8_inside_and_outputs_one_q_per_action(network, pixel_input, floats):
    net = build_q_network(PIXELS, 7, (64,), network=network, pixel_input=pixel_input)
    assert len(net.layers()) == {"mnih2013": 4, "nature": 5}[network]  # convs, fc, dueling head
    x = torch.randint(0, 256, (2, 4, 84, 84), dtype=torch.uint8)
    q = net(x)
    assert q.shape == (2, 7)
    assert torch.allclose(q, net.head(net.torso(floats(x.float()))), atol=1e-6)


def test_ink_reads_open_water_as_zero_and_a_config_without_the_field_as_raw():
    net = build_q_network(PIXELS, 7, (64,))  # the default: ink
    water = torch.full((1, 4, 84, 84), 255, dtype=torch.uint8)
    first = net.torso[0]  # with zero input a conv gives its bias everywhere
    assert torch.allclose(first((water.float() + net.offset) * net.scale), first.bias.view(1, -1, 1, 1))
    from agents.dqn_config import DQNConfig

    assert DQNConfig().pixel_input == "ink"
    assert DQNConfig.from_dict({k: v for k, v in DQNConfig().to_dict().items() if k != "pixel_input"}
                               ).pixel_input == "raw"  # fmt: skip
    with pytest.raises(ValueError, match="unknown DQNConfig.pixel_input .inverted.; allowed: .ink., .raw."):
        DQNConfig(pixel_input="inverted")


def test_the_papers_network_is_mnih_2013_and_the_nature_one_an_option():
    """Mnih et al. 2013: conv 16 8x8/4 (84 -> 20), conv 32 4x4/2 (20 -> 9), fc 256; the dueling head's
    value (256 + 1) and 7 advantages (256 x 7 + 7). Counted by hand from those shapes."""
    net = build_q_network(PIXELS, 7, (64,))
    shapes = [tuple(p.shape) for p in net.parameters()]
    assert shapes[:6] == [(16, 4, 8, 8), (16,), (32, 16, 4, 4), (32,), (256, 32 * 9 * 9), (256,)]
    hand = (4 * 16 * 64 + 16) + (16 * 32 * 16 + 32) + (2592 * 256 + 256) + (256 + 1) + (256 * 7 + 7)
    assert sum(p.numel() for p in net.parameters()) == hand == 678_200
    nature = build_q_network(PIXELS, 7, (64,), network="nature")
    hand = (4 * 32 * 64 + 32) + (32 * 64 * 16 + 64) + (64 * 64 * 9 + 64) + (3136 * 512 + 512) + 513 + 3591
    assert sum(p.numel() for p in nature.parameters()) == hand == 1_688_232
    from agents import DQNConfig

    assert DQNConfig.paper().network == "mnih2013"
    with pytest.raises(ValueError, match=r"DQNConfig.network must be one of|unknown DQNConfig.network"):
        DQNConfig.paper().replace(network="resnet")


def test_a_layer_normed_cnn_normalises_each_layer_and_copies_with_it():
    torch.manual_seed(0)
    source, target = (build_q_network(PIXELS, 7, (64,), layer_norm=True) for _ in range(2))
    assert [type(n).__name__ for n in source.norms()] == ["GroupNorm", "GroupNorm", "LayerNorm", "NoneType"]
    copy_layers(source, target)
    assert all(torch.equal(a, b) for a, b in zip(source.parameters(), target.parameters()))


def test_mlp_has_one_layer_per_hidden_size_plus_the_head():
    net = build_q_network(VECTOR, 7, (32, 16))
    assert [type(m).__name__ for m in net.layers()] == ["Linear", "Linear", "DuelingHead"]
    assert net(torch.zeros(3, 6)).shape == (3, 7)


@pytest.mark.parametrize(
    "space",
    [
        spaces.Discrete(3),
        spaces.Box(0.0, 1.0, (4, 84, 84), np.float32),
        spaces.Box(0, 255, (4, 8, 8), np.uint8),
    ],
)
def test_unsupported_observation_spaces_are_refused_clearly(space):
    with pytest.raises(ValueError, match="observation"):
        build_q_network(space, 7, (32,))


def test_copy_first_n_layers_copies_those_and_keeps_the_rest():
    torch.manual_seed(0)
    source, target = build_q_network(VECTOR, 7, (32, 32)), build_q_network(VECTOR, 7, (32, 32))
    copy_layers(source, target, 2)
    same = [all(torch.equal(a, b) for a, b in zip(s.parameters(), d.parameters()))
            for s, d in zip(source.layers(), target.layers())]  # fmt: skip
    assert same == [True, True, False]
    with pytest.raises(ValueError, match=r"copy_layers must be in \[1, 3\]"):
        copy_layers(source, target, 4)

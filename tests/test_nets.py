"""The A.1 networks: shapes, layer counts, and the twin stack equal to two critics."""
import torch
from torch import nn

from mbold import nets


def test_encoder_shapes_and_layers():
    enc = nets.encoder()
    convs = [m for m in enc if isinstance(m, nn.Conv2d)]
    assert [c.out_channels for c in convs] == [8, 16, 32, 64]
    assert all(c.kernel_size == (4, 4) and c.stride == (2, 2) for c in convs)
    assert sum(isinstance(m, nn.LeakyReLU) for m in enc) == 3
    assert sum(isinstance(m, nn.BatchNorm2d) for m in enc) == 2
    assert enc(torch.zeros(2, 6, 64, 64)).shape == (2, nets.FEATURES)


def test_critic_and_actor_shapes():
    x, a = torch.rand(5, 6, 64, 64), torch.rand(5, 4) * 2 - 1
    critic, actor = nets.Critic(), nets.Actor()
    assert sum(isinstance(m, nn.Linear) for m in critic.head_net) == 6
    assert sum(isinstance(m, nn.Linear) for m in actor.mlp) == 10
    assert critic(x, a).shape == (5,)
    out = actor(x)
    assert out.shape == (5, 4) and out.abs().max() <= 1


def test_twin_equals_two_separate_critics():
    torch.manual_seed(0)
    critics = [nets.Critic(), nets.Critic()]
    twin = nets.Twin()
    twin.load_critics(critics)
    x, a = torch.rand(16, 6, 64, 64), torch.rand(16, 4) * 2 - 1
    for mode in (True, False):
        for m in critics + [twin]:
            m.train(mode)
        assert torch.allclose(twin(x, a), torch.stack([c(x, a) for c in critics]), atol=1e-4)


def test_images_to_input():
    obs = torch.full((2, 64, 64, 3), 255, dtype=torch.uint8)
    x = nets.images_to_input(obs, torch.zeros_like(obs))
    assert x.shape == (2, 6, 64, 64) and x[:, :3].eq(1).all() and x[:, 3:].eq(0).all()

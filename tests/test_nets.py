"""The A.1 networks: shapes, layer counts, and the twin stack equal to two critics."""
import torch
from torch import nn

from mbold.learning import nets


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


def test_images_to_input_in_autocasts_dtype_and_symmetric_range():
    obs = torch.full((2, 64, 64, 3), 255, dtype=torch.uint8)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        x = nets.images_to_input(obs, torch.zeros_like(obs), scale="symmetric")
    assert x.dtype == torch.bfloat16 and x[:, :3].eq(1).all() and x[:, 3:].eq(-1).all()


def test_encode_first_gives_the_first_critics_value():
    torch.manual_seed(0)
    x, a = torch.rand(8, 6, 64, 64), torch.rand(8, 4) * 2 - 1
    for join in ("features", "fc1"):
        twin = nets.Twin(join=join).eval()
        assert torch.allclose(twin.head(twin.encode_first(x), a)[0], twin(x, a)[0], atol=1e-6)


def test_the_critics_output_layer_stays_float32_under_autocast():
    torch.manual_seed(0)
    twin = nets.Twin().eval()
    x, a = torch.rand(4, 6, 64, 64), torch.rand(4, 4) * 2 - 1
    with torch.autocast("cpu", dtype=torch.bfloat16):
        q = twin(x, a)
        hidden = twin.head_net[0](torch.cat([twin.encode(x), a.expand(2, *a.shape)], -1))
    assert q.dtype == torch.float32 and hidden.dtype == torch.bfloat16
    assert torch.allclose(q, twin(x, a), atol=0.1)  # bfloat16 hidden layers, float32 output

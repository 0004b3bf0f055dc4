import numpy as np
import pytest
import torch

from hredm.errors import ConfigError
from hredm.recognition.network import MODELS, Bottleneck, SqueezeExcite, build_model, se_resnet50


def test_table_1_shapes_and_parameter_count():
    model = se_resnet50().eval()
    x = torch.randn(2, 3, 64, 64)
    shapes = []
    out = model.stem(x)
    assert out.shape[-2:] == (32, 32)
    for stage in model.stages:
        out = stage(out)
        shapes.append(tuple(out.shape[1:]))
    assert shapes == [(128, 32, 32), (256, 16, 16), (512, 8, 8), (1024, 4, 4)]
    assert model(x).shape == (2, 5)
    assert [len(stage) for stage in model.stages] == [3, 4, 6, 3]
    assert sum(p.numel() for p in model.parameters()) == 6_554_365


def test_se_layers_follow_table_1():
    model = se_resnet50()
    fcs = [(m.fc1.in_features, m.fc1.out_features) for m in model.modules() if isinstance(m, SqueezeExcite)]
    assert fcs == [(128, 8)] * 3 + [(256, 16)] * 4 + [(512, 32)] * 6 + [(1024, 64)] * 3


def test_se_block_against_equations_2_to_4():
    torch.manual_seed(0)
    block = SqueezeExcite(32, reduction=16)
    u = torch.randn(2, 32, 5, 4)
    z = u.numpy().mean(axis=(2, 3))  # eq. (2)
    w1, b1 = block.fc1.weight.detach().numpy(), block.fc1.bias.detach().numpy()
    w2, b2 = block.fc2.weight.detach().numpy(), block.fc2.bias.detach().numpy()
    s = 1 / (1 + np.exp(-(np.maximum(z @ w1.T + b1, 0) @ w2.T + b2)))  # eq. (3)
    expected = u.numpy() * s[:, :, None, None]  # eq. (4)
    np.testing.assert_allclose(block(u).detach().numpy(), expected, rtol=1e-5, atol=1e-6)
    assert w1.shape == (2, 32) and w2.shape == (32, 2)


def test_attention_is_pluggable():
    plain = build_model("resnet50")
    assert not any(isinstance(m, SqueezeExcite) for m in plain.modules())
    block = Bottleneck(64, 16, stride=2, attention=None)
    assert block(torch.randn(1, 64, 8, 8)).shape == (1, 64, 4, 4)
    assert set(MODELS) >= {"se_resnet50", "resnet50", "se_resnet_small"}


def test_no_nan_and_every_parameter_gets_a_gradient():
    model = build_model("se_resnet_small")
    for module in model.modules():  # the zero-initialised BNs would otherwise block the SE gradients at step 0
        if isinstance(module, torch.nn.BatchNorm2d):
            torch.nn.init.ones_(module.weight)
    loss = torch.nn.functional.cross_entropy(model(torch.randn(4, 3, 64, 64)), torch.tensor([0, 1, 2, 3]))
    loss.backward()
    assert torch.isfinite(loss)
    for name, parameter in model.named_parameters():
        assert parameter.grad is not None and torch.isfinite(parameter.grad).all(), name
        assert parameter.grad.abs().sum() > 0, name


def test_unknown_model():
    with pytest.raises(ConfigError, match="unknown model 'vgg'"):
        build_model("vgg")

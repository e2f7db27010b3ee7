"""`TorchNormalStream` draws what torch.randn draws on a seeded torch.Generator: the noise the shipped
diffusion agents' published scores were computed with, reproduced without torch."""

from __future__ import annotations

import numpy as np
import pytest

from navsim_lite.inference.noise import TorchNormalStream, token_start_noise

torch = pytest.importorskip("torch")

# DiffE2E draws (8, 3) per sample, DiffusionDrive (20, 8, 2) (10 anchors: (10, 8, 2)); 16, 17 and 40 cover
# an exact block, one value past it, and a partial last block after two full ones.
SHAPES = [(8, 3), (20, 8, 2), (10, 8, 2), (16,), (17,), (40,), (4, 8, 3)]
SEEDS = [0, 1, 2**32 + 5, 2**63 - 1, 1234567890123]


@pytest.mark.parametrize("seed", SEEDS)
def test_successive_draws_equal_torch_randn_on_a_seeded_generator(seed):
    generator = torch.Generator().manual_seed(seed)
    stream = TorchNormalStream(seed)
    for shape in SHAPES + SHAPES:  # twice: the streams must stay in step across draws
        expected = torch.randn(shape, generator=generator).numpy()
        drawn = stream.standard_normal(shape)
        assert drawn.shape == expected.shape and drawn.dtype == np.float32
        np.testing.assert_allclose(drawn, expected, rtol=0, atol=1e-6)


def test_another_seed_draws_other_noise_and_small_shapes_are_refused():
    assert not np.allclose(
        TorchNormalStream(1).standard_normal((8, 3)), TorchNormalStream(2).standard_normal((8, 3))
    )
    with pytest.raises(ValueError, match="at least 16"):
        TorchNormalStream(0).standard_normal((3, 5))


def test_token_start_noise_stacks_count_draws_per_token():
    noise = token_start_noise((3, (8, 3)), [7, 8])
    assert noise.shape == (2, 3, 8, 3)
    generator = torch.Generator().manual_seed(8)
    for k in range(3):
        np.testing.assert_allclose(noise[1, k], torch.randn((8, 3), generator=generator).numpy(), atol=1e-6)
    assert token_start_noise(None, [7, 8]) is None

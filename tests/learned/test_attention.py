"""The lean attention modules compute PyTorch's functions and load PyTorch's state dicts; the
DiffusionDrive BEV values computed on the 8×8 keys equal those computed on the upsampled map."""

from __future__ import annotations

import pytest

torch = pytest.importorskip("torch")

from torch import nn  # noqa: E402
from torch.nn import functional as F  # noqa: E402

from navsim_lite.agents.diffusiondrive.model import DiffusionDriveHead  # noqa: E402
from navsim_lite.agents.perception.attention import (  # noqa: E402
    DecoderLayer,
    MultiHeadAttention,
    TransformerDecoder,
)
from tests.learned.test_diffusiondrive import tiny_config  # noqa: E402

torch.set_num_threads(1)


@pytest.mark.parametrize("cross", [False, True])
def test_attention_matches_torch_multihead_attention_with_its_weights(cross):
    torch.manual_seed(0)
    reference = nn.MultiheadAttention(16, 4, batch_first=True)
    lean = MultiHeadAttention(16, 4)
    lean.load_state_dict(reference.state_dict())
    query, memory = torch.randn(3, 5, 16), torch.randn(3, 7, 16)
    key_value = memory if cross else query
    expected = reference(query, key_value, key_value, need_weights=False)[0]
    actual = lean(query, memory if cross else None)
    torch.testing.assert_close(actual, expected, atol=1e-6, rtol=1e-5)


@pytest.mark.parametrize("norm_first", [False, True])
def test_decoder_matches_torch_transformer_decoder_and_loads_its_checkpoint(norm_first):
    torch.manual_seed(1)
    layer = nn.TransformerDecoderLayer(16, 2, 32, dropout=0.0, batch_first=True, norm_first=norm_first)
    reference = nn.TransformerDecoder(layer, 2, norm=nn.LayerNorm(16)).eval()
    lean = TransformerDecoder(lambda: DecoderLayer(16, 2, 32, norm_first), 2, norm=nn.LayerNorm(16))
    lean.load_state_dict(reference.state_dict())  # strict: every parameter name matches
    queries, memory = torch.randn(2, 6, 16), torch.randn(2, 9, 16)
    torch.testing.assert_close(lean(queries, memory), reference(queries, memory), atol=1e-6, rtol=1e-5)


def test_decoder_layers_start_from_independent_weights():
    decoder = TransformerDecoder(lambda: DecoderLayer(16, 2, 32, norm_first=True), 2)
    first, second = (layer.self_attn.in_proj_weight for layer in decoder.layers)
    assert not torch.equal(first, second)


def test_bev_values_equal_projecting_the_upsampled_keys():
    """The head projects the 8×8 keys before upsampling; the original projects the upsampled map."""
    torch.manual_seed(2)
    config = tiny_config()
    head = DiffusionDriveHead(config)
    d_model, channels = config.perception.d_model, config.perception.topdown_channels
    perception = {
        "bev_tokens": torch.randn(2, 64, d_model),
        "bev_map": torch.randn(2, d_model, 8, 8),
        "bev_topdown": torch.randn(2, channels, 32, 32),
    }
    keys = perception["bev_tokens"].transpose(1, 2).unflatten(-1, (8, 8))
    keys = F.interpolate(keys, size=(32, 32), mode="bilinear", align_corners=False)
    bev = head.bev_projection(torch.cat([keys, perception["bev_topdown"]], dim=1).permute(0, 2, 3, 1))
    expected = [layer.bev_attention.values(bev) for layer in head.layers]
    for actual, wanted in zip(head.bev_values(perception), expected, strict=True):
        torch.testing.assert_close(actual, wanted, atol=1e-5, rtol=1e-5)

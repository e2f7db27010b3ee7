"""The shared protocol: AdamW, per-step warm-up over the first epoch, cosine to the final rate."""

from __future__ import annotations

import io
import math

import pytest
import torch
from torch import nn

from navsim_lite.agent import Agent
from navsim_lite.training.protocol import PROTOCOL, TrainingSchedule, build_optimizer, learning_rate_at


def _rates(schedule: TrainingSchedule) -> list[float]:
    """The learning rate of every optimiser step of a run, as the loop steps the scheduler."""
    layer = nn.Linear(2, 1)
    optimizer, scheduler = build_optimizer(layer.parameters(), schedule)
    rates = []
    for _ in range(schedule.total_steps):
        rates.append(optimizer.param_groups[0]["lr"])
        layer(torch.ones(1, 2)).sum().backward()
        optimizer.step()
        scheduler.step()
    return rates


def test_learning_rate_warms_up_over_the_first_epoch_then_decays_by_cosine_to_the_final_rate():
    schedule = TrainingSchedule(epochs=4, steps_per_epoch=5)
    rates = _rates(schedule)
    assert rates == pytest.approx([learning_rate_at(s, schedule) for s in range(20)], rel=1e-12)
    assert rates[:5] == pytest.approx([PROTOCOL.learning_rate * k / 5 for k in range(1, 6)], rel=1e-12)
    decay = rates[4:]
    assert all(a > b for a, b in zip(decay, decay[1:], strict=False))  # strictly down after the warm-up
    assert rates[-1] == pytest.approx(PROTOCOL.final_learning_rate, rel=1e-9)  # the last step's rate
    middle = 4 + (20 - 5) / 2  # halfway through the cosine: halfway between the rates
    assert learning_rate_at(middle, schedule) == pytest.approx((1e-3 + 1e-5) / 2, rel=1e-12)
    assert learning_rate_at(10**6, schedule) == pytest.approx(PROTOCOL.final_learning_rate)


def test_a_one_epoch_run_only_warms_up():
    rates = _rates(TrainingSchedule(epochs=1, steps_per_epoch=4))
    assert rates == pytest.approx([2.5e-4, 5e-4, 7.5e-4, 1e-3])
    assert math.isfinite(learning_rate_at(4, TrainingSchedule(1, 4)))  # the scheduler's step after the last


def test_adamw_carries_the_protocol_weight_decay_and_states_load_weights_only():
    layer = nn.Linear(3, 2)
    schedule = TrainingSchedule(3, 2)
    optimizer, scheduler = build_optimizer(layer.parameters(), schedule)
    assert isinstance(optimizer, torch.optim.AdamW)
    assert optimizer.param_groups[0]["weight_decay"] == PROTOCOL.weight_decay == 1e-4
    for _ in range(3):
        layer(torch.ones(1, 3)).sum().backward()
        optimizer.step()
        scheduler.step()
    buffer = io.BytesIO()
    torch.save({"optimizer": optimizer.state_dict(), "scheduler": scheduler.state_dict()}, buffer)
    buffer.seek(0)
    states = torch.load(buffer, weights_only=True)
    again, again_scheduler = build_optimizer(nn.Linear(3, 2).parameters(), schedule)
    again.load_state_dict(states["optimizer"])
    again_scheduler.load_state_dict(states["scheduler"])
    assert again.param_groups[0]["lr"] == optimizer.param_groups[0]["lr"] == learning_rate_at(3, schedule)
    again_scheduler.step()
    assert again.param_groups[0]["lr"] == pytest.approx(learning_rate_at(4, schedule), rel=1e-12)


def test_frozen_parameters_are_left_alone_by_weight_decay():
    model = nn.Sequential(nn.Linear(4, 4), nn.Linear(4, 1))
    optimizer, _ = build_optimizer(model.parameters(), TrainingSchedule(2, 2))
    model(torch.ones(2, 4)).sum().backward()
    optimizer.step()
    model[0].requires_grad_(False)  # DiffE2E's stage 2 freezes the trunk
    frozen = [p.detach().clone() for p in model[0].parameters()]
    head = [p.detach().clone() for p in model[1].parameters()]
    for _ in range(3):
        optimizer.zero_grad(set_to_none=True)
        model(torch.ones(2, 4)).sum().backward()
        optimizer.step()
    assert all(torch.equal(a, b) for a, b in zip(frozen, model[0].parameters(), strict=True))
    assert not any(torch.equal(a, b) for a, b in zip(head, model[1].parameters(), strict=True))


def test_the_protocol_is_every_learned_agents_default():
    class Learned(Agent):
        name = "learned"

        def __init__(self, config=None):
            super().__init__(config)
            self.model = nn.Linear(2, 2)

    optimizer, scheduler = Learned().optimizers(TrainingSchedule(2, 3))
    assert isinstance(optimizer, torch.optim.AdamW) and optimizer.param_groups[0]["lr"] == pytest.approx(
        1e-3 / 3
    )
    assert isinstance(scheduler, torch.optim.lr_scheduler.LambdaLR)
    with pytest.raises(NotImplementedError):
        Agent().optimizers(TrainingSchedule(1, 1))

"""train.png draws the agent's name and its loss-term names as they are (user strings, not mathtext)."""

from __future__ import annotations

from navsim_lite.training.plots import write_training_plot


def test_a_malformed_formula_in_the_names_is_drawn_not_parsed(tmp_path):
    epochs = [
        {"epoch": e, "train_loss": {"a$x^$b": 1.0 / (e + 1)}, "val": {"loss": {"a$x^$b": 0.5}, "pdms": 0.5}}
        for e in range(2)
    ]
    path = tmp_path / "train.png"
    write_training_plot(path, epochs, "agent $x^$ (seed 0)")  # matplotlib's mathtext raises on `$x^$`
    assert path.read_bytes().startswith(b"\x89PNG")

"""train.png draws the agent's name and its loss-term names as they are (user strings, not mathtext)."""

from __future__ import annotations

from navsim_lite.training.plots import training_figure, write_training_plot


def test_a_malformed_formula_in_the_names_is_drawn_not_parsed(tmp_path):
    epochs = [
        {"epoch": e, "train_loss": {"a$x^$b": 1.0 / (e + 1)}, "val": {"loss": {"a$x^$b": 0.5}, "pdms": 0.5}}
        for e in range(2)
    ]
    path = tmp_path / "train.png"
    write_training_plot(path, epochs, "agent $x^$ (seed 0)")  # matplotlib's mathtext raises on `$x^$`
    assert path.read_bytes().startswith(b"\x89PNG")


def test_a_log_loss_axis_labels_its_ticks_with_plain_numbers():
    """Loss terms of different magnitudes go on a log axis; its default labels are mathtext, which the
    literal drawing shows as raw `$\\mathdefault{10^{1}}$`."""
    epochs = [{"epoch": e, "train_loss": {"loss": 100.0 / (e + 1), "small": 0.5}} for e in range(3)]
    losses = training_figure(epochs, "agent").axes[0]
    assert losses.get_yscale() == "log"
    labels = [label.get_text() for label in losses.get_yticklabels() if label.get_text()]
    assert labels and not any("$" in label for label in labels), labels

"""``navsim-lite export``: a shipped agent's torch network as the ONNX model that eval runs."""

from __future__ import annotations

from pathlib import Path

import typer

from navsim_lite.cli.app import app


@app.command("export")
def export_command(
    agent: str = typer.Option(..., "--agent", help="agent name, or package.module:ClassName"),
    checkpoint: Path = typer.Option(
        None, "--checkpoint", help="weights to export (default: the agent's shipped checkpoint.pt)"
    ),
    out: Path = typer.Option(
        None, "--out", help="ONNX file (default: model.onnx beside the agent's module, what eval loads)"
    ),
    overrides: list[str] = typer.Option(None, "--set", help="agent config override key=value (repeatable)"),
    scenes: Path = typer.Option(
        None, "--scenes", help="scenes of the check tokens (default: the bundled mini scenes)"
    ),
    split: str = typer.Option(None, "--split", help="split of --scenes to take the check tokens from"),
    tokens: int = typer.Option(8, "--tokens", min=1, help="tokens on which ONNX and torch plans must agree"),
) -> None:
    """Export the plan graph of a learned agent to ONNX and check it: on the first --tokens tokens, ONNX
    Runtime's plans (and mode scores) must equal torch's to 1e-4, with each token's eval seed; nothing is
    written otherwise. Needs the learning extra (torch, onnx, onnxscript)."""
    from navsim_lite.agent import token_seed
    from navsim_lite.errors import InputError
    from navsim_lite.evaluation.sources import SceneDirSource
    from navsim_lite.inference.shipped import ShippedModelAgent
    from navsim_lite.registry import AgentSpec, parse_overrides
    from navsim_lite.training.validation import EVAL_SEED

    pairs = (*parse_overrides(overrides or []), ("runtime", "torch"))  # the torch network is what is exported
    built = AgentSpec(agent, pairs).build(initialize=False)
    if not isinstance(built, ShippedModelAgent):
        raise InputError(
            f"--agent {agent}: only agents with a shipped torch network (ShippedModelAgent) export"
        )
    try:
        from navsim_lite.inference.export import export_agent
    except ModuleNotFoundError as error:
        raise InputError(f"export needs {error.name} (pip install 'navsim-lite[learning]')") from None
    weights = checkpoint if checkpoint is not None else built.shipped_checkpoint()
    built.initialize(weights)
    # without --scenes, the bundled mini logs: 8 tokens need no generation of the canonical split
    source = SceneDirSource(scenes, split if scenes is not None or split is not None else "mini")
    chosen = source.tokens()[:tokens]
    inputs = [source.scene(token).agent_input(built.sensors) for token in chosen]
    seeds = [token_seed(EVAL_SEED, token) for token in chosen]
    target = out if out is not None else built.shipped_onnx()
    typer.echo(f"exporting {built.name} from {weights} (tracing takes a few minutes) ...")
    report = export_agent(built, target, inputs, seeds, weights)
    typer.echo(
        f"{report.path}: {report.path.stat().st_size / 1e6:.1f} MB; ONNX Runtime equals torch to "
        f"{report.max_deviation:.1e} on {report.tokens} tokens; {report.seconds:.0f} s"
    )

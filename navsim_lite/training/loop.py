"""``navsim-lite train``: the training loop over an agent's training hooks, under the shared protocol.

One run writes into its folder, after every epoch:

- ``last.pt``: the agent's checkpoint payload plus everything resuming needs (optimizer, scheduler,
  epoch, best val PDMS, the run's configuration, the per-epoch history, torch's RNG state);
- ``best.pt``: the agent's payload at the epoch with the best val PDMS so far (the last epoch when the
  run has no val split); copied to ``checkpoint.pt``, the weights that ship, when the run ends;
- ``train.json``: configuration, seeds, code version, the train split's fingerprint, per-epoch losses,
  val PDMS / L2 / loss, learning rate, timings, parameter count; ``train.png``: the curves (redrawn at
  most every `PLOT_INTERVAL_S`, and at the end).

Files are replaced atomically and hold only tensors and plain values (``torch.load(weights_only=True)``).
A run depends only on its seed: the model is initialised under ``torch.manual_seed(seed)``, epoch ``e``
visits the samples in a permutation drawn from (seed, e), and each sample's training noise comes from a
generator seeded by (seed, e, its index), so ``--resume`` after a kill continues bit-identically and two
runs with one seed give the same checkpoint on one machine.
"""

from __future__ import annotations

import io
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from navsim_lite.errors import InputError
from navsim_lite.io.atomic import atomic_write
from navsim_lite.io.fingerprint import split_fingerprint
from navsim_lite.registry import AgentSpec, config_to_dict
from navsim_lite.training import distributed
from navsim_lite.training.dataset import (
    SplitData,
    epoch_order,
    load_split,
    sample_generators,
    train_subset,
)
from navsim_lite.training.protocol import PROTOCOL, TrainingSchedule
from navsim_lite.training.provenance import code_version
from navsim_lite.training.validation import DEFAULT_VAL_TOKENS, Validator, validation_tokens

LAST_FILE = "last.pt"
BEST_FILE = "best.pt"
CHECKPOINT_FILE = "checkpoint.pt"
LOG_FILE = "train.json"
PLOT_FILE = "train.png"
# Drawing the curves takes about 0.3 s: after an epoch they are redrawn only when the last drawing is at
# least this old (every epoch of a real run), and always at the end.
PLOT_INTERVAL_S = 10.0


@dataclass(frozen=True)
class TrainingConfig:
    agent: AgentSpec  # its checkpoint, if any, is where a fresh run starts (fine-tuning)
    source: Any  # the train split's SceneSource
    out_dir: Path
    val_source: Any | None = None  # the val split's SceneSource; None trains without validation
    epochs: int = 10
    seed: int = 0
    train_fraction: float = 1.0
    batch_size: int = PROTOCOL.batch_size  # the global batch, whatever the number of ranks
    val_tokens: int = DEFAULT_VAL_TOKENS  # size of the fixed val subset; 0 = the whole val split
    feature_cache: Path | None = None  # default: the feature cache's own default folder
    metric_cache: Path | None = None  # default: the evaluation runner's ($NAVSIM_LITE_CACHE/metric_cache)
    profile: str = "navsim-v1.1"
    resume: bool = False
    threads: int = 1
    progress: bool = True


def train(config: TrainingConfig) -> dict[str, Any]:
    """Train (or resume) a run; returns the content of its ``train.json``."""
    if config.epochs < 1:
        raise InputError(f"--epochs {config.epochs}: expected >= 1")
    if config.batch_size < 1:
        raise InputError(f"--batch-size {config.batch_size}: expected >= 1")
    world = distributed.join_world()
    try:
        return _Run(config, world).run()
    finally:
        distributed.leave_world(world)


class _Run:
    def __init__(self, config: TrainingConfig, world: distributed.World):
        import torch

        self.config, self.world = config, world
        self.out = Path(config.out_dir)
        self.started = time.perf_counter()
        self.plotted = (0, -math.inf)  # (epochs drawn in train.png, when)
        torch.set_num_threads(config.threads)
        torch.manual_seed(config.seed)  # model initialisation
        self.agent = config.agent.build(initialize=False)
        if not self.agent.trainable:
            raise InputError(f"--agent {config.agent.agent}: agent {self.agent.name!r} has no model to train")
        for source in (config.source, config.val_source):
            if source is not None and not hasattr(source, "log_path"):
                raise InputError(
                    f"{type(source).__name__}: training reads features through the feature cache, which "
                    "keys them by log file; use a scene folder (SceneDirSource)"
                )
        self.resumed = self._resume_state()
        tokens = train_subset(config.source.tokens(), config.train_fraction, config.seed)
        if not tokens:
            raise InputError(f"no training tokens in {config.source.describe()['scenes']}")
        val_tokens = None
        if config.val_source is not None:
            val_tokens = validation_tokens(config.val_source.tokens(), config.val_tokens)
            if not val_tokens:
                raise InputError(f"no validation tokens in {config.val_source.describe()['scenes']}")
        self.manifest = self._manifest(tokens, val_tokens)
        if self.resumed is not None:
            _check_same_run(self.out, self.resumed["training"]["config"], self.manifest)
        self.data = self._load(config.source, tokens, "features train", every_rank=True)
        self.validator = self._validator(val_tokens) if world.is_main and val_tokens else None
        self.setup_s = time.perf_counter() - self.started

    # --- set-up ---------------------------------------------------------------------------------------
    def _resume_state(self) -> dict[str, Any] | None:
        """The interrupted run's ``last.pt`` when resuming one; refuses to overwrite a run otherwise."""
        import torch

        last = self.out / LAST_FILE
        if last.is_file():
            if not self.config.resume:
                raise InputError(
                    f"--out {self.out}: already holds a run; pass --resume to continue it "
                    "or choose another folder"
                )
            try:
                return torch.load(last, map_location="cpu", weights_only=True)
            except Exception as error:
                raise InputError(f"--resume {last}: cannot be read ({error})") from None
        if self.out.is_dir() and any(self.out.iterdir()) and not self.config.resume:
            raise InputError(f"--out {self.out}: folder is not empty; choose another folder")
        return None

    def _load(self, source, tokens: list[str], description: str, every_rank: bool) -> SplitData:
        """The split's arrays; on every rank, rank 0 computes missing features first and the other ranks
        then only read them."""
        if every_rank and not self.world.is_main:
            distributed.barrier(self.world)
        with _progress(self.config.progress and self.world.is_main) as bar:
            task = bar.add_task(description, total=len(tokens)) if bar else None
            data = load_split(
                self.agent,
                source,
                tokens,
                self.config.feature_cache,
                (lambda: bar.advance(task)) if bar else None,
            )
        if every_rank and self.world.is_main:
            distributed.barrier(self.world)
        return data

    def _manifest(self, tokens: list[str], val_tokens: list[str] | None) -> dict[str, Any]:
        """What a resumed run must share with the run it continues (the number of ranks may differ)."""
        config = self.config
        train = {**config.source.describe(), "num_tokens": len(tokens)}
        val = None
        if val_tokens is not None:
            val = {
                **config.val_source.describe(),
                "subset_size": config.val_tokens,
                "num_tokens": len(val_tokens),
            }
            val["fingerprint"] = split_fingerprint(config.val_source, val_tokens)
        return {
            "agent": self.agent.name,
            "agent_config": config_to_dict(self.agent.config),
            "init_checkpoint": None if config.agent.checkpoint is None else str(config.agent.checkpoint),
            "epochs": config.epochs,
            "seed": config.seed,
            "batch_size": config.batch_size,
            "train_fraction": config.train_fraction,
            "train": {**train, "fingerprint": split_fingerprint(config.source, tokens)},
            "val": val,
            "protocol": asdict(PROTOCOL),
        }

    def _validator(self, tokens: list[str]) -> Validator:
        from navsim_lite.cache.metric_cache import MetricCache
        from navsim_lite.evaluation.scoring import default_cache_dir

        source = self.config.val_source
        data = self._load(source, tokens, "features val", every_rank=False)
        cache = MetricCache(self.config.metric_cache or default_cache_dir(), source, self.config.profile)
        interval_s = self.agent.trajectory_sampling.interval_s
        return Validator(data, source, cache, interval_s, self.config.batch_size)

    # --- the run --------------------------------------------------------------------------------------
    def run(self) -> dict[str, Any]:
        import torch

        config, agent = self.config, self.agent
        schedule = TrainingSchedule(config.epochs, math.ceil(len(self.data) / config.batch_size))
        if self.resumed is not None:
            agent.load_checkpoint(self.out / LAST_FILE)
        elif config.agent.checkpoint is not None:  # fine-tuning keeps the statistics of the given weights
            agent.load_checkpoint(Path(config.agent.checkpoint))
        elif hasattr(agent, "fit_data_statistics"):
            agent.fit_data_statistics(self.data.targets["trajectory"])
        optimizer, scheduler = _optimizers(agent.optimizers(schedule))
        history: list[dict[str, Any]] = []
        best: dict[str, Any] | None = None
        previous_s = 0.0
        if self.resumed is not None:
            state = self.resumed["training"]
            optimizer.load_state_dict(state["optimizer"])
            if scheduler is not None:
                scheduler.load_state_dict(state["scheduler"])
            torch.set_rng_state(state["torch_rng_state"])
            history, best, previous_s = state["history"], state["best"], state["elapsed_s"]
        self.code = code_version(type(agent)) if self.world.is_main else None
        parameters = list(agent.model.parameters())
        with _progress(config.progress and self.world.is_main, training=True) as bar:
            task = None
            if bar:
                done = len(history) * schedule.steps_per_epoch
                task = bar.add_task(
                    "training", total=schedule.total_steps, completed=done, rate="", losses=""
                )
            for epoch in range(len(history), config.epochs):
                record = self._epoch(epoch, schedule, optimizer, scheduler, parameters, bar, task)
                if self.world.is_main:
                    if self.validator is not None:
                        started = time.perf_counter()
                        record["val"] = self.validator(agent)
                        record["val_s"] = time.perf_counter() - started
                    history.append(record)
                    if best is None or _better(record, best):
                        best = {"epoch": epoch, "val": record.get("val")}
                        self._save(BEST_FILE, best)
                    elapsed = previous_s + time.perf_counter() - self.started
                    self._save_last(epoch, optimizer, scheduler, history, best, elapsed)
                    self._write_log(history, best, elapsed, finished=False)
                else:
                    history.append(record)
        if self.world.is_main:
            _copy_atomically(self.out / BEST_FILE, self.out / CHECKPOINT_FILE)
            log = self._write_log(
                history, best, previous_s + time.perf_counter() - self.started, finished=True
            )
        distributed.barrier(self.world)  # the other ranks exit only once rank 0 has written everything
        return log if self.world.is_main else {}

    def _epoch(self, epoch, schedule, optimizer, scheduler, parameters, bar, task) -> dict[str, Any]:
        import torch

        config, agent, world = self.config, self.agent, self.world
        agent.model.train()  # first: the hook may put frozen parts back in eval mode (DiffE2E's trunk)
        if hasattr(agent, "on_epoch_start"):
            agent.on_epoch_start(epoch, config.epochs)
        step_module = distributed.training_step_module(agent, world)
        order = epoch_order(config.seed, epoch, len(self.data))
        sums: dict[str, float] = {}
        local_seen = 0  # samples this rank trained on so far this epoch (for the bar's running means)
        grad_norms = []
        lr_start = optimizer.param_groups[0]["lr"]
        started = time.perf_counter()
        for step in range(schedule.steps_per_epoch):
            batch = order[step * config.batch_size : (step + 1) * config.batch_size]
            local, weight, count = distributed.local_share(batch, world)
            features, targets = self.data.batch(local)
            losses = step_module(features, targets, sample_generators(config.seed, epoch, local))
            if "loss" not in losses:
                raise InputError(f"agent {agent.name!r}: compute_loss returned no 'loss' entry")
            lr_end = optimizer.param_groups[0]["lr"]
            # None, not zero: frozen or unused parameters then have no gradient and AdamW (weight decay
            # included) leaves them alone
            optimizer.zero_grad(set_to_none=True)
            (losses["loss"] * weight).backward()
            grad_norms.append(float(torch.nn.utils.clip_grad_norm_(parameters, PROTOCOL.gradient_clip_norm)))
            optimizer.step()
            if scheduler is not None:
                scheduler.step()
            for key, value in losses.items():
                sums[key] = sums.get(key, 0.0) + float(value.detach()) * count
            local_seen += count
            if bar:
                seen = min((step + 1) * config.batch_size, len(self.data))
                bar.update(
                    task,
                    advance=1,
                    description=f"epoch {epoch + 1}/{config.epochs}",
                    rate=f"{seen / (time.perf_counter() - started):.0f} samples/s",
                    losses=" ".join(f"{k} {v / max(1, local_seen):.4f}" for k, v in sums.items()),
                )
        train_s = time.perf_counter() - started
        means = {key: total / len(self.data) for key, total in distributed.sum_across(world, sums).items()}
        return {
            "epoch": epoch,
            "train_loss": means,
            "grad_norm": float(np.mean(grad_norms)),  # before clipping, mean over the epoch's steps
            "lr_start": lr_start,
            "lr_end": lr_end,
            "train_s": train_s,
            "samples_per_s": len(self.data) / train_s,
        }

    # --- outputs --------------------------------------------------------------------------------------
    def _save(self, name: str, training: dict[str, Any]) -> None:
        payload = self.agent.checkpoint_payload()
        payload["training"] = {**training, "config": self.manifest}
        _save_torch(self.out / name, payload)

    def _save_last(self, epoch, optimizer, scheduler, history, best, elapsed_s) -> None:
        import torch

        self._save(
            LAST_FILE,
            {
                "epoch": epoch,
                "optimizer": optimizer.state_dict(),
                "scheduler": None if scheduler is None else scheduler.state_dict(),
                "torch_rng_state": torch.get_rng_state(),
                "history": history,
                "best": best,
                "elapsed_s": elapsed_s,
            },
        )

    def _write_log(self, history, best, elapsed_s: float, finished: bool) -> dict[str, Any]:
        from navsim_lite.evaluation import results
        from navsim_lite.training.plots import write_training_plot

        log = {
            **self.manifest,
            "code": self.code,
            "seeds": {
                "run": self.config.seed,
                "model_init": "torch.manual_seed(seed)",
                "data_order": "numpy permutation from SeedSequence([seed, 1, epoch])",
                "training_noise": "a torch.Generator per sample from SeedSequence([seed, 2, epoch, index])",
                "validation": "navsim_lite.agent.token_seed(0, token), as navsim-lite eval --seed 0",
            },
            "num_parameters": sum(p.numel() for p in self.agent.model.parameters()),
            "world_size": self.world.size,
            "threads": self.config.threads,
            "epochs_done": len(history),
            "finished": finished,
            "best": best,
            "history": history,
            "setup_s": self.setup_s,
            "total_s": elapsed_s,
            "files": {
                "last": str(self.out / LAST_FILE),
                "best": str(self.out / BEST_FILE),
                "checkpoint": str(self.out / CHECKPOINT_FILE) if finished else None,
            },
        }
        results.atomic_write_json(self.out / LOG_FILE, log)
        now = time.perf_counter()
        if len(history) != self.plotted[0] and (finished or now - self.plotted[1] >= PLOT_INTERVAL_S):
            write_training_plot(self.out / PLOT_FILE, history, f"{self.agent.name} (seed {self.config.seed})")
            self.plotted = (len(history), now)
        return log


def _better(record: dict[str, Any], best: dict[str, Any]) -> bool:
    """Higher val PDMS wins (the earlier epoch on a tie); without validation the latest epoch."""
    if record.get("val") is None or best.get("val") is None:
        return True
    return record["val"]["pdms"] > best["val"]["pdms"]


def _optimizers(spec) -> tuple[Any, Any]:
    """`Agent.optimizers`' result as ``(optimizer, scheduler or None)``."""
    return spec if isinstance(spec, tuple) else (spec, None)


def _check_same_run(out: Path, previous: dict[str, Any], current: dict[str, Any]) -> None:
    for key, value in current.items():
        if previous.get(key) != value:
            raise InputError(
                f"--resume {out}: {key} differs from the interrupted run "
                f"({_short(previous.get(key))} there, {_short(value)} now)"
            )


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) < 80 else text[:77] + "..."


def _save_torch(path: Path, payload: dict[str, Any]) -> None:
    import torch

    buffer = io.BytesIO()
    torch.save(payload, buffer)
    with atomic_write(path) as stream:
        stream.write(buffer.getvalue())


def _copy_atomically(source: Path, target: Path) -> None:
    with atomic_write(target) as stream:
        stream.write(source.read_bytes())


class _NoBar:
    def __enter__(self):
        return None

    def __exit__(self, *exc):
        return False


def _progress(enabled: bool, training: bool = False):
    """A rich progress bar (None when disabled); the training bar shows the loss terms, samples/s and ETA."""
    if not enabled:
        return _NoBar()
    from navsim_lite.progress import counting_progress

    return counting_progress(*(("{task.fields[rate]}", "{task.fields[losses]}") if training else ()))

"""A reusable mini-batch training loop with a validation split and automatic model selection.

``train_module(module, loss, data, options)`` splits the rows of ``data`` (a dict of tensors that
share their first dimension, one row per training unit) into a training and a validation part,
runs mini-batch Adam (halving the step size when the selection loss stalls), evaluates the
validation loss after every epoch, keeps the parameters of the best epoch, stops early when the
validation loss has not improved for ``patience`` epochs, and restores the best parameters at the
end. Ctrl-C stops training and also
keeps the best parameters so far (the result says it was interrupted).

Deterministic given ``options.seed``: the split and the batch order come from seeded generators,
and torch runs on one thread while training (restored afterwards), which also keeps it from
crowding a shared machine.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np
import torch
from tqdm.auto import tqdm

from .exceptions import InvalidData, InvalidOption

Batch = dict[str, torch.Tensor]
LossFunction = Callable[[Batch], "torch.Tensor | tuple[torch.Tensor, dict[str, torch.Tensor]]"]
"""Maps a mini-batch (rows of every tensor of ``data``) to a scalar loss, optionally with a dict of
named terms that are recorded in the history."""

AVERAGE_SPAN_SHARE = 0.05
"""Longest span 1 / (1 - decay) of the parameter average, as a share of the planned steps."""


@dataclass(frozen=True)
class TrainingOptions:
    """Settings of :func:`train_module`.

    Attributes:
        epochs: Maximum number of epochs.
        max_rows_per_epoch: An epoch visits at most this many training rows, a fresh random
            subset each epoch; ``None`` visits all of them.
        batch_size: Rows per mini-batch.
        learning_rate: Optimiser step size.
        validation_fraction: Share of the rows held out for model selection, in [0, 1). With 0
            the training loss selects the epoch.
        max_validation_rows: Hold out at most this many rows (``None``: no cap). On a large
            dataset a share of the rows is more than selection needs, and is evaluated every epoch.
        patience: Stop after this many epochs without a better validation loss; ``None`` never.
        lr_patience: Halve the learning rate after this many epochs without a better selection
            loss; ``None`` keeps it constant.
        average_decay: Keep an exponential moving average of the parameters, updated after
            every step with this decay in (0, 1) (torch's ``AveragedModel``); the average, not
            the last iterate, is validated and kept. The decay is lowered where needed so that
            the average spans at most ``AVERAGE_SPAN_SHARE`` of the planned steps (a short run
            would otherwise keep its initial weights in it). ``None`` keeps the iterate.
        seed: Seeds the split and the batch order.
        progress: Show a tqdm bar on stderr: steps done of those planned, the time left, and
            after each epoch its number, training loss and validation loss.
        description: Label of the progress bar.
    """

    epochs: int = 100
    max_rows_per_epoch: int | None = None
    batch_size: int = 128
    learning_rate: float = 1e-3
    validation_fraction: float = 0.15
    max_validation_rows: int | None = None
    patience: int | None = 10
    lr_patience: int | None = None
    average_decay: float | None = None
    seed: int = 0
    progress: bool = True
    description: str = "training"

    def __post_init__(self) -> None:
        if not (isinstance(self.epochs, int) and self.epochs >= 1):
            raise InvalidOption(f"epochs must be an integer >= 1, got {self.epochs!r}.")
        if self.max_rows_per_epoch is not None and not (
            isinstance(self.max_rows_per_epoch, int) and self.max_rows_per_epoch >= 1
        ):
            raise InvalidOption(f"max_rows_per_epoch must be an integer >= 1 or None, got {self.max_rows_per_epoch!r}.")
        if not (isinstance(self.batch_size, int) and self.batch_size >= 1):
            raise InvalidOption(f"batch_size must be an integer >= 1, got {self.batch_size!r}.")
        if not (self.learning_rate > 0 and math.isfinite(self.learning_rate)):
            raise InvalidOption(f"learning_rate must be > 0, got {self.learning_rate!r}.")
        if not 0 <= self.validation_fraction < 1:
            raise InvalidOption(f"validation_fraction must be in [0, 1), got {self.validation_fraction!r}.")
        cap = self.max_validation_rows
        if cap is not None and not (isinstance(cap, int) and cap >= 1):
            raise InvalidOption(f"max_validation_rows must be an integer >= 1 or None, got {cap!r}.")
        if self.patience is not None and not (isinstance(self.patience, int) and self.patience >= 1):
            raise InvalidOption(f"patience must be an integer >= 1 or None, got {self.patience!r}.")
        if self.lr_patience is not None and not (isinstance(self.lr_patience, int) and self.lr_patience >= 1):
            raise InvalidOption(f"lr_patience must be an integer >= 1 or None, got {self.lr_patience!r}.")
        decay = self.average_decay
        if decay is not None and not (isinstance(decay, float) and 0 < decay < 1):
            raise InvalidOption(f"average_decay must be a float in (0, 1) or None, got {decay!r}.")


@dataclass
class TrainingResult:
    """What :func:`train_module` did.

    Attributes:
        history: One dict per epoch: ``epoch``, ``train_loss``, ``validation_loss`` and the
            validation value of each named term (``validation_<term>``).
        best_epoch: The epoch (0-based) whose parameters were kept.
        best_loss: Its selection loss (validation, or training without a validation split).
        interrupted: Ctrl-C stopped training.
        stopped_early: The patience rule stopped training.
        seconds: Wall time [s].
    """

    history: list[dict[str, float]] = field(default_factory=list)
    best_epoch: int = -1
    best_loss: float = math.inf
    interrupted: bool = False
    stopped_early: bool = False
    seconds: float = 0.0


DEVICES = ("cpu", "cuda", "auto")
"""What ``device=`` accepts: ``"auto"`` is ``"cuda"`` where torch sees a GPU, else ``"cpu"``."""


def resolve_device(device: str) -> torch.device:
    """The torch device that ``device`` (one of :data:`DEVICES`) names on this machine.

    Raises:
        InvalidOption: ``device`` is not one of :data:`DEVICES`, or is ``"cuda"`` where torch sees no GPU.
    """
    if device not in DEVICES:
        raise InvalidOption(f"device must be one of {', '.join(DEVICES)}; got {device!r}.")
    if device == "auto":
        device = "cuda" if torch.cuda.is_available() else "cpu"
    if device == "cuda" and not torch.cuda.is_available():
        raise InvalidOption(
            "device='cuda' was asked for, but torch sees no CUDA GPU here (a CPU build of torch, or no "
            "driver). Use device='cpu', or 'auto' to take a GPU only where there is one."
        )
    return torch.device(device)


@contextlib.contextmanager
def single_thread() -> Iterator[None]:
    """Run torch on one thread inside the block (deterministic and polite on shared cores)."""
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


def split_rows(
    n_rows: int,
    validation_fraction: float,
    seed: int,
    max_validation_rows: int | None = None,
    groups: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Random disjoint training and validation row indices.

    Args:
        groups: The group of each row (a recorded demonstration), shape (N,) int, or ``None``. With
            at least :data:`MIN_VALIDATION_GROUPS` groups, whole groups are held out: rows of one
            demonstration are near-twins, and a held-out row whose twins are trained on says
            little about the model between the demonstrations.

    Returns:
        ``(train (N_train,), validation (N_val,))``; the validation part holds about
        ``validation_fraction`` of the rows, at most ``max_validation_rows`` (whole groups: until
        the next would pass it), and at least one row (one group) when ``validation_fraction`` > 0
        and at least one is left for training.
    """
    rng = np.random.default_rng(seed)
    n_validation = int(round(validation_fraction * n_rows))
    if max_validation_rows is not None:
        n_validation = min(n_validation, max_validation_rows)
    if groups is not None and len(np.unique(groups)) >= MIN_VALIDATION_GROUPS and validation_fraction > 0:
        labels = rng.permutation(np.unique(groups))
        sizes = np.array([np.count_nonzero(groups == label) for label in labels])
        n_groups = max(1, int(np.searchsorted(np.cumsum(sizes), n_validation, side="right")))
        held_out = np.isin(groups, labels[: min(n_groups, len(labels) - 1)])
        return np.flatnonzero(~held_out), np.flatnonzero(held_out)
    order = rng.permutation(n_rows)
    if validation_fraction > 0:
        n_validation = min(max(n_validation, 1), n_rows - 1)
    return np.sort(order[n_validation:]), np.sort(order[:n_validation])


MIN_VALIDATION_GROUPS = 3
""":func:`split_rows` holds out whole groups only when there are at least this many."""


def _evaluate(loss: LossFunction, data: Batch, rows: np.ndarray, batch_size: int) -> tuple[float, dict[str, float]]:
    total, terms, count = 0.0, {}, 0
    with torch.no_grad():
        for start in range(0, rows.size, batch_size):
            index = torch.from_numpy(rows[start : start + batch_size])
            value, parts = _call(loss, {name: tensor[index] for name, tensor in data.items()})
            total += float(value) * index.numel()
            for name, part in parts.items():
                terms[name] = terms.get(name, 0.0) + float(part) * index.numel()
            count += index.numel()
    return total / count, {name: value / count for name, value in terms.items()}


def _call(loss: LossFunction, batch: Batch) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    value = loss(batch)
    if isinstance(value, tuple):
        return value
    return value, {}


def _copy_state(module: torch.nn.Module) -> dict[str, torch.Tensor]:
    return {name: value.detach().clone() for name, value in module.state_dict().items()}


def train_module(
    module: torch.nn.Module,
    loss: LossFunction,
    data: Batch,
    options: TrainingOptions | None = None,
    groups: np.ndarray | None = None,
) -> TrainingResult:
    """Train ``module``'s parameters on ``loss`` and leave it at the best epoch's parameters.

    Args:
        module: The parameters to train (all of ``module.parameters()``).
        loss: See :data:`LossFunction`. The validation loss is computed under ``torch.no_grad``;
            a loss that needs autograd inside must enable it itself.
        data: Tensors with one row per training unit, all of the same length N (>= 2 with a
            validation split).
        options: Settings; ``None`` uses the defaults.
        groups: The recorded demonstration of each row, shape (N,) int, or ``None``: validation
            holds out whole demonstrations (see :func:`split_rows`).

    Returns:
        The :class:`TrainingResult`.

    Raises:
        InvalidData: ``data`` is empty, its tensors disagree in length, or it is too small to split.
        InvalidOption: The training loss became NaN or inf (the best parameters so far are
            restored first); a lower learning rate usually helps.
    """
    options = options or TrainingOptions()
    lengths = {name: tensor.shape[0] for name, tensor in data.items()}
    if not lengths or len(set(lengths.values())) != 1:
        raise InvalidData(f"Training data must be tensors with one common first dimension; got lengths {lengths}.")
    n_rows = next(iter(lengths.values()))
    minimum = 2 if options.validation_fraction > 0 else 1
    if n_rows < minimum:
        raise InvalidData(f"Training needs at least {minimum} rows; got {n_rows}.")
    train_rows, validation_rows = split_rows(
        n_rows, options.validation_fraction, options.seed, options.max_validation_rows, groups
    )
    selection_rows = validation_rows if validation_rows.size else train_rows
    optimizer = torch.optim.Adam(module.parameters(), lr=options.learning_rate)
    scheduler = None
    if options.lr_patience is not None:
        scheduler = torch.optim.lr_scheduler.ReduceLROnPlateau(optimizer, factor=0.5, patience=options.lr_patience)
    generator = torch.Generator().manual_seed(options.seed)
    result = TrainingResult()
    average = None
    rows_per_epoch = min(train_rows.size, options.max_rows_per_epoch or train_rows.size)
    planned_steps = options.epochs * -(-rows_per_epoch // options.batch_size)
    if options.average_decay is not None:
        decay = max(0.0, min(options.average_decay, 1.0 - 1.0 / (AVERAGE_SPAN_SHARE * planned_steps)))
        average = torch.optim.swa_utils.AveragedModel(
            module, multi_avg_fn=torch.optim.swa_utils.get_ema_multi_avg_fn(decay), use_buffers=True
        )
    best_state = _copy_state(module)
    started = time.perf_counter()
    bar = tqdm(total=planned_steps, desc=options.description, unit="step", disable=not options.progress, leave=False)
    try:
        with single_thread():
            for epoch in range(options.epochs):
                order = train_rows[torch.randperm(train_rows.size, generator=generator).numpy()]
                order = order[: options.max_rows_per_epoch]
                running, count = 0.0, 0
                for start in range(0, order.size, options.batch_size):
                    index = torch.from_numpy(order[start : start + options.batch_size])
                    value, _ = _call(loss, {name: tensor[index] for name, tensor in data.items()})
                    if not torch.isfinite(value):
                        module.load_state_dict(best_state)
                        raise InvalidOption(
                            f"The training loss became {float(value.detach())} in epoch {epoch}; the best "
                            "parameters so far were restored. Lower the learning rate."
                        )
                    optimizer.zero_grad(set_to_none=True)
                    value.backward()
                    optimizer.step()
                    if average is not None:
                        average.update_parameters(module)
                    running += float(value.detach()) * index.numel()
                    count += index.numel()
                    bar.update(1)
                if average is not None:
                    iterate = _copy_state(module)
                    module.load_state_dict(average.module.state_dict())
                selection, terms = _evaluate(loss, data, selection_rows, options.batch_size)
                record = {"epoch": epoch, "train_loss": running / count, "validation_loss": selection}
                record.update({f"validation_{name}": value for name, value in terms.items()})
                result.history.append(record)
                if selection < result.best_loss:
                    result.best_loss, result.best_epoch = selection, epoch
                    best_state = _copy_state(module)
                if average is not None:
                    module.load_state_dict(iterate)
                if scheduler is not None:
                    scheduler.step(selection)
                bar.set_postfix(
                    epoch=f"{epoch + 1}/{options.epochs}", loss=f"{record['train_loss']:.4g}", val=f"{selection:.4g}"
                )
                if options.patience is not None and epoch - result.best_epoch >= options.patience:
                    result.stopped_early = True
                    break
    except KeyboardInterrupt:
        result.interrupted = True
    finally:
        bar.close()
    module.load_state_dict(best_state)
    result.seconds = time.perf_counter() - started
    return result

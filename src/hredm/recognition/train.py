"""Train an emotion network on face crops: seeded, bf16 on CPUs made for it, checkpointed every epoch, resumable."""

from __future__ import annotations

import copy
import csv
import io
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from hredm.errors import ConfigError, DataFileError, OutputExistsError
from hredm.files import atomic_write_bytes, atomic_write_text
from hredm.recognition.augment import AugmentConfig, augment, equalize_batch
from hredm.recognition.data import CLASS_NAMES, LABELS, FaceDataset, ferplus_majority, training_targets
from hredm.recognition.metrics import ClassificationReport
from hredm.recognition.network import MODELS, SEResNet, build_model
from hredm.recognition.preprocess import Preprocessing, low_pass, prepare

CHECKPOINT_FORMAT = "hredm.emotion-checkpoint"
LAST, BEST, METRICS, CURVE = "last.pt", "best.pt", "metrics.csv", "curve.png"


@dataclass(frozen=True)
class TrainConfig:
    """The training recipe (the defaults are the shipped model's; see its model card).

    The paper fine-tunes a pretrained model for 400 epochs at lr 1e-4 with batch 100; no pretrained weights may
    be downloaded here, so the network trains from scratch with AdamW, a linear warm-up and a cosine decay,
    label smoothing and zero-initialised residual branches.

    ``tone_train`` (``blur_train``) applies the preprocessing's tone step (low-pass) to the training images too:
    on by default, since the FER2013 copy's pixels are original now (until 2026-12-16 its training split was
    already toned, and runs of then set it off; see ``preprocess.py``). ``low_res_size``: every epoch but the last
    ``full_res_epochs`` trains at this side (the network is fully convolutional; FER2013's own side is 48), the
    last ones at ``preprocessing.size`` (Table 1's 64); ``None`` trains at full size throughout. ``ema_decay``: an
    exponential moving average of the weights is kept and evaluated beside them (0: none); ``best.pt`` holds
    whichever of the two scored best at full size.
    ``compile``: the training forward pass goes through ``torch.compile`` (on 2 CPU cores about 25 % more images
    per second at batch 128, after a minute of compiling). ``full_res_learning_rate``: the last
    ``full_res_epochs`` get a cosine of their own from this peak (no warm-up), and the first cosine ends where they
    begin; ``None``: one cosine over the whole run. ``init``: start from an exported model's weights (its path;
    see ``warm_start.py``) instead of a random initialisation.

    ``labels`` (``data.LABELS``): what the network learns to match: ``fer2013`` (each face's single FER2013
    label), ``ferplus`` (the distribution of its ten FER+ votes over the five) or ``blend`` (``vote_weight`` of the
    votes, the rest the FER2013 label). ``mixup``: the Beta(α, α) parameter of mixup on images and their target
    distributions (0: none). Where the validation split has votes, every epoch is scored against both label sets,
    and ``best.pt`` is chosen by FER2013 accuracy (``labels="fer2013"``) or by the mean of the two accuracies
    (votes used in training), so that a run does not win by trading one for the other.
    """

    model: str = "se_resnet50"
    epochs: int = 30
    batch_size: int = 64
    learning_rate: float = 2e-3
    weight_decay: float = 0.05
    warmup_epochs: float = 1.0
    label_smoothing: float = 0.1
    bf16: bool = field(default_factory=lambda: native_bf16())
    blur_train: bool = False
    tone_train: bool = True
    low_res_size: int | None = 48
    full_res_epochs: int = 3
    ema_decay: float = 0.998
    compile: bool = False
    full_res_learning_rate: float | None = None
    init: str | None = None
    labels: str = "fer2013"
    vote_weight: float = 0.5
    mixup: float = 0.0
    seed: int = 0
    threads: int | None = None
    augment: AugmentConfig = field(default_factory=AugmentConfig)
    preprocessing: Preprocessing = field(default_factory=lambda: Preprocessing(tone="fer2013-equalize"))

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise ConfigError(f"unknown model {self.model!r}; expected one of {', '.join(MODELS)}")
        if self.epochs < 1:
            raise ConfigError(f"epochs must be at least 1, got {self.epochs}")
        if self.batch_size < 2:
            raise ConfigError(f"batch size must be at least 2, got {self.batch_size}")
        if not 0 < self.learning_rate < 1:
            raise ConfigError(f"learning rate must be in (0, 1), got {self.learning_rate}")
        if self.low_res_size is not None and not 16 <= self.low_res_size <= self.preprocessing.size:
            raise ConfigError(
                f"low-resolution size must be in [16, {self.preprocessing.size}], got {self.low_res_size}"
            )
        if self.full_res_epochs < 0:
            raise ConfigError(f"full-resolution epochs must be at least 0, got {self.full_res_epochs}")
        if self.labels not in LABELS:
            raise ConfigError(f"unknown labels {self.labels!r}; expected one of {', '.join(LABELS)}")
        if not 0 <= self.vote_weight <= 1:
            raise ConfigError(f"vote weight must be in [0, 1], got {self.vote_weight}")
        if not 0 <= self.mixup <= 10:
            raise ConfigError(f"mixup must be in [0, 10] (0: none), got {self.mixup}")
        if not 0 <= self.ema_decay < 1:
            raise ConfigError(f"EMA decay must be in [0, 1), got {self.ema_decay}")
        if self.full_res_learning_rate is not None:
            if not 0 < self.full_res_learning_rate < 1:
                raise ConfigError(f"full-resolution learning rate must be in (0, 1), got {self.full_res_learning_rate}")
            if self.low_res_size is None or not 0 < self.full_res_epochs < self.epochs:
                raise ConfigError(
                    "a learning rate for the full-size epochs needs a low-resolution size and between 1 and "
                    f"epochs - 1 full-size epochs, got {self.full_res_epochs} of {self.epochs}"
                )
            if self.warmup_epochs > self.epochs - self.full_res_epochs:
                raise ConfigError("the warm-up must end before the full-size epochs begin")

    @property
    def _second_phase(self) -> int:
        """The epoch where the full-resolution cosine starts (``epochs``: none)."""
        if self.full_res_learning_rate is None or not 0 < self.full_res_epochs < self.epochs:
            return self.epochs
        return self.epochs - self.full_res_epochs

    def learning_rate_at(self, step: int, steps_per_epoch: int) -> float:
        """The learning rate of training step ``step`` (0-based, counted over the whole run)."""
        second = self._second_phase * steps_per_epoch
        if step >= second and self.full_res_learning_rate is not None:
            total = self.full_res_epochs * steps_per_epoch
            return learning_rate_at(step - second, total, 0, self.full_res_learning_rate)
        return learning_rate_at(step, second, int(self.warmup_epochs * steps_per_epoch), self.learning_rate)

    def size_at(self, epoch: int) -> int:
        """The input side of epoch ``epoch`` (0-based)."""
        if self.low_res_size is None or epoch >= self.epochs - self.full_res_epochs:
            return self.preprocessing.size
        return self.low_res_size

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        data = dict(data)
        # Recipes stored before these fields existed trained at full size without an average of the weights.
        data.setdefault("low_res_size", None)
        data.setdefault("ema_decay", 0.0)
        data.setdefault("labels", "fer2013")
        data["augment"] = AugmentConfig(**data.get("augment", {}))
        data["preprocessing"] = Preprocessing.from_dict(data["preprocessing"])
        return cls(**data)


def native_bf16() -> bool:
    """Whether this CPU computes bf16 natively (AVX-512 BF16 or AMX): bf16 autocast is the faster choice only there.

    Measured on a 2-core CPU with AVX2 only (2026-12-16, batch 128 at 64 px, ``--compile``, tests running beside):
    about 45 s per training step in bf16 autocast against 4.6 s in float32. The machine of earlier runs had AMX.
    """
    cpu = torch.cpu
    return bool(cpu._is_avx512_bf16_supported() or cpu._is_amx_tile_supported())


@dataclass
class EpochMetrics:
    epoch: int
    train_loss: float
    train_accuracy: float
    val_loss: float
    val_accuracy: float
    val_macro_f1: float
    learning_rate: float
    seconds: float
    size: int = 64
    val_accuracy_ema: float = float("nan")
    val_macro_f1_ema: float = float("nan")
    val_accuracy_ferplus: float = float("nan")
    val_accuracy_ferplus_ema: float = float("nan")


def learning_rate_at(step: int, total_steps: int, warmup_steps: int, peak: float) -> float:
    """Linear warm-up to ``peak``, then cosine decay to zero (stateless, so a resumed run continues exactly)."""
    if step < warmup_steps:
        return peak * (step + 1) / warmup_steps
    progress = (step - warmup_steps) / max(1, total_steps - warmup_steps)
    return peak * 0.5 * (1 + math.cos(math.pi * min(1.0, progress)))


def to_input(images: torch.Tensor, prep: Preprocessing) -> torch.Tensor:
    """``N×1×S×S`` intensities in [0, 1] → normalised ``N×C×S×S`` network input (as :func:`preprocess.normalize`)."""
    x = (images - prep.mean) / prep.std
    return x.expand(-1, prep.channels, -1, -1).contiguous(memory_format=torch.channels_last)


def resize_batch(x: torch.Tensor, size: int | None) -> torch.Tensor:
    """``N×1×S×S`` intensities resampled to ``size`` (bilinear, as the training warp samples); ``None``: as is."""
    if size is None or size == x.shape[-1]:
        return x
    return F.interpolate(x, size=(size, size), mode="bilinear", align_corners=False)


@torch.no_grad()
def predict_logits(
    model: SEResNet,
    images: np.ndarray,
    prep: Preprocessing,
    bf16: bool,
    batch: int = 256,
    size: int | None = None,
    flip: bool = False,
) -> np.ndarray:
    """Logits for uint8 ``N×S×S`` images (toned and low-passed here as at inference), in batches.

    Args:
        size: Resample the prepared images to this side first (the low-resolution epochs); ``None``: as given.
        flip: Average the logits with those of the mirrored images.
    """
    model.eval()
    images = prepare(images, prep)
    out = []
    for start in range(0, len(images), batch):
        x = resize_batch(torch.from_numpy(images[start : start + batch]).float().div_(255)[:, None], size)
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            logits = model(to_input(x, prep)).float()
            if flip:
                logits = (logits + model(to_input(x.flip(-1), prep)).float()) / 2
        out.append(logits)
    return torch.cat(out).numpy()


def evaluate_model(
    model: SEResNet,
    data: FaceDataset,
    prep: Preprocessing,
    bf16: bool,
    size: int | None = None,
    *,
    with_logits: bool = False,
) -> Any:
    """Cross-entropy and the classification report (FER2013's labels) on a dataset, and the logits if asked."""
    logits = predict_logits(model, data.images, prep, bf16, size=size)
    loss = float(F.cross_entropy(torch.from_numpy(logits), torch.from_numpy(data.labels)))
    report = ClassificationReport.from_predictions(data.labels, logits.argmax(1), CLASS_NAMES)
    return (loss, report, logits) if with_logits else (loss, report)


def ferplus_accuracy(logits: np.ndarray, data: FaceDataset) -> float:
    """Accuracy against the FER+ majority of the faces that have one (NaN without votes)."""
    if data.votes is None:
        return float("nan")
    majority, _, _ = ferplus_majority(data.votes)
    has = majority >= 0
    return float((logits[has].argmax(1) == majority[has]).mean()) if has.any() else float("nan")


def selection_score(config: TrainConfig, fer_accuracy: float, ferplus: float) -> float:
    """What ``best.pt`` is chosen by (see :class:`TrainConfig`)."""
    if config.labels == "fer2013" or math.isnan(ferplus):
        return fer_accuracy
    return (fer_accuracy + ferplus) / 2


def epoch_score(config: TrainConfig, epoch: EpochMetrics) -> float:
    """The better of an epoch's two scores (its weights', their average's): what ``best.pt`` was chosen by."""
    return max(
        selection_score(config, epoch.val_accuracy, epoch.val_accuracy_ferplus),
        selection_score(config, _or(epoch.val_accuracy_ema), epoch.val_accuracy_ferplus_ema),
    )


def save_checkpoint(path: Path, state: dict[str, Any]) -> None:
    """``torch.save`` through a temporary file and a rename: an interruption never leaves a broken checkpoint."""
    buffer = io.BytesIO()
    torch.save(state, buffer)
    atomic_write_bytes(path, buffer.getvalue())


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """Read and check a training checkpoint.

    Raises:
        DataFileError: If the file is missing, corrupt, not an hredm checkpoint, or of another class list.
    """
    path = Path(path)
    if not path.is_file():
        raise DataFileError(path, "checkpoint not found")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for a corrupt file
        first_line = (str(exc).splitlines() or [""])[0][:160]
        raise DataFileError(path, f"not a readable checkpoint ({type(exc).__name__}: {first_line})") from None
    if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
        raise DataFileError(path, f"not an hredm emotion checkpoint (field 'format' is not {CHECKPOINT_FORMAT!r})")
    if tuple(state.get("class_names", ())) != CLASS_NAMES:
        raise DataFileError(path, f"checkpoint classes {state.get('class_names')} differ from {list(CLASS_NAMES)}")
    return state


def model_from_checkpoint(state: dict[str, Any]) -> tuple[SEResNet, TrainConfig]:
    config = TrainConfig.from_dict(state["config"])
    model = build_model(config.model, len(CLASS_NAMES))
    model.load_state_dict(state["model"])
    return model, config


@torch.no_grad()
def update_ema(ema: SEResNet, model: SEResNet, decay: float) -> None:
    """``ema ← decay·ema + (1 − decay)·model`` for every parameter and float buffer; counters are copied."""
    ema_floats, floats = [], []
    for (_, e), (_, m) in zip(ema.state_dict().items(), model.state_dict().items(), strict=True):
        if e.dtype.is_floating_point:
            ema_floats.append(e)
            floats.append(m)
        else:
            e.copy_(m)
    torch._foreach_lerp_(ema_floats, floats, 1.0 - decay)


def check_run_folder(out: str | Path, *, resume: bool, force: bool) -> None:
    """Refuse to start afresh in a non-empty run folder unless ``force`` (so a run is never overwritten by mistake).

    Raises:
        OutputExistsError: If ``out`` holds files and neither ``resume`` nor ``force`` is given.
    """
    out = Path(out)
    if not resume and not force and out.is_dir() and any(out.iterdir()):
        raise OutputExistsError(f"output folder {out} is not empty; pass --resume to continue or --force to restart")


def train(
    config: TrainConfig,
    train_set: FaceDataset,
    val_set: FaceDataset,
    out: str | Path,
    *,
    resume: bool = False,
    force: bool = False,
    data_description: str = "",
    on_epoch: Callable[[EpochMetrics], None] | None = None,
    progress: Callable[[int, int], Any] | None = None,
) -> list[EpochMetrics]:
    """Train, writing ``last.pt`` and ``metrics.csv`` every epoch and ``best.pt`` at the best validation accuracy.

    Args:
        resume: Continue from ``out/last.pt`` (its recipe wins; ``config.epochs`` may extend it).
        force: Start afresh in a non-empty ``out``.
        progress: Called as ``progress(done, total)`` after every batch (for progress bars).
    """
    out = Path(out)
    history: list[EpochMetrics] = []
    last = out / LAST
    if resume and last.is_file():
        state = load_checkpoint(last)
        saved = TrainConfig.from_dict(state["config"])
        config = replace(saved, epochs=max(config.epochs, saved.epochs), threads=config.threads)
        history = [EpochMetrics(**row) for row in state["history"]]
        full_size_begun = any(h.size == saved.preprocessing.size for h in history)
        if (
            full_size_begun
            and len(history) < config.epochs
            and config.size_at(len(history)) != config.preprocessing.size
        ):
            raise ConfigError(
                f"the run in {out} has begun its full-size epochs; lengthening it to {config.epochs} would send it "
                "back to the smaller size: start a new run from its export (--init) instead"
            )
    else:
        check_run_folder(out, resume=False, force=force)  # nothing to resume here
        check_init(config)  # before the run folder is made
        state = None
    out.mkdir(parents=True, exist_ok=True)
    if config.threads:
        torch.set_num_threads(config.threads)
    torch.manual_seed(config.seed)
    model = build_model(config.model, len(CLASS_NAMES))
    model.to(memory_format=torch.channels_last)  # type: ignore[call-overload]  # missing from torch's stubs
    decay = [p for n, p in model.named_parameters() if p.ndim > 1]
    no_decay = [p for n, p in model.named_parameters() if p.ndim <= 1]
    optimizer = torch.optim.AdamW(
        [{"params": decay, "weight_decay": config.weight_decay}, {"params": no_decay, "weight_decay": 0.0}],
        lr=config.learning_rate,
    )
    full = config.preprocessing.size
    best = max((epoch_score(config, h) for h in history if h.size == full), default=-1.0)
    if state is not None:
        model.load_state_dict(state["model"])
        optimizer.load_state_dict(state["optimizer"])
    steps_per_epoch = len(train_set) // config.batch_size
    # The preprocessing's tone step and low-pass are applied to the training images only on request: see
    # preprocess.py and the docstring of TrainConfig.
    prep = config.preprocessing
    train_prep = replace(prep, tone=prep.tone if config.tone_train else None, blur_sigma=0.0)
    images = torch.from_numpy(
        prepare(low_pass(train_set.images, prep.blur_sigma if config.blur_train else 0), train_prep)
    )
    if state is None and config.init is not None:
        _warm_start(model, config, images)
    ema: SEResNet | None = None
    if config.ema_decay > 0:
        ema = copy.deepcopy(model)
        if state is not None and state.get("ema") is not None:
            ema.load_state_dict(state["ema"])
    labels = torch.from_numpy(train_set.labels)
    targets = torch.from_numpy(training_targets(train_set, config.labels, config.vote_weight))
    # Relit faces are toned again, as every camera crop is at inference.
    retone = equalize_batch if prep.tone == "fer2013-equalize" else None
    forward: Callable[[torch.Tensor], torch.Tensor] = torch.compile(model) if config.compile else model
    for epoch in range(len(history), config.epochs):
        started = time.perf_counter()
        generator = torch.Generator().manual_seed(config.seed * 100_003 + epoch)
        order = torch.randperm(len(train_set), generator=generator)
        size = config.size_at(epoch)
        model.train()
        loss_sum, correct, seen = 0.0, 0, 0
        for step in range(steps_per_epoch):
            index = order[step * config.batch_size : (step + 1) * config.batch_size]
            batch = augment(images[index].float().div_(255)[:, None], config.augment, generator, size, retone)
            target, hard = targets[index], labels[index]
            if config.mixup > 0:
                mix = float(torch.distributions.Beta(config.mixup, config.mixup).sample())
                partner = torch.randperm(len(index), generator=generator)
                batch = mix * batch + (1 - mix) * batch[partner]
                target = mix * target + (1 - mix) * target[partner]
            lr = config.learning_rate_at(epoch * steps_per_epoch + step, steps_per_epoch)
            for group in optimizer.param_groups:
                group["lr"] = lr
            with torch.autocast("cpu", dtype=torch.bfloat16, enabled=config.bf16):
                logits = forward(to_input(batch, config.preprocessing))
                # Cross-entropy to the target distribution (one-hot for FER2013's labels: the usual loss).
                loss = F.cross_entropy(logits.float(), target, label_smoothing=config.label_smoothing)
            if not torch.isfinite(loss):
                raise ConfigError(f"the loss became {loss.item()} at epoch {epoch + 1}; lower the learning rate")
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
            if ema is not None:
                update_ema(ema, model, config.ema_decay)
            loss_sum += float(loss.detach()) * len(index)
            correct += int((logits.argmax(1) == hard).sum())
            seen += len(index)
            if progress is not None:
                progress(step + 1, steps_per_epoch)
        val_loss, report, val_logits = evaluate_model(model, val_set, prep, config.bf16, size, with_logits=True)
        ferplus = ferplus_accuracy(val_logits, val_set)
        ema_report, ferplus_ema = None, float("nan")
        if ema is not None:
            _, ema_report, ema_logits = evaluate_model(ema, val_set, prep, config.bf16, size, with_logits=True)
            ferplus_ema = ferplus_accuracy(ema_logits, val_set)
        metrics = EpochMetrics(
            epoch + 1,
            loss_sum / seen,
            correct / seen,
            val_loss,
            report.accuracy,
            report.macro_f1,
            lr,
            time.perf_counter() - started,
            size,
            ema_report.accuracy if ema_report else float("nan"),
            ema_report.macro_f1 if ema_report else float("nan"),
            ferplus,
            ferplus_ema,
        )
        history.append(metrics)
        checkpoint = {
            "format": CHECKPOINT_FORMAT,
            "class_names": list(CLASS_NAMES),
            "config": config.to_dict(),
            "model": model.state_dict(),
            "ema": ema.state_dict() if ema is not None else None,
            "optimizer": optimizer.state_dict(),
            "history": [asdict(h) for h in history],
            "data": data_description,
            "train_counts": train_set.class_counts(),
            "train_skipped": dict(train_set.skipped),
        }
        # best.pt holds the better of the weights and their average, evaluated at the epoch's input size.
        score = selection_score(config, report.accuracy, ferplus)
        score_ema = selection_score(config, ema_report.accuracy, ferplus_ema) if ema_report is not None else -1.0
        use_ema = ema_report is not None and ema is not None and score_ema > score
        chosen = ema_report if use_ema and ema_report is not None else report
        # Only epochs at the model's own input size compete: the exported model runs at that size.
        if size == prep.size and max(score, score_ema) > best:
            best = max(score, score_ema)
            weights = ema.state_dict() if use_ema and ema is not None else model.state_dict()
            save_checkpoint(
                out / BEST,
                {
                    **checkpoint,
                    "model": weights,
                    "ema": None,
                    "optimizer": None,
                    "weights": "ema" if use_ema else "raw",
                    "epoch": epoch + 1,
                    "val_size": size,
                    "val_report": chosen.to_dict(),
                },
            )
        save_checkpoint(last, checkpoint)
        write_history(out, history)
        if on_epoch is not None:
            on_epoch(metrics)
    return history


def check_init(config: TrainConfig) -> None:
    """``config.init`` is an exported model of this run's architecture and preprocessing (or there is none).

    The tone step may differ: a run can teach a model another step (``--tone``), since its input's size, channels
    and scaling stay those the weights were made for.

    Raises:
        DataFileError: If it is not readable, or another architecture's, or preprocesses otherwise.
    """
    from hredm.recognition.metadata import read_metadata

    if config.init is None:
        return
    metadata = read_metadata(config.init)
    if metadata.get("architecture") != config.model:
        raise DataFileError(config.init, f"is a {metadata.get('architecture')} model, not {config.model}")
    stored = Preprocessing.from_dict(metadata.get("preprocessing", {}))
    if replace(stored, tone=config.preprocessing.tone) != config.preprocessing:
        raise DataFileError(config.init, f"preprocesses as {stored}, this run as {config.preprocessing}")


def _warm_start(model: SEResNet, config: TrainConfig, images: torch.Tensor) -> None:
    """``config.init``'s weights into ``model`` (checked by :func:`check_init` first)."""
    from hredm.recognition.warm_start import load_exported_weights

    assert config.init is not None
    # The statistics pass sees un-augmented training faces at the model's size (a few thousand are plenty).
    sample = images[torch.randperm(len(images), generator=torch.Generator().manual_seed(config.seed))[:4096]]
    load_exported_weights(model, config.init, to_input(sample.float().div_(255)[:, None], config.preprocessing))


def _or(value: float, default: float = -1.0) -> float:
    return default if math.isnan(value) else value


def write_history(out: Path, history: list[EpochMetrics]) -> None:
    """``metrics.csv`` and ``curve.png`` (validation accuracy and loss per epoch, like Fig. 5)."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(asdict(history[0])), lineterminator="\n")
    writer.writeheader()
    for row in history:
        writer.writerow({k: round(v, 6) if isinstance(v, float) else v for k, v in asdict(row).items()})
    atomic_write_text(out / METRICS, buffer.getvalue())
    from hredm.recognition.plots import plot_training_curve

    plot_training_curve(history, out / CURVE)


__all__ = ["BEST", "LAST", "TrainConfig", "check_init", "load_checkpoint", "model_from_checkpoint", "train"]

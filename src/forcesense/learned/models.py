"""Small network architectures for learned wrench and external-torque estimators.

Two families, both mapping normalized features to normalized targets (the normalization lives in
:class:`forcesense.learned.train.TrainResult`, not in the module):

* :class:`MLPConfig` / :func:`build_mlp`: a multilayer perceptron over one feature row, input
  ``(N, d_in)`` -> output ``(N, d_out)``.
* :class:`SequenceConfig` / :func:`build_sequence`: a small GRU or 1-D convolution over a short
  history of feature rows, input ``(N, window, d_step)`` (oldest step first, newest last) ->
  output ``(N, d_out)``.

The configurations are plain frozen dataclasses and need no torch; the builders import torch
lazily and raise :class:`~forcesense.errors.MissingDependencyError` when it is missing.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import ModuleType
from typing import TYPE_CHECKING, Any

from forcesense.errors import InputError, MissingDependencyError

if TYPE_CHECKING:
    import torch

__all__ = [
    "ACTIVATIONS",
    "SEQUENCE_KINDS",
    "MLPConfig",
    "ModelConfig",
    "SequenceConfig",
    "build_mlp",
    "build_model",
    "build_sequence",
    "require_torch",
]

ACTIVATIONS = ("tanh", "relu")
SEQUENCE_KINDS = ("gru", "conv")


def require_torch() -> ModuleType:
    """Import and return :mod:`torch`; raise :class:`MissingDependencyError` when it is missing."""
    try:
        import torch
    except ImportError:
        raise MissingDependencyError("torch", "learn") from None
    return torch


def _positive_int(value: object, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise InputError(f"{name} must be a positive integer, got {value!r}", field=name)
    return value


@dataclass(frozen=True)
class MLPConfig:
    """Architecture of a multilayer perceptron.

    Attributes:
        hidden: widths of the hidden layers (one entry per layer, may be empty for a linear model).
        activation: ``"tanh"`` or ``"relu"``, applied after every hidden layer.
        dropout: dropout probability after every hidden activation, in [0, 1); training only.
    """

    hidden: tuple[int, ...] = (64, 64)
    activation: str = "tanh"
    dropout: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.hidden, tuple):
            raise InputError(
                f"hidden must be a tuple of layer widths, got {self.hidden!r}", field="hidden"
            )
        for width in self.hidden:
            _positive_int(width, "hidden")
        if self.activation not in ACTIVATIONS:
            raise InputError(
                f"unknown activation {self.activation!r}; use one of: {', '.join(ACTIVATIONS)}",
                field="activation",
            )
        if not (isinstance(self.dropout, int | float) and 0.0 <= float(self.dropout) < 1.0):
            raise InputError(
                f"dropout must be a probability in [0, 1), got {self.dropout!r}", field="dropout"
            )


@dataclass(frozen=True)
class SequenceConfig:
    """Architecture of a small sequence model over the last ``window`` feature rows.

    Attributes:
        kind: ``"gru"`` (one GRU layer, read-out of the last hidden state) or ``"conv"`` (two
            1-D convolutions of kernel 3 with ``tanh``, then a linear read-out of all steps).
        hidden: GRU state size or number of convolution channels.
        window: history length [samples]; inputs have shape ``(N, window, d_step)``.
    """

    kind: str = "gru"
    hidden: int = 32
    window: int = 8

    def __post_init__(self) -> None:
        if self.kind not in SEQUENCE_KINDS:
            raise InputError(
                f"unknown sequence model kind {self.kind!r}; "
                f"use one of: {', '.join(SEQUENCE_KINDS)}",
                field="kind",
            )
        _positive_int(self.hidden, "hidden")
        _positive_int(self.window, "window")


ModelConfig = MLPConfig | SequenceConfig


def build_mlp(d_in: int, d_out: int, cfg: MLPConfig) -> torch.nn.Sequential:
    """Build an MLP ``Linear -> act [-> Dropout] -> ... -> Linear`` as a ``torch.nn.Sequential``.

    Args:
        d_in: number of input features.
        d_out: number of outputs.
        cfg: the architecture.

    Raises:
        MissingDependencyError: torch is not installed.
        InputError: a size is not a positive integer.
    """
    torch = require_torch()
    _positive_int(d_in, "d_in")
    _positive_int(d_out, "d_out")
    nn = torch.nn
    layers: list[Any] = []
    width = d_in
    for h in cfg.hidden:
        layers.append(nn.Linear(width, h))
        layers.append(nn.Tanh() if cfg.activation == "tanh" else nn.ReLU())
        if cfg.dropout > 0.0:
            layers.append(nn.Dropout(float(cfg.dropout)))
        width = h
    layers.append(nn.Linear(width, d_out))
    return nn.Sequential(*layers)


_SEQ_CLASSES: dict[str, type] = {}


def _sequence_classes() -> dict[str, type]:
    """Define the sequence modules once, after torch has been imported."""
    if _SEQ_CLASSES:
        return _SEQ_CLASSES
    torch = require_torch()
    nn = torch.nn

    class GRUHead(nn.Module):  # type: ignore[name-defined,misc]
        """GRU over the window; linear read-out of the final hidden state."""

        def __init__(self, d_step: int, d_out: int, hidden: int) -> None:
            super().__init__()
            self.gru = nn.GRU(d_step, hidden, batch_first=True)
            self.head = nn.Linear(hidden, d_out)

        def forward(self, x: Any) -> Any:
            out, _ = self.gru(x)
            return self.head(out[:, -1, :])

    class ConvHead(nn.Module):  # type: ignore[name-defined,misc]
        """Two same-padded 1-D convolutions over time; linear read-out of all steps."""

        def __init__(self, d_step: int, d_out: int, hidden: int, window: int) -> None:
            super().__init__()
            self.conv1 = nn.Conv1d(d_step, hidden, kernel_size=3, padding=1)
            self.conv2 = nn.Conv1d(hidden, hidden, kernel_size=3, padding=1)
            self.head = nn.Linear(hidden * window, d_out)

        def forward(self, x: Any) -> Any:
            h = torch.tanh(self.conv1(x.transpose(1, 2)))
            h = torch.tanh(self.conv2(h))
            return self.head(h.flatten(1))

    _SEQ_CLASSES["gru"] = GRUHead
    _SEQ_CLASSES["conv"] = ConvHead
    return _SEQ_CLASSES


def build_sequence(d_step: int, d_out: int, cfg: SequenceConfig) -> torch.nn.Module:
    """Build a sequence model: input ``(N, cfg.window, d_step)`` -> output ``(N, d_out)``.

    Args:
        d_step: number of features per time step.
        d_out: number of outputs.
        cfg: the architecture.

    Raises:
        MissingDependencyError: torch is not installed.
        InputError: a size is not a positive integer.
    """
    _positive_int(d_step, "d_step")
    _positive_int(d_out, "d_out")
    classes = _sequence_classes()
    if cfg.kind == "gru":
        module: torch.nn.Module = classes["gru"](d_step, d_out, cfg.hidden)
    else:
        module = classes["conv"](d_step, d_out, cfg.hidden, cfg.window)
    return module


def build_model(d_in: int, d_out: int, cfg: ModelConfig) -> torch.nn.Module:
    """Build the module ``cfg`` describes (``d_in`` is the per-step size for sequence models)."""
    if isinstance(cfg, MLPConfig):
        return build_mlp(d_in, d_out, cfg)
    if isinstance(cfg, SequenceConfig):
        return build_sequence(d_in, d_out, cfg)
    raise InputError(
        f"model_cfg must be an MLPConfig or a SequenceConfig, got {type(cfg).__name__}",
        field="model_cfg",
    )

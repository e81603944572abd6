"""Hyper-parameter sweeps: train candidate networks in parallel, rank them on validation.

:func:`sweep` trains one network per candidate (an architecture and training settings) on the
same training and validation rows, in local processes (``workers``) or as one Ray task per
candidate (``ray_address``: ``"local"`` starts a local Ray instance, ``"auto"`` joins a
running cluster), and returns the candidates ranked by their best validation loss. Each
result depends only on its candidate (training is seeded), so the ranking is the same
wherever it runs. Choose on validation data, then score the chosen one once on test data.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from forcesense._parallel import map_jobs
from forcesense._validate import as_float_array
from forcesense.errors import InputError

__all__ = ["SweepResult", "sweep"]


@dataclass(frozen=True)
class SweepResult:
    """One candidate's outcome.

    Attributes:
        index: its position in the candidates given.
        model: its architecture (:class:`~forcesense.learned.models.MLPConfig` or
            :class:`~forcesense.learned.models.SequenceConfig`).
        config: its :class:`~forcesense.learned.train.TrainConfig`.
        val_loss: best validation loss (normalized mean squared error) [-].
        val_rmse: (k,) validation RMSE per output at the kept weights, target units.
        best_epoch: the epoch whose weights were kept. epochs: epochs run.
    """

    index: int
    model: Any
    config: Any
    val_loss: float
    val_rmse: tuple[float, ...]
    best_epoch: int
    epochs: int


def _one(job: tuple[int, Any, Any, np.ndarray, np.ndarray, np.ndarray, np.ndarray]
         ) -> SweepResult:  # fmt: skip
    from forcesense.learned.train import train

    i, model, cfg, X, Y, Xv, Yv = job
    r = train(X, Y, Xv, Yv, model, cfg)
    pred = r.predict(Xv)
    rmse = np.sqrt(np.mean((pred - Yv.reshape(pred.shape)) ** 2, axis=0))
    return SweepResult(i, model, cfg, float(r.best_val_loss), tuple(float(x) for x in rmse),
                       int(r.best_epoch), len(r.history))  # fmt: skip


def sweep(
    X_train: ArrayLike, Y_train: ArrayLike, X_val: ArrayLike, Y_val: ArrayLike,
    candidates: Sequence[tuple[Any, Any]], *, workers: int = 1,
    ray_address: str | None = None,
) -> list[SweepResult]:  # fmt: skip
    """Train every (model config, train config) candidate; results best first.

    Args:
        X_train: training features (as :func:`~forcesense.learned.train.train`).
        Y_train: training targets.
        X_val: validation features (early stopping and the ranking).
        Y_val: validation targets.
        candidates: (MLPConfig or SequenceConfig, TrainConfig) pairs, at least one.
        workers: local processes (1: in this process).
        ray_address: run one Ray task per candidate on this cluster instead.

    Raises:
        InputError: no candidates, bad pairs, workers < 1. MissingDependencyError: torch (or
            Ray for ``ray_address``) missing.
    """
    from forcesense.learned.models import MLPConfig, SequenceConfig
    from forcesense.learned.train import TrainConfig

    cands = list(candidates)
    if not cands:
        raise InputError("sweep needs at least one candidate", field="candidates")
    for c in cands:
        ok = (isinstance(c, tuple) and len(c) == 2 and isinstance(c[0], MLPConfig | SequenceConfig)
              and isinstance(c[1], TrainConfig))  # fmt: skip
        if not ok:
            raise InputError("each candidate must be a (MLPConfig or SequenceConfig, "
                             f"TrainConfig) pair, got {c!r}", field="candidates")  # fmt: skip
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InputError(f"workers must be an integer ≥ 1, got {workers!r}", field="workers")
    X, Xv = as_float_array(X_train, "X_train"), as_float_array(X_val, "X_val")
    Y, Yv = as_float_array(Y_train, "Y_train"), as_float_array(Y_val, "Y_val")
    jobs = [(i, m, c, X, Y, Xv, Yv) for i, (m, c) in enumerate(cands)]
    results = map_jobs(_one, jobs, workers=workers, ray_address=ray_address)
    return sorted(results, key=lambda r: (r.val_loss, r.index))

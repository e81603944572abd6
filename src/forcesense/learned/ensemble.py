"""Ensembles of networks: seeded members on bootstrap resamples, their mean and spread.

:func:`train_ensemble` trains ``n_members`` networks with :func:`~forcesense.learned.train.train`
(seeds ``cfg.seed + i``, optionally each on a bootstrap resample of the training rows);
:func:`ensemble_predict` gives the members' mean and standard deviation, a rough epistemic
uncertainty (the out-of-distribution test of :mod:`forcesense.learned.ood` is the stronger
signal). Units: the targets'.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import asdict
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray
from forcesense.errors import InputError
from forcesense.learned.models import MLPConfig, ModelConfig, SequenceConfig
from forcesense.learned.train import TrainConfig, TrainResult, check_training_arrays, train

__all__ = ["ensemble_predict", "train_ensemble"]


def train_ensemble(
    X_train: ArrayLike,
    Y_train: ArrayLike,
    X_val: ArrayLike,
    Y_val: ArrayLike,
    model_cfg: ModelConfig,
    cfg: TrainConfig | None = None,
    *,
    n_members: int = 5,
    bootstrap: bool = True,
    checkpoint_dir: str | os.PathLike[str] | None = None,
    progress: Callable[[int, int, float, float], None] | None = None,
) -> list[TrainResult]:
    """Train ``n_members`` networks with seeds ``cfg.seed .. cfg.seed + n_members - 1``.

    Members differ by initialization and shuffling and, with ``bootstrap``, by a resampling of
    the training rows with replacement (drawn from ``numpy.random.default_rng(member seed)``).
    Their spread (:func:`ensemble_predict`) is a rough epistemic uncertainty.

    Args:
        X_train: training features, as for :func:`train`.
        Y_train: training targets, as for :func:`train`.
        X_val: validation features (the same for every member).
        Y_val: validation targets.
        model_cfg: the architecture shared by all members.
        cfg: optimization settings; member ``i`` uses seed ``cfg.seed + i``.
        n_members: ensemble size (>= 2 for a meaningful spread).
        bootstrap: resample the training rows per member.
        checkpoint_dir: when given, member ``i`` checkpoints to ``member_<i>.pt`` in it.
        progress: called with (member, epoch, train loss, validation loss) after each epoch.

    Raises:
        InputError: ``n_members`` is not a positive integer; otherwise as :func:`train`.
    """
    cfg = TrainConfig() if cfg is None else cfg
    if isinstance(n_members, bool) or not isinstance(n_members, int) or n_members < 1:
        raise InputError(
            f"n_members must be a positive integer, got {n_members!r}", field="n_members"
        )
    if not isinstance(model_cfg, MLPConfig | SequenceConfig):
        raise InputError(
            f"model_cfg must be an MLPConfig or a SequenceConfig, got {type(model_cfg).__name__}",
            field="model_cfg",
        )
    xt, yt = check_training_arrays(X_train, Y_train, "X_train", "Y_train", model_cfg, None)
    results = []
    for i in range(n_members):
        seed = cfg.seed + i
        member_cfg = TrainConfig(**{**asdict(cfg), "seed": seed})
        if bootstrap:
            rows = np.random.default_rng(seed).integers(0, xt.shape[0], size=xt.shape[0])
            xi, yi = xt[rows], yt[rows]
        else:
            xi, yi = xt, yt
        ck = None if checkpoint_dir is None else Path(checkpoint_dir) / f"member_{i}.pt"
        member_progress = None
        if progress is not None:

            def member_progress(epoch: int, tl: float, vl: float, i: int = i) -> None:
                progress(i, epoch, tl, vl)  # type: ignore[misc]

        results.append(train(xi, yi, X_val, Y_val, model_cfg, member_cfg, checkpoint=ck,
                             progress=member_progress))  # fmt: skip
    return results


def ensemble_predict(results: Sequence[TrainResult], X: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Mean and spread of an ensemble's predictions.

    Args:
        results: members from :func:`train_ensemble` (same input and output sizes).
        X: raw features as for :meth:`TrainResult.predict`.

    Returns:
        ``(mean, std)``, each ``(N, k)`` in the targets' units; ``std`` is the population standard
        deviation across members (0 for a single member).

    Raises:
        InputError: no members, or members of different sizes.
    """
    if len(results) == 0:
        raise InputError("results must hold at least one TrainResult", field="results")
    first = results[0]
    for r in results[1:]:
        if r.d_in != first.d_in or r.d_out != first.d_out or r.model_cfg != first.model_cfg:
            raise InputError("ensemble members differ in architecture or sizes", field="results")
    preds = np.stack([r.predict(X) for r in results])
    return preds.mean(axis=0), preds.std(axis=0)

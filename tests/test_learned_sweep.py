"""Hyper-parameter sweeps: ranked on validation, the same in processes and on Ray."""

import numpy as np
import pytest

from forcesense.errors import InputError

pytest.importorskip("torch")

from forcesense.learned.models import MLPConfig
from forcesense.learned.sweep import sweep
from forcesense.learned.train import TrainConfig


def data(rng, n):
    X = rng.uniform(-2, 2, size=(n, 3))
    return X, np.c_[np.sin(2 * X[:, 0]) * X[:, 1], X[:, 2] ** 2]


def test_a_sweep_ranks_candidates_and_runs_on_ray():
    rng = np.random.default_rng(3)
    (X, Y), (Xv, Yv) = data(rng, 1500), data(rng, 400)
    cfg = TrainConfig(epochs=40, patience=8, batch_size=128, seed=1)
    cands = [(MLPConfig(hidden=(2,)), cfg), (MLPConfig(hidden=(32, 32)), cfg),
             (MLPConfig(hidden=(8,)), TrainConfig(epochs=2, seed=1))]  # fmt: skip
    res = sweep(X, Y, Xv, Yv, cands, workers=2)
    assert res[0].index == 1 and res[0].val_loss < res[-1].val_loss  # the 32×32 network wins
    assert len(res[0].val_rmse) == 2 and res[0].val_rmse[1] < 0.5
    local = sweep(X, Y, Xv, Yv, cands)
    assert [r.index for r in local] == [r.index for r in res]
    assert [r.val_loss for r in local] == [r.val_loss for r in res]  # seeded: identical
    pytest.importorskip("ray")
    on_ray = sweep(X, Y, Xv, Yv, cands[:2], ray_address="local")
    assert [r.val_loss for r in on_ray] == [r.val_loss for r in res if r.index < 2]
    with pytest.raises(InputError):
        sweep(X, Y, Xv, Yv, [])
    with pytest.raises(InputError):
        sweep(X, Y, Xv, Yv, [(MLPConfig(), "fast")])
    with pytest.raises(InputError):
        sweep(X, Y, Xv, Yv, cands, workers=0)

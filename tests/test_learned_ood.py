"""Out-of-distribution flags from the training features' distribution."""

import numpy as np
import pytest

from forcesense.errors import InputError, NonFiniteError, ShapeError
from forcesense.learned.ood import InputDistribution


def data(rng, n, shift=0.0):
    """Correlated 12-D features with a constant column (a joint the data never moved)."""
    z = rng.normal(size=(n, 8))
    A = np.random.default_rng(0).normal(size=(8, 11))
    X = z @ A + 0.05 * rng.normal(size=(n, 11))
    X[:, 0] += shift
    return np.c_[X, np.full(n, 2.0)]


def test_flags_a_shifted_set_and_few_held_out_samples():
    rng = np.random.default_rng(1)
    dist = InputDistribution.fit(data(rng, 5000))
    held_out = dist.flag(data(rng, 2000))
    assert held_out.mean() < 0.01, held_out.mean()
    shifted = dist.flag(data(rng, 2000, shift=6.0))  # one feature moved by ~2 of its stds
    assert shifted.mean() > 0.9, shifted.mean()
    # a change in the column training never varied is flagged too
    X = data(rng, 200)
    X[:, -1] += 0.5
    assert dist.flag(X).all()
    # off the data's low-dimensional structure: each feature moved by 1.5 of its stds, in
    # random signs (within the range of any one feature, not of their relations)
    sd = dist.scale * np.r_[np.ones(11), 0.0]
    off = data(rng, 200) + 1.5 * sd * rng.choice([-1.0, 1.0], size=(200, 12))
    assert dist.flag(off).mean() > 0.9
    assert dist.score(X[0]).shape == (1,)


def test_a_shift_in_one_feature_beyond_its_range_is_flagged():
    """One of 12 features moved past its training range: D² alone may stay under its
    threshold, the range test catches it."""
    rng = np.random.default_rng(5)
    dist = InputDistribution.fit(data(rng, 3000))
    X = data(rng, 500)
    X[:, 3] = dist.upper[3] + 0.6 * dist.scale[3] + rng.uniform(0, 0.5, 500) * dist.scale[3]
    assert dist.outside_range(X).all() and dist.flag(X).all()
    assert not dist.outside_range(data(rng, 500)).mean() > 0.01


def test_round_trip_and_bad_inputs():
    rng = np.random.default_rng(2)
    dist = InputDistribution.fit(data(rng, 500))
    again = InputDistribution.from_arrays(dist.to_arrays())
    X = data(rng, 50, shift=3.0)
    assert np.array_equal(again.score(X), dist.score(X))
    with pytest.raises(ShapeError):
        dist.score(np.zeros((3, 5)))
    with pytest.raises(NonFiniteError):
        dist.score(np.full(12, np.nan))
    with pytest.raises(ShapeError):
        InputDistribution.fit(np.zeros((1, 3)))
    with pytest.raises(InputError):
        InputDistribution.fit(data(rng, 50), quantile=1.0)
    with pytest.raises(InputError):
        InputDistribution.fit(data(rng, 50), margin=0.5)
    arrays = dist.to_arrays()
    arrays.pop("ood_axes")
    with pytest.raises(InputError, match="missing"):
        InputDistribution.from_arrays(arrays)
    bad = dist.to_arrays()
    bad["ood_scale"] = bad["ood_scale"][:3]
    with pytest.raises(InputError, match="inconsistent"):
        InputDistribution.from_arrays(bad)

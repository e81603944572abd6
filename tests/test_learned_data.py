"""Feature specs, training sets and leak-free splits for the learned estimators."""

import numpy as np
import pytest

from forcesense.errors import InputError, NonFiniteError
from forcesense.learned.dataset import make_training_set, split_by_recording, split_in_time
from forcesense.learned.features import FeatureSpec, FeatureSpecMismatch
from forcesense.recording import Recording

JOINTS = ("j1", "j2", "j3")


def recording(seed, n=200, *, robot="toy", wrench=True, frame="ft"):
    """A synthetic recording whose signals encode (recording, sample, joint) exactly."""
    rng = np.random.default_rng(seed)
    k = np.arange(n)[:, None]
    j = np.arange(3)[None, :]
    code = 1000.0 * seed + k + 0.1 * j  # the value tells where it came from
    return Recording(
        t=0.001 * np.arange(n) + seed, joint_names=JOINTS, q=code, dq=code + 0.01,
        ddq=code + 0.02, tau=code + 0.03, current=code + 0.04,
        tau_ext=rng.normal(size=(n, 3)), wrench=rng.normal(size=(n, 6)) if wrench else None,
        ft_frame=frame if wrench else None, robot=robot,
    )  # fmt: skip


def test_features_stack_the_signals_and_their_history_in_the_spec_order():
    rec = recording(2)
    spec = FeatureSpec("toy", JOINTS, ("current", "q", "dq"), history=3, stride=2)
    assert spec.size == 3 * 3 * 3 and spec.span == 4 and len(spec.names) == spec.size
    X, k = spec.build(rec)
    assert X.shape == (len(rec) - 4, 27) and k[0] == 4 and k[-1] == len(rec) - 1
    # row for sample 10: [current(10), q(10), dq(10), current(8), ..., dq(6)]
    row = X[list(k).index(10)]
    want = np.concatenate([np.concatenate([rec.current[s], rec.q[s], rec.dq[s]])
                           for s in (10, 8, 6)])  # fmt: skip
    assert np.array_equal(row, want)
    assert spec.names[:2] == ("current[j1]", "current[j2]")
    assert spec.names[9] == "current[j1]@-2"
    model = np.arange(len(rec) * 3, dtype=float).reshape(-1, 3)
    Xm, _ = FeatureSpec("toy", JOINTS, ("tau_model",)).build(rec, tau_model=model)
    assert np.array_equal(Xm, model)
    Xs, _ = FeatureSpec("toy", JOINTS, ("sin_q", "cos_q")).build(rec)
    assert np.allclose(Xs, np.hstack([np.sin(rec.q), np.cos(rec.q)]), atol=1e-15)


def test_spec_round_trips_and_refuses_mismatches():
    spec = FeatureSpec("toy", JOINTS, ("current", "dq"), history=2)
    again = FeatureSpec.from_json(spec.to_json())
    assert again == spec
    spec.check_compatible(again)
    with pytest.raises(FeatureSpecMismatch, match="signals"):
        spec.check_compatible(FeatureSpec("toy", JOINTS, ("dq", "current"), history=2))
    with pytest.raises(FeatureSpecMismatch, match="robot"):
        spec.check_compatible(FeatureSpec("panda", JOINTS, ("current", "dq"), history=2))
    with pytest.raises(FeatureSpecMismatch, match="12"):
        spec.check_features(np.zeros((4, 11)))
    assert spec.check_features(np.zeros(12)).shape == (1, 12)
    with pytest.raises(NonFiniteError):
        spec.check_features(np.full((2, 12), np.nan))
    with pytest.raises(FeatureSpecMismatch, match="reorder"):
        spec.build(recording(1).reordered(("j2", "j1", "j3")))
    with pytest.raises(FeatureSpecMismatch, match="robot"):
        spec.build(recording(1, robot="other"))
    for bad in ('{"format": "x"}', "not json", '{"format": "forcesense.feature_spec/1"}'):
        with pytest.raises(InputError):
            FeatureSpec.from_json(bad)
    for kwargs in ({"signals": ("force",)}, {"signals": ()}, {"signals": ("q", "q")},
                   {"history": 0}, {"history": True}, {"stride": 2.0},
                   {"joint_names": ("a", "a")}):  # fmt: skip
        with pytest.raises(InputError):
            FeatureSpec(**{"robot": "toy", "joint_names": JOINTS, **kwargs})
    rec = recording(1)
    bare = Recording(t=rec.t, joint_names=JOINTS, q=rec.q, dq=rec.dq, robot="toy")
    with pytest.raises(InputError, match=r"no 'current'.*it has q, dq"):
        FeatureSpec("toy", JOINTS, ("current",)).build(bare)
    with pytest.raises(InputError, match="tau_model="):
        FeatureSpec("toy", JOINTS, ("tau_model",)).build(rec)
    with pytest.raises(InputError, match="needs more than"):
        FeatureSpec("toy", JOINTS, ("q",), history=100, stride=3).build(rec)


def test_training_set_targets_and_hybrid_residuals():
    recs = [recording(s) for s in range(3)]
    spec = FeatureSpec("toy", JOINTS, ("q", "dq"), history=2)
    data = make_training_set(recs, spec, "tau_ext")
    assert len(data) == 3 * 199 and data.Y.shape == (597, 3) and not data.hybrid
    assert data.target_names == JOINTS
    # every row's target is its recording's τ_ext at the row's sample
    for i, rec in enumerate(recs):
        rows = data.recording == i
        assert np.array_equal(data.Y[rows], rec.tau_ext[1:])
        assert np.array_equal(data.t[rows], rec.t[1:])
    base = [0.5 * r.tau_ext for r in recs]
    hyb = make_training_set(recs, spec, "tau_ext", base=base)
    assert hyb.hybrid and np.allclose(hyb.Y + hyb.base, hyb.truth)
    assert np.allclose(hyb.Y, 0.5 * data.Y)
    w = make_training_set(recs, spec, "wrench")
    assert w.frame == "ft" and w.target_names[0] == "fx" and w.Y.shape[1] == 6
    with pytest.raises(InputError, match="frames differ"):
        make_training_set([recording(0), recording(1, frame="other")], spec, "wrench")
    with pytest.raises(InputError, match="no 'wrench'"):
        make_training_set([recording(0, wrench=False)], spec, "wrench")
    with pytest.raises(InputError, match="target must be"):
        make_training_set(recs, spec, "force")
    with pytest.raises(InputError, match="one array per recording"):
        make_training_set(recs, spec, base=base[:2])
    with pytest.raises(InputError, match="no recordings"):
        make_training_set([], spec)


def test_splits_keep_recordings_and_time_blocks_apart():
    recs = [recording(s) for s in range(10)]
    spec = FeatureSpec("toy", JOINTS, ("q",), history=4, stride=3)
    data = make_training_set(recs, spec)
    tr, va, te = split_by_recording(data, seed=1)
    ids = [set(np.unique(p.recording)) for p in (tr, va, te)]
    assert [len(i) for i in ids] == [7, 2, 1]
    assert not (ids[0] & ids[1]) and not (ids[0] & ids[2]) and not (ids[1] & ids[2])
    assert len(tr) + len(va) + len(te) == len(data)
    again = split_by_recording(data, seed=1)
    assert np.array_equal(again[0].recording, tr.recording)
    tr, va, te = split_in_time(data)
    # no sample feeds two blocks: the row sample indices k = round(t·1000) per recording
    for i in range(10):
        ks = [np.round((p.t[p.recording == i] - i) * 1000).astype(int) for p in (tr, va, te)]
        used = [set(np.concatenate([k - m * 3 for m in range(4)])) for k in ks]
        assert not (used[0] & used[1]) and not (used[1] & used[2]) and not (used[0] & used[2])
        assert ks[0].max() < ks[1].min() <= ks[1].max() < ks[2].min()
    with pytest.raises(InputError, match="fractions"):
        split_in_time(data, (0.5, 0.5, 0.5))
    with pytest.raises(InputError, match="cannot fill"):
        split_by_recording(make_training_set(recs[:2], spec))


def test_custom_targets():
    recs = [recording(s) for s in range(2)]
    spec = FeatureSpec("toy", JOINTS, ("q",))
    force = [np.c_[r.q[:, :2], -r.q[:, 2]] for r in recs]
    data = make_training_set(recs, spec, "custom", custom=force, target_names=("a", "b", "c"))
    assert data.target_names == ("a", "b", "c") and np.array_equal(data.Y[:200], force[0])
    with pytest.raises(InputError, match="target_names"):
        make_training_set(recs, spec, "custom", custom=force)
    with pytest.raises(InputError, match="custom="):
        make_training_set(recs, spec, "tau_ext", custom=force, target_names=("a", "b", "c"))
    with pytest.raises(InputError):
        make_training_set(recs, spec, "custom", custom=[f[:, :2] for f in force],
                          target_names=("a", "b", "c"))  # fmt: skip

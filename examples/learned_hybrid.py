"""Level 3: a hybrid learned estimator that corrects the momentum observer, as a τ_ext estimator.

Twin recordings of a Panda driven from motor currents (with friction and a model mismatch the
observer does not know) train a small MLP ensemble on what the observer misses; wrapped in
:class:`~forcesense.learned.LearnedTorqueEstimator`, it is used like the observer itself (any
consumer of a :class:`~forcesense.sensorless.TorqueEstimator` takes it). Scored on recordings it
never saw against the simulator's true τ_ext. Ends with the RMSE ratio hybrid / observer.
Needs the ``sim`` and ``learn`` extras.

Usage::

    python examples/learned_hybrid.py
"""

from __future__ import annotations

import numpy as np

from forcesense.learned import (
    FeatureSpec,
    GenerationConfig,
    LearnedEstimator,
    LearnedTorqueEstimator,
    generate,
    make_training_set,
    model_based_observer,
    model_based_tau_ext,
)
from forcesense.learned.models import MLPConfig
from forcesense.learned.train import TrainConfig
from forcesense.robot import load_robot


def main() -> float:
    robot = load_robot("panda", load_meshes=False)
    recs = generate(GenerationConfig(duration=4.0), 12, seed=0, workers=1)  # MuJoCo twin
    train, test = recs[:9], recs[9:]  # split by recording: never score what was trained on
    base = model_based_tau_ext(robot, train)  # the observer's τ_ext on the training set
    spec = FeatureSpec.for_recording(train[0], ("current", "q", "dq", "tau_model"), history=3,
                                     stride=2)  # fmt: skip
    data = make_training_set(train, spec, "tau_ext", base=base, tau_model=base)
    rows = np.arange(len(data))
    model = LearnedEstimator.fit(data.subset(rows % 5 != 0), data.subset(rows % 5 == 0),
                                 model=MLPConfig(hidden=(64, 64)),
                                 config=TrainConfig(epochs=40), n_members=3)  # fmt: skip

    hybrid = LearnedTorqueEstimator(model, base=model_based_observer(robot))
    err_hybrid, err_observer = [], []
    observer = model_based_observer(robot)
    for rec in test:
        learned = hybrid.run(rec)  # an ExternalTorqueSeries, like observer.run(rec)
        ok = learned.valid  # the feature history is full and the observer has settled
        err_hybrid.append((learned.tau_ext - rec.tau_ext)[ok])
        err_observer.append((observer.run(rec).tau_ext - rec.tau_ext)[ok])
    rmse = [float(np.sqrt(np.mean(np.concatenate(e) ** 2))) for e in (err_hybrid, err_observer)]
    print(f"held-out τ_ext RMSE: hybrid {rmse[0]:.3f} N·m, observer {rmse[1]:.3f} N·m")
    ratio = rmse[0] / rmse[1]
    print(f"hybrid / observer: {ratio:.3f}")
    return ratio


if __name__ == "__main__":
    main()

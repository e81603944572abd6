import importlib

import pytest

MODULES = [
    "forcesense",
    "forcesense.errors",
    "forcesense.learned",
    "forcesense.learned.features",
    "forcesense.learned.dataset",
    "forcesense.learned.generate",
    "forcesense.learned.ood",
    "forcesense.spatial",
    "forcesense.units",
    "forcesense.io",
    "forcesense.ftsensor.structures",
    "forcesense.ftsensor.calibration",
    "forcesense.ftsensor.atical",
    "forcesense.ftsensor.loadset",
    "forcesense.ftsensor.alignment",
    "forcesense.ftsensor.axis_signs",
    "forcesense.ftsensor.netft",
    "forcesense.ftsensor.payload",
    "forcesense.ftsensor.payload_fit",
    "forcesense.ftsensor.compensator",
    "forcesense.ftsensor.poses",
    "forcesense.recording",
    "forcesense.robot",
    "forcesense.robot.drive",
    "forcesense.robot.identify",
    "forcesense.sim",
    "forcesense.sim.contacts",
    "forcesense.sim.scenarios",
    "forcesense.io.realdata",
    "forcesense.io.logs.load",
    "forcesense.sensorless.estimation.samples",
    "forcesense.sensorless.estimation.observer",
    "forcesense.sensorless.estimation.residual",
    "forcesense.sensorless.estimation.inputs",
    "forcesense.sensorless.contact.wrench",
    "forcesense.sensorless.events.collision",
    "forcesense.sensorless.events.intent",
    "forcesense.sensorless.contact.localization",
    "forcesense.sensorless.events.monitor",
    "forcesense.sensorless.contact.tracking",
    "forcesense.sensorless.touch",
    "forcesense.sensorless.touch.strokes",
    "forcesense.sensorless.touch.buttons",
    "forcesense.sensorless.touch.recognition",
    "forcesense.sensorless.contact.multicontact",
    "forcesense.sensorless",
    "forcesense.sensorless.replay",
    "forcesense.viz",
    "forcesense.viz.touch",
    "forcesense.viz.touch_rrd",
    "forcesense.viz.tactile",
    "forcesense.learned.streaming",
    "forcesense.learned.numpy_mlp",
    "forcesense.learned.ensemble",
    "forcesense.learned.train",
    "forcesense.learned.export",
    "forcesense.learned.estimator",
    "forcesense.tactile",
    "forcesense.tactile.taxel",
    "forcesense.tactile.calibration",
    "forcesense.tactile.array",
    "forcesense.tactile.slip",
    "forcesense.tactile.sim",
    "forcesense.tactile.explore",
    "forcesense.tactile.primitives",
]


@pytest.mark.parametrize("name", MODULES)
def test_every_name_in_all_exists(name):
    module = importlib.import_module(name)
    assert module.__all__, f"{name} has an empty __all__"
    for attr in module.__all__:
        assert hasattr(module, attr), f"{name}.__all__ lists {attr!r}, which does not exist"


def test_every_error_is_a_forcesense_error():
    from forcesense import errors

    for attr in errors.__all__:
        assert issubclass(getattr(errors, attr), errors.ForcesenseError)


def test_py_typed_is_shipped():
    from importlib.resources import files

    assert files("forcesense").joinpath("py.typed").is_file()

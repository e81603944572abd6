"""Tactile sensing (extrinsic): taxel arrays from the physics of one taxel to contacts and slip.

One concept per module::

    from forcesense.tactile import ArrayProcessor, SlipDetector, TaxelArray

    array = TaxelArray.grid(16, 16, 0.002)                  # 16 × 16 taxels, 2 mm pitch
    processor = ArrayProcessor(array, threshold=500.0)       # [Pa]
    result = processor.process(pressure, shear=shear, t=t)   # one frame [Pa]
    result.total_force, result.cop, result.contacts, result.wrench_in_link
    state = SlipDetector().update(result)                    # slip, incipient, confidence

* :mod:`.taxel`: capacitive (stiffening dielectric, fringe field, RC-timing read-out) and
  piezoresistive (force-sensing resistor, divider, ADC, hysteresis, creep) taxels, one module
  each;
* :mod:`.calibration`: per-taxel calibration (offset, gain, monotone curve), taring, dead and
  stuck taxels;
* :mod:`.array`: geometry (grids, arbitrary taxels on a surface), per-frame force, centre of
  pressure, contacts, shear and the wrench on the link; tracking contacts over frames
  (:class:`TaxelContactTracker`, named ``ContactTracker`` before 0.2.0);
* :mod:`.slip`: slip and incipient slip from frame streams, friction from the onset of slip;
* :mod:`.sim`: a MuJoCo fingertip pad with a grid of taxels (frames with ground truth; the
  ``sim`` extra);
* :mod:`.explore`, :mod:`.primitives`: contact point clouds, plane / sphere / cylinder fits,
  stiffness from force against indentation (both on the robust least squares of :mod:`.lsq`).

Units: SI (pressure [Pa], force [N], length [m]); a wrench is the one the environment applies
to the link (``docs/conventions.md``).
"""

from forcesense._moved import renamed_names
from forcesense.tactile.array import (
    ArrayProcessor,
    Contact,
    ContactEvent,
    FrameResult,
    TaxelArray,
    TaxelContactTracker,
    process_frame,
)
from forcesense.tactile.calibration import TaxelCalibration, fit_taxel_calibration
from forcesense.tactile.explore import ContactCloud, estimate_stiffness
from forcesense.tactile.primitives import fit_best, fit_ransac
from forcesense.tactile.slip import SlipConfig, SlipDetector, SlipState, estimate_friction

__all__ = [
    "ArrayProcessor",
    "Contact",
    "ContactCloud",
    "ContactEvent",
    "FrameResult",
    "SlipConfig",
    "SlipDetector",
    "SlipState",
    "TaxelArray",
    "TaxelCalibration",
    "TaxelContactTracker",
    "estimate_friction",
    "estimate_stiffness",
    "fit_best",
    "fit_ransac",
    "fit_taxel_calibration",
    "process_frame",
]

_RENAMED = {"ContactTracker": "TaxelContactTracker"}  # renamed in 0.2.0: old → new

__getattr__ = renamed_names(__name__, _RENAMED)

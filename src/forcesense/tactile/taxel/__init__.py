"""Physics of one taxel and its read-out: capacitive and piezoresistive.

Two transducers, each with a forward chain (load → physics → read-out counts) and its inverse
(counts → electrical quantity → load):

* :mod:`.capacitive`: a parallel-plate taxel over a strain-stiffening dielectric (optionally
  with Palmer's fringe-field correction) read by an RC timer (:class:`CapacitiveTaxel`,
  :class:`RcTimer`, :class:`CapacitiveChain`);
* :mod:`.piezoresistive`: a force-sensing resistor (power law, hysteresis, creep) in a voltage
  divider read by an ADC (:class:`ForceSensingResistor`, :class:`PiezoresistiveChain`);
* :mod:`.reading`: the counts both return, with their saturation mask (:class:`TaxelReading`).

Per-taxel calibration, taring and dead or stuck taxels: :mod:`forcesense.tactile.calibration`.
Noise is drawn only from the :class:`numpy.random.Generator` the caller passes.
"""

from forcesense.tactile.taxel.capacitive import (
    EPSILON_0,
    CapacitiveChain,
    CapacitiveTaxel,
    RcTimer,
)
from forcesense.tactile.taxel.piezoresistive import ForceSensingResistor, PiezoresistiveChain
from forcesense.tactile.taxel.reading import TaxelReading

__all__ = [
    "EPSILON_0",
    "CapacitiveChain",
    "CapacitiveTaxel",
    "ForceSensingResistor",
    "PiezoresistiveChain",
    "RcTimer",
    "TaxelReading",
]

"""Taxel arrays: geometry, per-frame force, centre of pressure, contacts and the wrench on the link.

* :mod:`.geometry`: :class:`TaxelArray`, where the taxels sit on the link they are mounted on
  (positions, outward normals, tangents, areas, all in the link frame);
* :mod:`.frame`: :class:`ArrayProcessor` turns one frame of pressures [Pa] into a
  :class:`FrameResult` (total normal force, centre of pressure, contacts, wrench on the link);
* :mod:`.segmentation`: the neighbour graph of an arbitrary layout and its components;
* :mod:`.tracking`: :class:`TaxelContactTracker` gives the contacts of a stream of frames
  persistent ids and reports onset and release events.
"""

from forcesense._moved import renamed_names
from forcesense.tactile.array.frame import ArrayProcessor, Contact, FrameResult, process_frame
from forcesense.tactile.array.geometry import TaxelArray
from forcesense.tactile.array.tracking import ContactEvent, TaxelContactTracker

__all__ = [
    "ArrayProcessor",
    "Contact",
    "ContactEvent",
    "FrameResult",
    "TaxelArray",
    "TaxelContactTracker",
    "process_frame",
]

_RENAMED = {"ContactTracker": "TaxelContactTracker"}  # renamed in 0.2.0: old → new

__getattr__ = renamed_names(__name__, _RENAMED)

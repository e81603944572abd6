"""Estimates on screen: a PNG report (matplotlib) and a Rerun ``.rrd`` file of what the robot felt.

Both need the optional ``viz`` extra (``pip install 'forcesense[viz]'``: ``rerun-sdk`` and
``matplotlib``); they are imported only when a function runs, and a missing one raises
:class:`~forcesense.errors.MissingDependencyError`.

* :func:`write_rrd` (:mod:`.rrd`): the robot's link meshes moving with q, true and estimated
  force arrows at the contact points, localized contacts, and every time series on a ``time``
  timeline [s]; open it with ``rerun FILE.rrd``.
* :func:`write_report` (:mod:`.report`): estimated against reference signals, their errors,
  the detected events and a summary table in one PNG; it returns the summary numbers.
* :func:`report_summary`: the same numbers without drawing.
* :func:`write_touch_png` (:mod:`.touch`): a link's mesh with true and estimated contact
  points and a reconstructed stroke.
* :func:`write_touch_rrd` (:mod:`.touch_rrd`): the same touch as a Rerun file, in the link's
  frame: the mesh, the points as time series, the stroke and virtual buttons (entity paths in
  :data:`TOUCH_ENTITY_PATHS`).

All write atomically: the file is written whole or not at all (the Rerun writers share
:mod:`.rerun_io`).
"""

from forcesense.viz.report import report_summary, write_report
from forcesense.viz.rrd import ENTITY_PATHS, write_rrd
from forcesense.viz.touch import write_touch_png
from forcesense.viz.touch_rrd import TOUCH_ENTITY_PATHS, write_touch_rrd

__all__ = [
    "ENTITY_PATHS",
    "TOUCH_ENTITY_PATHS",
    "report_summary",
    "write_report",
    "write_rrd",
    "write_touch_png",
    "write_touch_rrd",
]

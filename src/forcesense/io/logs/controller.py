"""A controller's own wrench estimate from a log, as a reference: :func:`controller_wrench`.

Robot controllers log their own estimate of the wrench at the tool (UR's ``log_tcp_force``,
libfranka's ``O_F_ext_hat_K``): a mapping stream of kind ``tcp_wrench``. Its mount
(``[mounts.<stream>]``, :mod:`forcesense.io.logs.mount`) puts it into forcesense's convention
(the wrench the environment applies, in the axes of a URDF frame); without a mount the
stream's ``frame`` is taken as that frame and its sign as ours.
"""

from __future__ import annotations

import os

import numpy as np

from forcesense._validate import FloatArray
from forcesense.io.logs.align import align_streams
from forcesense.io.logs.load import load_log
from forcesense.io.logs.mapping import LogMapping, resolve_mapping
from forcesense.io.logs.mount import WrenchMount

__all__ = ["controller_wrench"]


def controller_wrench(path: str | os.PathLike[str], mapping: LogMapping | str | os.PathLike[str],
                      t: FloatArray) -> tuple[FloatArray, str] | None:  # fmt: skip
    """The log's ``tcp_wrench`` stream at times ``t`` [s], mounted: ((N, 6|3), frame) or None.

    None when the mapping has no ``tcp_wrench`` stream, its (optional) file is absent, or it
    names no frame and has no mount. Rows outside the stream are NaN.
    """
    m = resolve_mapping(mapping)
    names = [s.name for s in m.streams if s.kind == "tcp_wrench"]
    if not names:
        return None
    name = names[0]
    streams = load_log(path, m, streams=list(dict.fromkeys([m.reference, name])))
    if name not in streams:
        return None
    mount = m.mounts.get(name)
    if mount is None:
        frame = m.stream(name).frame
        if not frame:
            return None
        mount = WrenchMount(frame, where=f"[mounts.{name}]")
    a = align_streams(streams, reference=np.asarray(t, float), names=[name])
    w = np.where(a.valid[name][:, None], a.values[name], np.nan)
    return mount.apply(w), mount.parent

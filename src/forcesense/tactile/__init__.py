"""Tactile sensing (extrinsic): taxel arrays from the physics of one taxel to contacts and slip.

Modules: :mod:`.taxel` (capacitive and piezoresistive taxels, read-out, per-taxel calibration,
dead and stuck taxels), :mod:`.array` (geometry, per-frame force, centre of pressure, contacts
and the wrench on the link; contact tracking over frames), :mod:`.slip` (slip and incipient
slip, friction from slip onset), :mod:`.sim` (a MuJoCo fingertip with a grid of taxels:
frames with ground truth) and :mod:`.explore` (contact point clouds, primitive fits,
stiffness). Units: SI (pressure [Pa], force [N], length [m]).
"""

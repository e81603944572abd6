"""A MuJoCo fingertip pad with a grid of taxels, pressed and slid by an object: frames with truth.

The pad is a bed of ``rows × cols`` compliant springs (a Winkler foundation): each taxel is its
own box geom of ``pitch × pitch`` on one static pad body, its top face at ``z = 0`` of the pad
frame (normal +z out of the pad, the object above it). Taxel ``(r, c)`` sits at
``x = (c − (cols − 1)/2)·pitch``, ``y = (r − (rows − 1)/2)·pitch``, index ``r·cols + c``: the
layout of :meth:`forcesense.tactile.array.TaxelArray.grid`. The pad frame is MuJoCo's world frame.

MuJoCo's own box-versus-object contacts sit at the nearest point of each box, with tilted normals
at box edges (the object would plough into the sides of the taxels). Each step therefore keeps
one contact per touched taxel and rewrites it before the constraints are built: at the taxel's
centre, normal along the pad's +z, penetration = the object's local indentation at that centre.
The soft contact (constant impedance, ``solref < 0``) then gives a per-taxel normal force
``f_i = k·δ_i`` (``taxel_stiffness``), and MuJoCo's elliptic friction cone bounds each taxel's
tangential force by ``μ·f_i``. A large ``impratio`` keeps the creep of the soft friction below
about 0.1 mm/s before gross slip.

The object has three slide joints (no rotation, so a sphere slides rather than rolls) and no
gravity acts: the press is a force ``−normal_force·z`` on the object, ramped in over
:data:`PRESS_RAMP`. From ``ramp_start`` a drive pulls it along ``direction`` through a spring
whose anchor moves so that, while the object sticks, the tangential force grows at
``tangential_rate`` up to ``tangential_limit``; once it slips the object follows the anchor at
about ``slide_speed``. Gross slip starts when the tangential force reaches ``μ·normal_force``.

Frames are read from the state at the start of each recorded step (forces and velocity of the
same instant). Forces are what the object (the environment) applies to the pad: the pressing
force has ``F_z < 0``; ``pressure = −f_z/area ≥ 0`` and ``shear = (f_x, f_y)/area`` per taxel,
so the shear points the way the object is pulled.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from forcesense._validate import FloatArray, positive
from forcesense.errors import InputError, MissingDependencyError

__all__ = ["OBJECTS", "PRESS_RAMP", "SlipScenario", "TactileRecording", "simulate_slip"]

OBJECTS = ("sphere",)
"""Object shapes; sizes [m]: sphere (radius,). (Flat boxes and capsules are not supported yet:
with them MuJoCo's elliptic friction cones saturated under a pure press in our trials.)"""

PRESS_RAMP = 0.05
"""Time [s] over which the normal force ramps in from zero (then held)."""

_DEFAULT_SIZE = {"sphere": (0.01,)}
_IMPEDANCE = 0.5  # constant solimp: the contact force is linear in the indentation
_IMPRATIO = 1000.0  # stiff friction rows: creep ≪ the slip threshold
# Static force per unit indentation of MuJoCo's soft contact is k_s/(2·A·d·(1−d)) for
# solref = (−k_s, −b_s), solimp = (d, d, ·), inverse weight A of the object (the factor 2
# measured in a static press; the damping scales alike).
_STATIC_GAIN = 2.0


@dataclass(frozen=True)
class SlipScenario:
    """A press-then-pull experiment on a taxel pad.

    Args:
        rows, cols: taxel grid (pad frame: rows along y, columns along x).
        pitch: taxel spacing [m]; each taxel is a ``pitch × pitch`` square.
        object: one of :data:`OBJECTS`.
        object_size: sizes [m] (see :data:`OBJECTS`); None: a shape's default.
        object_mass: [kg].
        start_xy: initial (x, y) of the object's centre over the pad [m].
        normal_force: press [N], > 0.
        friction: Coulomb friction coefficient μ [-] of taxels and object, > 0.
        tangential_rate: growth of the tangential force [N/s]; 0: a stable hold.
        tangential_limit: the tangential force stops growing here [N]; None: no limit.
        ramp_start: time the tangential ramp starts [s].
        direction: direction of the pull in the pad's x–y plane [rad] (0: +x).
        slide_speed: speed of the drive anchor, the sliding speed after slip [m/s].
        taxel_stiffness: normal stiffness of one taxel [N/m].
        taxel_damping: normal damping of one taxel [N·s/m].
        duration: [s]. dt: simulation step [s]. frame_rate: frames per second [Hz], a whole
            fraction of 1/dt.
        slip_threshold: relative tangential speed above which a frame counts as slip [m/s].
        pressure_noise: standard deviation of white noise on pressure and shear [Pa].
        seed: seed of the noise.
    """

    rows: int = 16
    cols: int = 16
    pitch: float = 0.002
    object: str = "sphere"
    object_size: tuple[float, ...] | None = None
    object_mass: float = 0.02
    start_xy: tuple[float, float] = (0.0, 0.0)
    normal_force: float = 2.0
    friction: float = 0.5
    tangential_rate: float = 4.0
    tangential_limit: float | None = None
    ramp_start: float = 0.2
    direction: float = 0.0
    slide_speed: float = 0.01
    taxel_stiffness: float = 300.0
    taxel_damping: float = 1.0
    duration: float = 1.0
    dt: float = 0.0005
    frame_rate: float = 1000.0
    slip_threshold: float = 0.001
    pressure_noise: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("rows", "cols"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise InputError(f"{name} must be a positive integer, got {v!r}", field=name)
        if self.object not in OBJECTS:
            raise InputError(
                f"unknown object {self.object!r}; use one of {', '.join(OBJECTS)}", field="object"
            )
        size = self.sizes
        want = len(_DEFAULT_SIZE[self.object])
        if len(size) != want:
            raise InputError(
                f"a {self.object} needs {want} size(s) [m], got {len(size)}", field="object_size"
            )
        for s in size:
            positive(s, "object_size", unit="m")
        for name, unit in (("pitch", "m"), ("object_mass", "kg"), ("normal_force", "N"),
                           ("friction", "-"), ("slide_speed", "m/s"), ("taxel_stiffness", "N/m"),
                           ("taxel_damping", "N·s/m"), ("duration", "s"), ("dt", "s"),
                           ("frame_rate", "Hz"), ("slip_threshold", "m/s")):  # fmt: skip
            positive(getattr(self, name), name, unit=unit)
        for name, unit in (("tangential_rate", "N/s"), ("ramp_start", "s"),
                           ("pressure_noise", "Pa")):  # fmt: skip
            positive(getattr(self, name), name, allow_zero=True, unit=unit)
        if self.tangential_limit is not None:
            positive(self.tangential_limit, "tangential_limit", unit="N")
        if len(self.start_xy) != 2 or not all(math.isfinite(float(v)) for v in self.start_xy):
            raise InputError("start_xy must be two finite numbers [m]", field="start_xy")
        if not math.isfinite(float(self.direction)):
            raise InputError("direction must be finite [rad]", field="direction")
        ratio = 1.0 / (self.frame_rate * self.dt)
        if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-6 * ratio:
            raise InputError(
                f"1/(frame_rate·dt) = {ratio:g} must be a whole number ≥ 1: frames are sampled "
                "from the simulation steps",
                field="frame_rate",
            )

    @property
    def sizes(self) -> tuple[float, ...]:
        """The object's sizes [m] (the default of its shape when ``object_size`` is None)."""
        if self.object_size is None:
            return _DEFAULT_SIZE.get(self.object, ())
        return tuple(float(s) for s in self.object_size)

    @property
    def pad_half_width(self) -> tuple[float, float]:
        """Half the pad's extent along x and y [m]."""
        return self.cols * self.pitch / 2, self.rows * self.pitch / 2


@dataclass(frozen=True, eq=False)
class TactileRecording:
    """Frames of a taxel pad with ground truth; arrays read-only, pad frame, SI units.

    Attributes:
        t: frame times (N,) [s].
        pressure: (N, rows, cols) [Pa], compressive normal force / taxel area (+ noise).
        shear: (N, rows, cols, 2) [Pa], tangential force the object applies / area, pad (x, y).
        rows, cols, pitch [m]: the grid; taxel_area [m²].
        taxel_positions: (rows·cols, 3) [m], taxel centres on the pad surface, index r·cols + c.
        true_force: (N, 3) [N], total force the object applies to the pad (F_z < 0 pressing).
        true_cop: (N, 3) [m], centre of pressure on the pad surface (NaN without contact):
            the force-weighted mean of the taxel centres, what noise-free frames give.
        contact_point: (N, 3) [m], the point of the pad surface under the object's centre
            (NaN without contact): the physical truth a centre of pressure estimates (the
            sphere's imprint is symmetric about it).
        relative_velocity: (N, 3) [m/s], object velocity relative to the pad.
        slip: (N,) bool, relative tangential speed above the threshold.
        slip_onset: first slip frame time [s], None if it never slips.
        normal_force: (N,) commanded press [N]. tangential_force: (N,) applied pull [N].
        limit_fraction: (N,) share of the loaded taxels at their friction limit
            (|f_t| ≥ 0.99·μ·f_n): local (incipient) slip at the rim of the contact.
        friction: μ of the scene [-]. slip_threshold [m/s].
    """

    t: FloatArray
    pressure: FloatArray
    shear: FloatArray
    rows: int
    cols: int
    pitch: float
    taxel_area: float
    taxel_positions: FloatArray
    true_force: FloatArray
    true_cop: FloatArray
    contact_point: FloatArray
    relative_velocity: FloatArray
    slip: np.ndarray[Any, np.dtype[np.bool_]]
    slip_onset: float | None
    normal_force: FloatArray
    tangential_force: FloatArray
    limit_fraction: FloatArray
    friction: float
    slip_threshold: float

    def __len__(self) -> int:
        return int(self.t.shape[0])


def _taxel_centres(sc: SlipScenario) -> FloatArray:
    r, c = np.divmod(np.arange(sc.rows * sc.cols), sc.cols)
    x = (c - (sc.cols - 1) / 2) * sc.pitch
    y = (r - (sc.rows - 1) / 2) * sc.pitch
    return np.column_stack([x, y, np.zeros_like(x)]).astype(float)


def _scene_xml(sc: SlipScenario, centres: FloatArray) -> str:
    d = _IMPEDANCE
    inv_weight = 1.0 / sc.object_mass  # the object only translates: A = 1/m
    k_s = sc.taxel_stiffness * _STATIC_GAIN * d * (1 - d) * inv_weight
    b_s = sc.taxel_damping * _STATIC_GAIN * (1 - d) * inv_weight
    half, h = sc.pitch / 2, sc.pitch / 2
    taxels = "".join(
        f'<geom name="taxel{i}" type="box" size="{half} {half} {h}" '
        f'pos="{float(x)!r} {float(y)!r} {-h!r}"/>'
        for i, (x, y, _) in enumerate(centres)
    )
    radius = sc.sizes[0]
    shape, z0 = f'type="sphere" size="{radius!r}"', radius
    x0, y0 = (float(v) for v in sc.start_xy)
    joints = "".join(f'<joint name="{a}" type="slide" axis="{ax}"/>'
                     for a, ax in (("x", "1 0 0"), ("y", "0 1 0"), ("z", "0 0 1")))  # fmt: skip
    return (
        f'<mujoco><option timestep="{sc.dt!r}" gravity="0 0 0" cone="elliptic" '
        f'impratio="{_IMPRATIO}"/>'
        f'<default><geom solref="{-k_s!r} {-b_s!r}" solimp="{d} {d} 0.001" '
        f'friction="{sc.friction!r} 0 0" contype="1" conaffinity="0"/></default>'
        f'<worldbody><body name="pad">{taxels}</body>'
        f'<body name="object" pos="{x0!r} {y0!r} {z0!r}">{joints}'
        f'<geom name="object" {shape} mass="{sc.object_mass!r}" contype="0" conaffinity="1"/>'
        "</body></worldbody></mujoco>"
    )


def _indentation(sc: SlipScenario, centre: FloatArray, taxels: FloatArray) -> FloatArray:
    """Depth [m] of the object's lower surface below the pad surface at each taxel centre."""
    dx, dy = taxels[:, 0] - centre[0], taxels[:, 1] - centre[1]
    r2 = dx * dx + dy * dy
    rad2 = sc.sizes[0] ** 2
    return np.where(r2 < rad2, np.sqrt(np.maximum(rad2 - r2, 0.0)) - centre[2], -1.0)


_FRAME_UP = np.array([0, 0, 1, 1, 0, 0, 0, 1, 0], dtype=float)  # normal +z, tangents x, y
_FRAME_DOWN = np.array([0, 0, -1, 0, 1, 0, 1, 0, 0], dtype=float)  # normal −z, tangents y, x


def _rewrite_contacts(d: Any, object_geom: int, depth: FloatArray, taxels: FloatArray) -> None:
    """One contact per indented taxel, at its centre, normal along the pad's z."""
    used = np.zeros(depth.shape[0], dtype=bool)
    for j in range(d.ncon):
        c = d.contact[j]
        taxel = c.geom2 if c.geom1 == object_geom else c.geom1  # taxel geom id = taxel index
        if used[taxel] or depth[taxel] <= 0.0:
            c.exclude = 1  # MuJoCo builds no constraint for an excluded contact
            continue
        used[taxel] = True
        # The contact normal points from geom1 to geom2.
        c.frame[:] = _FRAME_UP if c.geom1 == taxel else _FRAME_DOWN
        c.dist = -depth[taxel]
        c.pos[:] = (taxels[taxel, 0], taxels[taxel, 1], -depth[taxel] / 2)


def simulate_slip(scenario: SlipScenario) -> TactileRecording:
    """Press an object onto the taxel pad, pull it sideways, record frames with ground truth.

    Args:
        scenario: the experiment (geometry, loads, timing, noise).

    Returns:
        The frames (pressure, shear) and the truth (force, centre of pressure, relative
        velocity, slip, slip onset) in the pad frame.

    Raises:
        MissingDependencyError: mujoco is not installed.
    """
    try:
        import mujoco
    except ImportError:  # pragma: no cover
        raise MissingDependencyError("mujoco", "sim") from None

    sc = scenario
    taxels = _taxel_centres(sc)
    n_tax = taxels.shape[0]
    m = mujoco.MjModel.from_xml_string(_scene_xml(sc, taxels))
    d = mujoco.MjData(m)
    body = int(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "object"))
    geom = int(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "object"))
    skip_pos = int(mujoco.mjtStage.mjSTAGE_POS)

    u = np.array([math.cos(sc.direction), math.sin(sc.direction), 0.0])
    stiff = sc.tangential_rate / sc.slide_speed if sc.tangential_rate > 0 else 1.0
    damp = 2.0 * math.sqrt(stiff * sc.object_mass)
    limit = math.inf if sc.tangential_limit is None else sc.tangential_limit

    n_steps = round(sc.duration / sc.dt)
    every = round(1.0 / (sc.frame_rate * sc.dt))
    n_frames = (n_steps + every - 1) // every
    t = np.zeros(n_frames)
    f_taxel = np.zeros((n_frames, n_tax, 3))
    vel = np.zeros((n_frames, 3))
    centre = np.zeros((n_frames, 3))
    cmd_n, cmd_t = np.zeros(n_frames), np.zeros(n_frames)
    limit_fraction = np.zeros(n_frames)
    f6 = np.zeros(6)
    k = 0
    for step in range(n_steps):
        time = step * sc.dt
        f_n = sc.normal_force * min(1.0, time / PRESS_RAMP)
        f_cmd = min(sc.tangential_rate * max(0.0, time - sc.ramp_start), limit)
        # Drive spring: anchor at f_cmd/stiff ahead of the start, damper on the object's speed.
        along = float(u @ d.qpos[:3])  # slide joints: displacement from the start
        f_t = f_cmd - stiff * along - damp * float(u @ d.qvel[:3])
        d.xfrc_applied[body, :3] = f_t * u - np.array([0.0, 0.0, f_n])

        mujoco.mj_fwdPosition(m, d)
        depth = _indentation(sc, d.xpos[body], taxels)
        _rewrite_contacts(d, geom, depth, taxels)
        mujoco.mj_makeConstraint(m, d)
        mujoco.mj_island(m, d)  # the islands of the new constraints (else stale memory is read)
        mujoco.mj_projectConstraint(m, d)
        mujoco.mj_forwardSkip(m, d, skip_pos, 0)

        if step % every == 0:
            t[k], cmd_n[k], cmd_t[k] = time, f_n, f_t
            vel[k] = d.qvel[:3]
            centre[k] = d.xpos[body]
            at_limit = loaded = 0
            for j in range(d.ncon):
                c = d.contact[j]
                if c.exclude:
                    continue
                mujoco.mj_contactForce(m, d, j, f6)
                on_geom2 = c.frame.reshape(3, 3).T @ f6[:3]  # force geom1 applies to geom2
                taxel = c.geom2 if c.geom1 == geom else c.geom1
                f_taxel[k, taxel] = on_geom2 if c.geom2 == taxel else -on_geom2
                if f6[0] > 1e-9:
                    loaded += 1
                    at_limit += math.hypot(f6[1], f6[2]) >= 0.99 * c.friction[0] * f6[0]
            limit_fraction[k] = at_limit / loaded if loaded else 0.0
            k += 1
        mujoco.mj_Euler(m, d)

    return _recording(sc, taxels, t, f_taxel, vel, centre, cmd_n, cmd_t, limit_fraction)


def _recording(
    sc: SlipScenario,
    taxels: FloatArray,
    t: FloatArray,
    f_taxel: FloatArray,
    vel: FloatArray,
    centre: FloatArray,
    cmd_n: FloatArray,
    cmd_t: FloatArray,
    limit_fraction: FloatArray,
) -> TactileRecording:
    n = t.shape[0]
    area = sc.pitch * sc.pitch
    pressure = (-f_taxel[:, :, 2] / area).reshape(n, sc.rows, sc.cols)
    shear = (f_taxel[:, :, :2] / area).reshape(n, sc.rows, sc.cols, 2)
    if sc.pressure_noise > 0:
        rng = np.random.default_rng(sc.seed)
        pressure = pressure + rng.normal(0.0, sc.pressure_noise, pressure.shape)
        shear = shear + rng.normal(0.0, sc.pressure_noise, shear.shape)
    true_force = f_taxel.sum(axis=1)
    w = np.maximum(-f_taxel[:, :, 2], 0.0)
    total = w.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        cop = (w @ taxels) / total[:, None]
    cop[total <= 0] = np.nan
    point = np.column_stack([centre[:, :2], np.zeros(n)])
    point[total <= 0] = np.nan
    slip = np.hypot(vel[:, 0], vel[:, 1]) > sc.slip_threshold
    onset = float(t[np.argmax(slip)]) if slip.any() else None
    arrays = [t, pressure, shear, taxels, true_force, cop, point, vel, slip, cmd_n, cmd_t,
              limit_fraction]  # fmt: skip
    for a in arrays:
        a.setflags(write=False)
    return TactileRecording(
        t=t, pressure=pressure, shear=shear, rows=sc.rows, cols=sc.cols, pitch=sc.pitch,
        taxel_area=area, taxel_positions=taxels, true_force=true_force, true_cop=cop,
        contact_point=point, relative_velocity=vel, slip=slip, slip_onset=onset, normal_force=cmd_n,
        tangential_force=cmd_t, limit_fraction=limit_fraction, friction=sc.friction,
        slip_threshold=sc.slip_threshold,
    )  # fmt: skip

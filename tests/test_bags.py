"""ROS bags in and out (forcesense.io.bags: read, write) and the bag benchmark.

Real data: the unmodified UR3 messages in tests/data/ur3_bags_aspectum (see its README),
checked against rosbags' own per-message deserialization. Other bags are written by the
tests: with forcesense's writer (round trips, in all three storage formats) and with plain
rosbags (independent checks: several clocks, Franka's state, bad inputs); damage (cut files,
corrupt chunks) is made in tmp_path.
"""

import sqlite3
import struct
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rosbags")

from rosbags.highlevel import AnyReader
from rosbags.rosbag1 import Reader as Reader1
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2

from benchutil import check_finite, run_quick
from forcesense.errors import InputError, MissingDependencyError, UnitError
from forcesense.io.bags import (
    BagCorruptError,
    BagDamageWarning,
    BagError,
    BagMapping,
    BagTopicError,
    BagTypeError,
    EmptyTopicError,
    JointNameError,
    JointStateTopic,
    TopicSpec,
    WrenchTopic,
    bag_mapping_from_dict,
    bag_topics,
    encode_messages,
    load_bag,
    read_bag,
    read_bag_mapping_toml,
    time_origin_ns,
    typestore,
    write_bag,
    write_estimates,
    write_recording_bag,
)
from forcesense.io.bags import write as bag_write
from forcesense.io.bags.decode import decode_block
from forcesense.recording import Recording, RecordingError

DATA = Path(__file__).resolve().parent / "data" / "ur3_bags_aspectum"
CUT = DATA / "id1_cut.bag"
UR3_MAP = DATA / "ur3_aspectum.toml"
UR_JOINTS = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
BAG_NAMES = ("Base", "Shoulder", "Elbow", "Wrist 1", "Wrist 2", "Wrist 3")
T0 = 1_700_000_000_123_456_789
STORAGES = ["rec.mcap", "rec.db3", "rec.bag", "folder_mcap", "folder_sqlite3"]


def _plain_read(path, topic):
    """rosbags' own reading: per message, deserialize (the independent reference)."""
    out = {"recv": [], "stamp": [], "name": [], "q": [], "dq": [], "eff": [], "frame": []}
    with AnyReader([Path(path)]) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        for c, t, raw in reader.messages(connections=conns):
            m = reader.deserialize(raw, c.msgtype)
            out["recv"].append(t)
            out["stamp"].append(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec)
            out["name"].append(tuple(m.name))
            out["q"].append(m.position)
            out["dq"].append(m.velocity)
            out["eff"].append(m.effort)
            out["frame"].append(m.header.frame_id)
    for k in ("recv", "stamp", "q", "dq", "eff"):
        out[k] = np.array(out[k])
    return out


def _recording(n=400, nv=3, seed=0, t_start=0.25, rate=1000.0, wrench=True):
    rng = np.random.default_rng(seed)
    t = t_start + np.arange(n) / rate
    names = tuple(f"j{k}" for k in range(nv))
    return Recording(
        t,
        names,
        rng.normal(size=(n, nv)),
        rng.normal(size=(n, nv)),
        tau=rng.normal(size=(n, nv)),
        current=rng.normal(size=(n, nv)),
        wrench=rng.normal(size=(n, 6)) if wrench else None,
        ft_frame="ft_sensor" if wrench else None,
    )


def _mapping(effort="torque"):
    return BagMapping(
        (
            TopicSpec("js", "/joint_states", effort=effort),
            TopicSpec("ft", "/ft_sensor/wrench", required=False),
        )
    )


def _target(tmp_path, name):
    if name.startswith("folder_"):
        return tmp_path / "bag", name.split("_")[1]
    return tmp_path / name, None


@pytest.fixture(scope="module")
def ur3_plain():
    return _plain_read(CUT, "/arm")


# ------------------------------------------------------------------------------ real UR3 bag
def test_ur3_cut_is_small_and_licensed():
    assert CUT.stat().st_size < 300_000
    assert "MIT License" in (DATA / "LICENSE").read_text()
    assert "aspectum/ur3-force-estimation" in (DATA / "README.md").read_text()
    assert bag_topics(CUT) == {"/arm": ("sensor_msgs/msg/JointState", 700)}


def test_ur3_reads_like_rosbags(ur3_plain):
    ref = ur3_plain
    assert set(ref["name"]) == {BAG_NAMES}
    assert len(ref["recv"]) == 700
    rec = read_bag(CUT, UR3_MAP)
    assert rec.joint_names == UR_JOINTS
    assert rec.robot == "ur3"
    assert len(rec) == 700
    assert np.all(np.diff(rec.t) > 0)
    # header stamps, relative to the first one; the bag's clock in metadata
    bag = rec.metadata["bag"]
    assert bag["t0_ns"] == ref["stamp"][0]
    np.testing.assert_allclose(rec.t, (ref["stamp"] - ref["stamp"][0]) * 1e-9, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(rec.q, ref["q"])
    np.testing.assert_array_equal(rec.dq, ref["dq"])
    np.testing.assert_array_equal(rec.tau, ref["eff"])
    assert rec.current is None and rec.wrench is None
    topic = bag["topics"]["arm"]
    assert topic["time_source"] == "header"
    assert topic["bag_joint_names"] == list(BAG_NAMES)
    assert topic["messages"] == 700 and topic["reordered"] == 0
    # what the README says: received 0.1-4.5 ms after the header stamp
    lag = topic["receive_minus_header_s"]
    assert 0 < lag["min"] < lag["median"] < lag["max"] < 0.005
    assert bag["damage"] == [] and bag["reader"] == "rosbags"
    # 125 Hz, and the arm starts moving in the cut
    assert 120 < rec.rate < 130
    assert np.abs(rec.dq[:100]).max() == 0 and np.abs(rec.dq[-100:]).max() > 0.5
    assert rec.metadata["gaps"]["arm.q"] == []


def test_ur3_receive_time_and_name_order(ur3_plain):
    ref = ur3_plain
    rec = read_bag(CUT, UR3_MAP, time="receive", time_origin="absolute")
    np.testing.assert_allclose(rec.t, ref["recv"] * 1e-9, rtol=0, atol=1e-6)
    assert rec.metadata["bag"]["t0_ns"] == 0
    # columns follow the order asked for, by name
    order = (3, 0, 5, 1, 4, 2)
    wanted = tuple(UR_JOINTS[i] for i in order)
    rec2 = read_bag(CUT, UR3_MAP, joint_names=wanted)
    assert rec2.joint_names == wanted
    np.testing.assert_array_equal(rec2.q, ref["q"][:, order])
    np.testing.assert_array_equal(rec2.tau, ref["eff"][:, order])


def test_ur3_with_the_robot_model():
    from forcesense.robot import load_robot

    robot = load_robot("ur3", load_meshes=False)
    rec = read_bag(CUT, UR3_MAP, robot=robot)
    assert rec.joint_names == robot.joint_names
    assert rec.robot == robot.name


def test_ur3_without_mapping(ur3_plain):
    rec = read_bag(CUT)
    assert rec.joint_names == BAG_NAMES
    np.testing.assert_array_equal(rec.q, ur3_plain["q"])
    with pytest.raises(JointNameError) as err:
        read_bag(CUT, joint_names=UR_JOINTS)  # model names without a joint_map
    assert err.value.bag_names == BAG_NAMES and err.value.model_names == UR_JOINTS
    assert "Wrist 1" in str(err.value) and "wrist_1_joint" in str(err.value)
    assert "joint_map" in str(err.value)


def test_ur3_truncated(tmp_path, ur3_plain):
    data = CUT.read_bytes()
    with Reader1(CUT) as r:
        chunks = [c.pos for c in r.chunk_infos]
    cases = {
        "inside chunk 2": chunks[1] + 30_000,
        "between chunks": chunks[2],
        "end": len(data) - 50,
    }
    for what, size in cases.items():
        p = tmp_path / f"cut_{size}.bag"
        p.write_bytes(data[:size])
        with pytest.warns(BagDamageWarning, match="damaged"):
            rec = read_bag(p, UR3_MAP)
        n = len(rec)
        assert 200 < n <= 700, what
        np.testing.assert_array_equal(rec.q, ur3_plain["q"][:n])  # a prefix, intact
        (damage,) = rec.metadata["bag"]["damage"]
        assert damage["offset"] <= size and not damage["resumed"]
        assert damage["messages_read"] >= n
        assert "scanner" in rec.metadata["bag"]["reader"]
        with pytest.raises(BagCorruptError) as err:
            read_bag(p, UR3_MAP, strict=True)
        assert err.value.damage and "strict=False" in str(err.value)
    # a file cut inside chunk 2 still gives up the messages of chunk 2 before the cut
    p = tmp_path / f"cut_{cases['inside chunk 2']}.bag"
    with pytest.warns(BagDamageWarning):
        assert len(read_bag(p, UR3_MAP)) > 224 + 50


def test_ur3_corrupt_chunk_is_skipped(tmp_path, ur3_plain):
    data = bytearray(CUT.read_bytes())
    with Reader1(CUT) as r:
        pos = r.chunk_infos[1].pos
        counts = [sum(c.connection_counts.values()) for c in r.chunk_infos]
    (hlen,) = struct.unpack_from("<I", data, pos)
    inner = pos + 4 + hlen + 4
    data[inner : inner + 4] = struct.pack("<I", 10**8)  # the chunk's first record header
    p = tmp_path / "corrupt.bag"
    p.write_bytes(bytes(data))
    with pytest.warns(BagDamageWarning, match="corrupt chunk"):
        log = load_bag(p, UR3_MAP)
    (damage,) = log.damage
    assert damage.offset == pos and damage.resumed
    assert damage.messages_read == counts[0]
    q = log.streams["arm.q"].values
    assert len(q) == 700 - counts[1]
    keep = np.r_[0 : counts[0], counts[0] + counts[1] : 700]
    np.testing.assert_array_equal(q, ur3_plain["q"][keep])
    rec = log.to_recording()
    assert rec.metadata["gaps"]["arm.q"]  # the lost chunk is a gap


# ------------------------------------------------------------------------------ round trips
@pytest.mark.parametrize("name", STORAGES)
def test_round_trip(tmp_path, name):
    rec = _recording()
    path, storage = _target(tmp_path, name)
    out = write_recording_bag(path, rec, storage=storage, time_origin_ns=T0)
    assert out == path and path.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]  # no temporary left
    if name.startswith("folder"):
        suffix = ".mcap" if storage == "mcap" else ".db3"
        assert sorted(p.name for p in path.iterdir()) == ["bag" + suffix, "metadata.yaml"]
    back = read_bag(path, _mapping(), time_origin=T0)
    assert back.joint_names == rec.joint_names
    assert len(back) == len(rec)
    np.testing.assert_allclose(back.t, rec.t, rtol=0, atol=1e-12)
    for key in ("q", "dq", "tau", "wrench"):
        np.testing.assert_array_equal(getattr(back, key), getattr(rec, key), err_msg=key)
    assert back.ft_frame == "ft_sensor"
    formats = {"rec.mcap": "mcap", "rec.db3": "sqlite3", "rec.bag": "ros1"}
    assert back.metadata["bag"]["format"] == formats.get(name, storage)
    # stamps on the bag: t0 + t, header and receive times alike
    plain = _plain_read(path, "/joint_states")
    np.testing.assert_array_equal(plain["stamp"], T0 + np.round(rec.t * 1e9).astype(np.int64))
    np.testing.assert_array_equal(plain["recv"], plain["stamp"])
    # the default origin: the first stamp
    again = read_bag(path, _mapping())
    assert again.metadata["bag"]["t0_ns"] == plain["stamp"][0]
    np.testing.assert_allclose(again.t, rec.t - rec.t[0], atol=1e-12)


@pytest.mark.parametrize("name", ["cur.mcap", "cur.bag"])
def test_round_trip_currents_and_origin(tmp_path, name):
    rec = _recording(wrench=False)
    first = tmp_path / name
    write_recording_bag(first, rec, effort="current", time_origin_ns=T0)
    back = read_bag(first, _mapping(effort="current"))
    np.testing.assert_array_equal(back.current, rec.current)
    assert back.tau is None
    # a recording read from a bag goes back on the bag's clock by default
    assert time_origin_ns(back) == T0 + round(rec.t[0] * 1e9)
    second = tmp_path / ("again" + first.suffix)
    write_recording_bag(second, back, effort="current")
    np.testing.assert_array_equal(
        _plain_read(second, "/joint_states")["stamp"], _plain_read(first, "/joint_states")["stamp"]
    )


@pytest.mark.parametrize("storage", ["est.mcap", "est.db3", "est.bag"])
def test_estimates_read_back_with_rosbags(tmp_path, storage):
    n, names = 300, ("a", "b", "c", "d")
    rng = np.random.default_rng(3)
    t = 2.0 + np.arange(n) * 0.002
    tau = rng.normal(size=(n, 4))
    tau[:10] = np.nan  # not yet valid: NaN goes into the bag
    wrench = rng.normal(size=(n, 6))
    path = tmp_path / storage
    write_estimates(
        path, t, tau_ext=tau, joint_names=names, wrench=wrench, frame="tool0", time_origin_ns=T0
    )
    stamps = T0 + np.round(t * 1e9).astype(np.int64)
    with AnyReader([path]) as reader:
        topics = {c.topic: c.msgtype for c in reader.connections}
        assert topics == {
            "/forcesense/tau_ext": "sensor_msgs/msg/JointState",
            "/forcesense/wrench": "geometry_msgs/msg/WrenchStamped",
        }
        got = {"tau": [], "w": [], "ts": [], "tw": []}
        order = []
        for c, ts, raw in reader.messages():
            m = reader.deserialize(raw, c.msgtype)
            order.append(ts)
            stamp = m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
            assert stamp == ts
            if c.topic == "/forcesense/tau_ext":
                assert tuple(m.name) == names and len(m.position) == len(m.velocity) == 0
                got["tau"].append(m.effort)
                got["ts"].append(ts)
            else:
                assert m.header.frame_id == "tool0"
                f, tq = m.wrench.force, m.wrench.torque
                got["w"].append([f.x, f.y, f.z, tq.x, tq.y, tq.z])
                got["tw"].append(ts)
    assert np.all(np.diff(order) >= 0)  # written in time order
    np.testing.assert_array_equal(np.array(got["tau"]), tau)
    np.testing.assert_array_equal(np.array(got["w"]), wrench)
    np.testing.assert_array_equal(got["ts"], stamps)
    np.testing.assert_array_equal(got["tw"], stamps)
    # forcesense reads the estimate bag through fields (there is no position)
    m = BagMapping(
        (
            TopicSpec("est", "/forcesense/tau_ext", fields={"tau_ext": "effort"}),
            TopicSpec("ft", "/forcesense/wrench", kind="tcp_wrench"),
        )
    )
    log = load_bag(path, m)
    np.testing.assert_array_equal(log.streams["est.tau_ext"].values, tau[10:])
    np.testing.assert_array_equal(log.streams["ft.tcp_wrench"].values, wrench)
    assert log.streams["ft.tcp_wrench"].spec.frame == "tool0"
    assert log.streams["est.tau_ext"].report["rows_without_values"] == 10


# ------------------------------------------------------------------------------ decoders
def _random_joint_states(store, rng, n, ros):
    types = store.types
    msgs = []
    for k in range(n):
        nv = int(rng.integers(0, 5))
        names = ["j" * int(rng.integers(1, 6)) + str(i) for i in range(nv)]
        hdr = {
            "stamp": types["builtin_interfaces/msg/Time"](
                sec=int(rng.integers(0, 2**31)), nanosec=int(rng.integers(0, 10**9))
            ),
            "frame_id": "f" * int(rng.integers(0, 4)),
        }
        if ros == 1:
            hdr["seq"] = k
        msgs.append(
            types["sensor_msgs/msg/JointState"](
                header=types["std_msgs/msg/Header"](**hdr),
                name=names,
                position=rng.normal(size=nv),
                velocity=rng.normal(size=nv if rng.random() < 0.5 else 0),
                effort=rng.normal(size=nv if rng.random() < 0.5 else 0),
            )
        )
    return msgs


@pytest.mark.parametrize("ros", [1, 2])
def test_bulk_decoder_matches_rosbags(ros):
    store = typestore(ros)
    rng = np.random.default_rng(ros)
    msgs = _random_joint_states(store, rng, 300, ros)
    msgtype = "sensor_msgs/msg/JointState"
    ser = store.serialize_ros1 if ros == 1 else store.serialize_cdr
    des = store.deserialize_ros1 if ros == 1 else store.deserialize_cdr
    raws = [bytes(ser(m, msgtype)) for m in msgs]
    groups, bad = decode_block(raws, msgtype, "ros1" if ros == 1 else "cdr", store.fielddefs)
    assert not bad
    seen = np.zeros(len(raws), int)
    for g in groups:
        for j, row in enumerate(g.rows):
            seen[row] += 1
            m = des(raws[row], msgtype)
            assert g.layout.strings["name"] == tuple(m.name)
            assert g.layout.strings["header.frame_id"] == m.header.frame_id
            for f in ("position", "velocity", "effort"):
                np.testing.assert_array_equal(g.leaves[f][j], getattr(m, f))
            assert g.leaves["header.stamp.sec"][j, 0] == m.header.stamp.sec
            assert g.leaves["header.stamp.nanosec"][j, 0] == m.header.stamp.nanosec
    assert np.all(seen == 1)
    # a message that does not fit the definition is reported, not decoded
    groups, bad = decode_block(
        [raws[0][:-3]], msgtype, "ros1" if ros == 1 else "cdr", store.fielddefs
    )
    assert bad and not groups


@pytest.mark.parametrize("ros", [1, 2])
def test_bulk_encoder_matches_rosbags(ros):
    store = typestore(ros)
    rng = np.random.default_rng(7)
    n, names = 50, ("a", "bb", "ccc")
    t = np.sort(rng.uniform(0, 100, n))
    topic = JointStateTopic(
        "/x", t, names, position=rng.normal(size=(n, 3)), effort=rng.normal(size=(n, 3))
    )
    stamps = T0 + np.round(t * 1e9).astype(np.int64)
    msgtype, template = bag_write._template(store, topic, ros)
    rows = encode_messages(store, msgtype, template, bag_write._values(topic, stamps), ros)
    types = store.types
    for k in range(n):
        hdr = {
            "stamp": types["builtin_interfaces/msg/Time"](
                sec=int(stamps[k] // 10**9), nanosec=int(stamps[k] % 10**9)
            ),
            "frame_id": "",
        }
        if ros == 1:
            hdr["seq"] = k
        m = types[msgtype](
            header=types["std_msgs/msg/Header"](**hdr),
            name=list(names),
            position=topic.position[k],
            velocity=np.zeros(0),
            effort=topic.effort[k],
        )
        want = bytes(
            store.serialize_ros1(m, msgtype) if ros == 1 else store.serialize_cdr(m, msgtype)
        )
        assert rows[k].tobytes() == want


def test_franka_state_ros1(tmp_path):
    store = typestore(1)
    types = store.types
    st = "franka_msgs/msg/FrankaState"
    rng = np.random.default_rng(5)
    n = 200
    vals = {k: rng.normal(size=(n, 7)) for k in ("q", "dq", "tau_J", "tau_ext_hat_filtered")}
    ofk = rng.normal(size=(n, 6))
    errors = types["franka_msgs/msg/Errors"](*([False] * 36))
    consts = {name: val for name, val in vars(types[st]).items() if name.isupper()}
    assert not consts or all(isinstance(v, int) for v in consts.values())
    path = tmp_path / "panda.bag"
    with Writer1(path) as w:
        conn = w.add_connection("/franka_state_controller/franka_states", st, typestore=store)
        fields_ = dict(store.fielddefs[st][1])
        for k in range(n):
            kw = {}
            for name, desc in fields_.items():
                if name == "header":
                    stamp = types["builtin_interfaces/msg/Time"](
                        sec=1000 + k // 1000, nanosec=(k % 1000) * 10**6
                    )
                    kw[name] = types["std_msgs/msg/Header"](seq=k, stamp=stamp, frame_id="")
                elif name in ("current_errors", "last_motion_errors"):
                    kw[name] = errors
                elif name in vals:
                    kw[name] = vals[name][k]
                elif name == "O_F_ext_hat_K":
                    kw[name] = ofk[k]
                elif int(desc[0]) == 3:  # fixed arrays
                    kw[name] = np.zeros(desc[1][1])
                else:
                    kw[name] = 0.0
            w.write(conn, 10**12 + k, store.serialize_ros1(types[st](**kw), st))
    panda = tuple(f"panda_joint{k}" for k in range(1, 8))
    rec = read_bag(path)  # found without a mapping: the FrankaState topic, panda_joint1..7
    assert rec.joint_names == panda
    np.testing.assert_array_equal(rec.q, vals["q"])
    np.testing.assert_array_equal(rec.dq, vals["dq"])
    np.testing.assert_array_equal(rec.tau, vals["tau_J"])
    np.testing.assert_allclose(rec.t, np.arange(n) * 1e-3, atol=1e-12)
    m = BagMapping(
        (
            TopicSpec(
                "fr",
                "/franka_state_controller/franka_states",
                fields={
                    "q": "q",
                    "dq": "dq",
                    "tau": "tau_J",
                    "tcp_wrench": "-O_F_ext_hat_K",
                    "tau_ext_hat": "tau_ext_hat_filtered",
                },
            ),
        ),
        joint_names=panda,
    )
    log = load_bag(path, m)
    np.testing.assert_array_equal(log.streams["fr.tcp_wrench"].values, -ofk)
    np.testing.assert_array_equal(
        log.streams["fr.tau_ext_hat"].values, vals["tau_ext_hat_filtered"]
    )
    assert log.streams["fr.tau_ext_hat"].kind == "other"
    with pytest.raises(BagTypeError, match="no numeric field 'nope'"):
        topic = "/franka_state_controller/franka_states"
        load_bag(
            path, BagMapping((TopicSpec("fr", topic, fields={"q": "nope"}),), joint_names=panda)
        )
    with pytest.raises(BagError, match="6 values per message"):
        load_bag(
            path,
            BagMapping(
                (
                    TopicSpec(
                        "fr",
                        "/franka_state_controller/franka_states",
                        fields={"q": "O_F_ext_hat_K", "dq": "dq"},
                    ),
                ),
                joint_names=panda,
            ),
        )


# ------------------------------------------------------------------------------ several clocks
def _write_plain_ros2(path, topics, storage=StoragePlugin.MCAP):
    """Write {topic: (msgtype, [(recv_ns, msg), ...])} with plain rosbags."""
    store = typestore(2)
    with Writer2(path, version=8, storage_plugin=storage) as w:
        conns = {t: w.add_connection(t, mt, typestore=store) for t, (mt, _) in topics.items()}
        rows = sorted((recv, t, msg) for t, (mt, msgs) in topics.items() for recv, msg in msgs)
        for recv, t, msg in rows:
            w.write(conns[t], recv, store.serialize_cdr(msg, topics[t][0]))
    return store


def _js(store, stamp, names, q, dq=(), eff=()):
    types = store.types
    hdr = types["std_msgs/msg/Header"](
        stamp=types["builtin_interfaces/msg/Time"](sec=stamp // 10**9, nanosec=stamp % 10**9),
        frame_id="",
    )
    return types["sensor_msgs/msg/JointState"](
        header=hdr,
        name=list(names),
        position=np.array(q, float),
        velocity=np.array(dq, float),
        effort=np.array(eff, float),
    )


def _ws(store, stamp, w, frame="ft"):
    types = store.types
    vec = types["geometry_msgs/msg/Vector3"]
    hdr = types["std_msgs/msg/Header"](
        stamp=types["builtin_interfaces/msg/Time"](sec=stamp // 10**9, nanosec=stamp % 10**9),
        frame_id=frame,
    )
    return types["geometry_msgs/msg/WrenchStamped"](
        header=hdr, wrench=types["geometry_msgs/msg/Wrench"](force=vec(*w[:3]), torque=vec(*w[3:]))
    )


def test_several_clocks_aligned_with_gaps(tmp_path):
    store = typestore(2)
    base = 1_600_000_000 * 10**9
    names = ("j0", "j1")
    js_t = base + np.arange(2000) * 1_000_000  # 1 kHz, 2 s
    # the F/T driver stamps on its own clock, 0.2 s behind, at 400 Hz, with a 0.1 s gap
    ft_t = base - 200_000_000 + 150_000_000 + np.arange(800) * 2_500_000
    ft_t = ft_t[(ft_t < base + 500_000_000) | (ft_t > base + 600_000_000)]

    def wrench_at(rel_ns):  # linear in time on the robot's clock ([ns] after base)
        s = rel_ns * 1e-9
        return [s, 2 * s, -s, 0.1, 0.2, 0.3 * s]

    path = tmp_path / "clocks"
    _write_plain_ros2(
        path,
        {
            "/joint_states": (
                "sensor_msgs/msg/JointState",
                [
                    (int(t) + 300_000, _js(store, int(t), names, [t * 0, 1], [0, 0], [5, 6]))
                    for t in js_t
                ],
            ),
            "/ft": (
                "geometry_msgs/msg/WrenchStamped",
                [
                    (int(t) + 1_000_000, _ws(store, int(t), wrench_at(int(t) + 200_000_000 - base)))
                    for t in ft_t
                ],
            ),
        },
    )
    m = BagMapping(
        (TopicSpec("js", "/joint_states"), TopicSpec("ft", "/ft", clock_offset=0.2)),
    )
    rec = read_bag(path, m)
    # the wrench interpolated at the joint stamps; samples in the gap or outside dropped
    assert rec.ft_frame == "ft"
    offset = rec.metadata["bag"]["t0_ns"] - base  # [ns], exact in integers
    want = np.array([wrench_at(x) for x in rec.t * 1e9 + offset])
    np.testing.assert_allclose(rec.wrench, want, atol=1e-9)
    gaps = rec.metadata["gaps"]["ft.wrench"]
    # on the robot's clock: the F/T stream starts at 0.15 s, its gap is 0.6975-0.8025 s
    assert [0.0, pytest.approx(0.15)] in gaps
    assert [pytest.approx(0.6975), pytest.approx(0.8025)] in gaps
    assert not np.any((rec.t > 0.6975) & (rec.t < 0.8025))
    assert rec.t[0] == pytest.approx(0.15) and rec.t[-1] == pytest.approx(1.999)
    assert rec.metadata["samples_dropped"] > 100
    np.testing.assert_array_equal(rec.tau, np.tile([5.0, 6.0], (len(rec), 1)))
    # header stamps vs receive times: both on the record
    log = load_bag(path, m, time="receive")
    assert log.topics["ft"]["time_source"] == "receive"
    assert log.t0_ns == js_t[0] + 300_000
    hdr = load_bag(path, m).topics
    assert hdr["js"]["receive_minus_header_s"]["median"] == pytest.approx(0.0003)
    assert hdr["ft"]["receive_minus_header_s"]["median"] == pytest.approx(0.001)


def test_joint_topics_with_other_joints(tmp_path):
    store = typestore(2)
    arm, grip = ("a1", "a2", "a3"), ("finger1", "finger2")
    msgs = []
    for k in range(100):
        t = 10**15 + k * 10**6
        msgs.append((t, _js(store, t, arm[::-1], [k, 2 * k, 3 * k])))  # reversed order
        msgs.append((t + 1, _js(store, t + 1, grip, [0.01, 0.02])))
    path = tmp_path / "js.mcap"
    _write_plain_ros2(path, {"/joint_states": ("sensor_msgs/msg/JointState", msgs)})
    log = load_bag(path, joint_names=arm)
    assert log.topics["joint_states"]["skipped_other_joints"] == 100
    assert log.topics["joint_states"]["other_joint_names"] == list(grip)
    q = log.streams["joint_states.q"].values
    np.testing.assert_array_equal(q[:, 0], 3 * np.arange(100))  # a1 is the last in the bag
    assert "dq_source" in log.streams["joint_states.dq"].report  # no velocities: differentiated
    rec = log.to_recording()
    np.testing.assert_allclose(rec.dq[:, 0], 3000.0)
    with pytest.raises(JointNameError) as err:
        load_bag(path, joint_names=("a1", "a2", "elbow"))
    assert err.value.model_names == ("a1", "a2", "elbow")
    assert set(err.value.bag_names) == set(arm)


# ------------------------------------------------------------------------------ bad input
def test_missing_topic_lists_the_bag(tmp_path):
    with pytest.raises(BagTopicError) as err:
        read_bag(CUT, BagMapping((TopicSpec("js", "/joint_states"),)))
    assert err.value.available == {"/arm": "sensor_msgs/msg/JointState"}
    assert "/arm (sensor_msgs/msg/JointState, 700 messages)" in str(err.value)
    # an optional topic is skipped
    m = BagMapping((TopicSpec("arm", "/arm"), TopicSpec("ft", "/wrench", required=False)))
    rec = read_bag(CUT, m)
    assert rec.wrench is None and rec.metadata["bag"]["topics"]["ft"]["skipped"]


def test_message_types(tmp_path):
    store = typestore(2)
    s = store.types["std_msgs/msg/String"]
    path = tmp_path / "types.mcap"
    _write_plain_ros2(
        path,
        {
            "/joint_states": ("sensor_msgs/msg/JointState", [(10**9, _js(store, 10**9, "a", [1]))]),
            "/chatter": ("std_msgs/msg/String", [(10**9, s(data="hi"))]),
        },
    )
    with pytest.raises(BagTypeError) as err:
        load_bag(path, BagMapping((TopicSpec("c", "/chatter"),)))
    assert err.value.msgtype == "std_msgs/msg/String" and "fields" in str(err.value)
    with pytest.raises(BagTypeError, match="expects geometry_msgs/msg/WrenchStamped"):
        load_bag(
            path,
            BagMapping((TopicSpec("js", "/joint_states", type="geometry_msgs/WrenchStamped"),)),
        )


def test_unknown_definition_and_extra_types(tmp_path):
    text = "float64[3] force\nstring label\n"
    custom = "acme_msgs/msg/Push"
    store = typestore(2, {custom: text})
    path = tmp_path / "custom"
    with Writer2(path, version=8, storage_plugin=StoragePlugin.SQLITE3) as w:
        c = w.add_connection("/push", custom, typestore=store)
        for k in range(20):
            msg = store.types[custom](force=np.array([k, 2.0 * k, 0.5]), label="x")
            w.write(c, 10**9 + k * 10**7, store.serialize_cdr(msg, custom))
    con = sqlite3.connect(next(path.glob("*.db3")))
    con.execute("DELETE FROM message_definitions")  # as bags of older ROS 2 releases
    con.commit()
    con.close()
    m = BagMapping((TopicSpec("p", "/push", fields={"push": "force"}),))
    with pytest.raises(BagTypeError, match="extra_types") as err:
        load_bag(path, m)
    assert err.value.msgtype == custom
    log = load_bag(path, m, extra_types={custom: text})
    np.testing.assert_array_equal(log.streams["p.push"].values[:, 1], 2.0 * np.arange(20))
    assert log.topics["p"]["time_source"] == "receive"  # the type has no header


def test_empty_topic(tmp_path):
    store = typestore(2)
    path = tmp_path / "empty.mcap"
    with Writer2(path.with_suffix(""), version=8, storage_plugin=StoragePlugin.MCAP) as w:
        w.add_connection("/ft", "geometry_msgs/msg/WrenchStamped", typestore=store)
        c = w.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=store)
        w.write(c, 10**9, store.serialize_cdr(_js(store, 10**9, "a", [1]), c.msgtype))
    bag = path.with_suffix("")
    assert bag_topics(bag)["/ft"] == ("geometry_msgs/msg/WrenchStamped", 0)
    with pytest.raises(EmptyTopicError, match="holds no messages"):
        load_bag(bag, BagMapping((TopicSpec("js", "/joint_states"), TopicSpec("ft", "/ft"))))
    log = load_bag(
        bag, BagMapping((TopicSpec("js", "/joint_states"), TopicSpec("ft", "/ft", required=False)))
    )
    assert log.topics["ft"]["skipped"] == "no messages"


def test_not_bags(tmp_path):
    for name, content in (("x.bag", b"hello"), ("x.mcap", b"\x00" * 64), ("x.db3", b"nope" * 50)):
        p = tmp_path / name
        p.write_bytes(content)
        with pytest.raises(BagError):
            load_bag(p)
    with pytest.raises(BagError, match="no such file"):
        load_bag(tmp_path / "missing.bag")
    (tmp_path / "x.txt").write_text("x")
    with pytest.raises(BagError, match="not a bag"):
        load_bag(tmp_path / "x.txt")
    (tmp_path / "folder").mkdir()
    with pytest.raises(BagError, match=r"holds \.mcap or \.db3"):
        load_bag(tmp_path / "folder")


@pytest.mark.parametrize("name", ["big.mcap", "big.db3"])
def test_truncated_ros2(tmp_path, name):
    rec = _recording(n=20_000, nv=3, wrench=False)
    full = tmp_path / name
    write_recording_bag(full, rec)
    data = full.read_bytes()
    for frac in (0.4, 0.9):
        p = tmp_path / f"cut{frac}{full.suffix}"
        p.write_bytes(data[: int(len(data) * frac)])
        with pytest.warns(BagDamageWarning):
            log = load_bag(p, _mapping())
        q = log.streams["js.q"].values
        n = len(q)
        assert 0.3 * frac * 20_000 < n < 20_000
        t = log.streams["js.q"].t_file + log.t0_ns * 1e-9
        k = np.round((t - rec.t[0]) * 1000).astype(int)  # which samples survived
        np.testing.assert_array_equal(q, rec.q[k])
        (damage,) = log.damage
        assert damage.offset is not None and 0 < damage.offset <= p.stat().st_size
        assert not damage.resumed and damage.messages_read >= n
        with pytest.raises(BagCorruptError):
            load_bag(p, _mapping(), strict=True)


# ------------------------------------------------------------------------------ writing
def test_write_is_atomic(tmp_path, monkeypatch):
    rec = _recording(n=5000, wrench=False)
    target = tmp_path / "out"
    write_recording_bag(target, rec)
    with pytest.raises(InputError, match="overwrite=True"):
        write_recording_bag(target, rec)
    # a failure half way leaves the old bag as it was and nothing else
    before = sorted(p.name for p in target.iterdir()), (target / "out.mcap").read_bytes()
    calls = {"n": 0}
    real = bag_write._write_all

    def failing(writer, conns, encoded, stamps):
        orig = writer.write

        def write(*a):
            calls["n"] += 1
            if calls["n"] > 1000:
                raise RuntimeError("disk full")
            orig(*a)

        writer.write = write
        real(writer, conns, encoded, stamps)

    monkeypatch.setattr(bag_write, "_write_all", failing)
    for path in (target, tmp_path / "new.bag", tmp_path / "new.db3"):
        calls["n"] = 0
        with pytest.raises(RuntimeError, match="disk full"):
            write_recording_bag(path, rec, overwrite=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
    assert (sorted(p.name for p in target.iterdir()), (target / "out.mcap").read_bytes()) == before
    monkeypatch.setattr(bag_write, "_write_all", real)
    # overwrite replaces, whole
    small = _recording(n=10, wrench=False)
    write_recording_bag(target, small, overwrite=True)
    assert len(read_bag(target, _mapping())) == 10
    write_recording_bag(tmp_path / "one.bag", small)
    write_recording_bag(tmp_path / "one.bag", rec, overwrite=True)
    assert len(read_bag(tmp_path / "one.bag", _mapping())) == 5000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["one.bag", "out"]


def test_write_checks(tmp_path):
    t = np.arange(5) * 0.1
    with pytest.raises(RecordingError):
        WrenchTopic("/w", t[::-1], np.zeros((5, 6)))
    with pytest.raises(InputError, match="Inf"):
        WrenchTopic("/w", t, np.full((5, 6), np.inf))
    with pytest.raises(InputError, match="starts with '/'"):
        WrenchTopic("w", t, np.zeros((5, 6)))
    with pytest.raises(InputError, match="at least one of"):
        JointStateTopic("/j", t, ("a",))
    w = WrenchTopic("/w", t, np.zeros((5, 6)))
    with pytest.raises(InputError, match="repeated"):
        write_bag(tmp_path / "x.mcap", [w, w])
    with pytest.raises(InputError, match="means ros1"):
        write_bag(tmp_path / "x.bag", [w], storage="mcap")
    with pytest.raises(InputError, match="storage must be"):
        write_bag(tmp_path / "x", [w], storage="zip")
    with pytest.raises(InputError, match="1970"):
        write_bag(tmp_path / "x.mcap", [WrenchTopic("/w", t - 1, np.zeros((5, 6)))])
    with pytest.raises(InputError, match="give tau_ext"):
        write_estimates(tmp_path / "x.mcap", t)
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------------------ mappings
def test_mapping_toml_round_trip(tmp_path):
    m = read_bag_mapping_toml(UR3_MAP)
    assert m.joint_map["Wrist 1"] == "wrist_1_joint" and m.reference == "arm"
    p = tmp_path / "m.toml"
    full = BagMapping(
        (
            TopicSpec("arm", "/arm", effort="current", effort_unit="mA", position_unit="deg"),
            TopicSpec(
                "ft",
                "/ft",
                frame="s",
                scale=-1.0,
                force_unit="lbf",
                time="receive",
                clock_offset=0.5,
                required=False,
                interpolation="previous",
            ),
            TopicSpec("fr", "/fr", fields={"q": "q", "x": "-O_F_ext_hat_K"}),
        ),
        joint_names=UR_JOINTS,
        joint_map=dict(zip(BAG_NAMES, UR_JOINTS, strict=True)),
        reference="arm",
        robot="ur3",
        time="receive",
        name="n",
        metadata={"a": "b"},
    )
    for mapping in (m, full):
        p.write_text(mapping.to_toml())
        assert read_bag_mapping_toml(p) == mapping
    with pytest.raises(InputError, match="unknown keys"):
        bag_mapping_from_dict({"topics": {"a": {"topic": "/a", "efort": "torque"}}})
    with pytest.raises(InputError, match="time must be one of"):
        bag_mapping_from_dict({"topics": {"a": {"topic": "/a", "time": "now"}}})
    with pytest.raises(InputError, match="needs 'topic'"):
        bag_mapping_from_dict({"topics": {"a": {"effort": "torque"}}})
    with pytest.raises(InputError, match="format"):
        bag_mapping_from_dict({"format": "forcesense-log-mapping", "topics": {}})
    with pytest.raises(UnitError):
        TopicSpec("a", "/a", effort_unit="furlong")
    with pytest.raises(InputError, match="unique"):
        BagMapping((TopicSpec("a", "/a"), TopicSpec("b", "/a")))
    p.write_text("topics = [")
    with pytest.raises(InputError, match="not valid TOML"):
        read_bag_mapping_toml(p)


def test_units_in_mapping(tmp_path):
    rec = _recording(n=50, wrench=True)
    path = tmp_path / "u.mcap"
    write_recording_bag(path, rec, effort="current")
    m = BagMapping(
        (
            TopicSpec(
                "js", "/joint_states", position_unit="deg", effort="current", effort_unit="mA"
            ),
            TopicSpec("ft", "/ft_sensor/wrench", scale=-1.0, frame="other"),
        )
    )
    back = read_bag(path, m)
    np.testing.assert_allclose(back.q, np.deg2rad(rec.q))
    np.testing.assert_allclose(back.dq, np.deg2rad(rec.dq))
    np.testing.assert_allclose(back.current, rec.current * 1e-3)
    np.testing.assert_array_equal(back.wrench, -rec.wrench)
    assert back.ft_frame == "other"


def test_missing_rosbags(monkeypatch):
    monkeypatch.setitem(sys.modules, "rosbags.typesys", None)
    with pytest.raises(MissingDependencyError, match=r"forcesense\[ros\]"):
        typestore()
    with pytest.raises(MissingDependencyError):
        read_bag(CUT)


# ------------------------------------------------------------------------------ benchmark
def test_bench_bag_read_quick():
    out = run_quick("bench_bag_read.py")
    check_finite(out)
    assert out["benchmark"] == "bag_read" and out["quick"] is True
    assert out["messages"] == 20_000 and out["all_samples_read"] is True
    assert out["max_abs_difference"] == 0.0
    for run in ("forcesense", "baseline"):
        r = out["runs"][run]
        assert r["wall_s"] > 0 and r["messages_per_s"] > 0 and r["samples"] == 20_000
    assert isinstance(out["meets_target"], bool)
    # timing, loose (shared 2-core machines): 20,000 messages read in 0.045 s today (target
    # 0.2 s, i.e. 100× real time), 8.5-9.5× faster than rosbags' plain loop in the same run;
    # a per-message decode path instead of the bulk decoder is about as slow as the baseline.
    # Since the compiled observer (issue 21) the estimator replays them faster than the bag
    # reads them (650k against 430k samples/s), so which one limits is only reported.
    fs = out["runs"]["forcesense"]
    assert fs["wall_s"] < 1.0 and fs["real_time_factor"] > 20.0
    assert out["speedup_vs_baseline"] > 2.5
    assert isinstance(out["io_limited"], bool)


def test_damage_records_are_json(tmp_path):
    p = tmp_path / "c.bag"
    p.write_bytes(CUT.read_bytes()[:100_000])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BagDamageWarning)
        rec = read_bag(p, UR3_MAP)
    path = rec.save(tmp_path / "rec.npz")
    back = Recording.load(path)
    assert back.metadata["bag"]["damage"][0]["offset"] > 4096


def test_big_endian_cdr_matches_rosbags():
    store = typestore(2)
    mt = "geometry_msgs/msg/WrenchStamped"
    frame = b"ft\x00"
    body = struct.pack(">iI", 12, 345) + struct.pack(">I", len(frame)) + frame
    body += b"\x00" * ((-len(body)) % 8) + struct.pack(">6d", 1, 2, 3, 4, 5, 6)
    raw = b"\x00\x00\x00\x00" + body  # CDR_BE
    m = store.deserialize_cdr(raw, mt)
    (g,), bad = decode_block([raw], mt, "cdr", store.fielddefs)
    assert not bad and g.layout.strings["header.frame_id"] == m.header.frame_id == "ft"
    assert g.leaves["header.stamp.nanosec"][0, 0] == m.header.stamp.nanosec == 345
    got = [g.leaves[f"wrench.{a}.{c}"][0, 0] for a in ("force", "torque") for c in "xyz"]
    assert got == [m.wrench.force.x, m.wrench.force.y, m.wrench.force.z,
                   m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z]  # fmt: skip


@pytest.mark.parametrize("kind", ["mcap_chunks", "mcap_messages", "sqlite_messages", "bz2", "lz4"])
def test_compressed_bags(tmp_path, kind):
    from rosbags.rosbag2 import CompressionFormat, CompressionMode

    ros = 1 if kind in ("bz2", "lz4") else 2
    store = typestore(ros)
    n, names = 3000, ("a", "b")
    q = np.random.default_rng(4).normal(size=(n, 2))
    mt = "sensor_msgs/msg/JointState"
    types = store.types
    if ros == 1:
        path = tmp_path / f"{kind}.bag"
        w = Writer1(path)
        w.set_compression(Writer1.CompressionFormat[kind.upper()])
        w.chunk_threshold = 32 * 1024
    else:
        path = tmp_path / kind
        plugin = StoragePlugin.MCAP if kind.startswith("mcap") else StoragePlugin.SQLITE3
        w = Writer2(path, version=8, storage_plugin=plugin)
        mode = CompressionMode.STORAGE if kind == "mcap_chunks" else CompressionMode.MESSAGE
        w.set_compression(mode, CompressionFormat.ZSTD)
    ser = store.serialize_ros1 if ros == 1 else store.serialize_cdr
    with w:
        c = w.add_connection("/joint_states", mt, typestore=store)
        for k in range(n):
            ns = 10**15 + k * 10**6
            hdr = {"stamp": types["builtin_interfaces/msg/Time"](sec=ns // 10**9,
                                                                 nanosec=ns % 10**9),
                   "frame_id": ""}  # fmt: skip
            if ros == 1:
                hdr["seq"] = k
            msg = types[mt](header=types["std_msgs/msg/Header"](**hdr), name=list(names),
                            position=q[k], velocity=q[k], effort=np.zeros(0))  # fmt: skip
            w.write(c, ns, ser(msg, mt))
    rec = read_bag(path)
    np.testing.assert_array_equal(rec.q, q)
    if kind != "sqlite_messages":  # a cut file of a compressed bag still gives its prefix
        f = path if ros == 1 else next(path.glob("*.mcap"))
        cut = tmp_path / f"cut{f.suffix}"
        cut.write_bytes(f.read_bytes()[: int(f.stat().st_size * 0.7)])
        with pytest.warns(BagDamageWarning):
            log = load_bag(cut)
        got = log.streams["joint_states.q"].values
        assert 0 < len(got) <= n
        np.testing.assert_array_equal(got, q[: len(got)])


def test_mcap_runs_of_two_topics(tmp_path):
    store = typestore(2)
    n = 500
    msgs_a, msgs_b = [], []
    for k in range(n):
        t = 10**15 + k * 10**6
        msgs_a.append((t, _js(store, t, ("x", "y"), [k, -k])))
        msgs_b.append((t + 1, _js(store, t + 1, ("u", "v"), [2 * k, 3 * k])))  # same length
    path = tmp_path / "two.mcap"
    _write_plain_ros2(path, {"/a": ("sensor_msgs/msg/JointState", msgs_a),
                             "/b": ("sensor_msgs/msg/JointState", msgs_b)})  # fmt: skip
    m = BagMapping((TopicSpec("a", "/a"), TopicSpec("b", "/b", fields={"pos": "position"})))
    log = load_bag(path, m)
    assert log.reader == "rosbags"
    np.testing.assert_array_equal(log.streams["a.q"].values[:, 0], np.arange(n))
    np.testing.assert_array_equal(log.streams["b.pos"].values[:, 1], 3 * np.arange(n))
    np.testing.assert_allclose(np.diff(log.streams["b.pos"].t_file), 1e-3, atol=1e-12)


# ------------------------------------------------------------------------------ issue 19
def _ros1_record(header: dict[bytes, bytes], data: bytes) -> bytes:
    fields = b"".join(struct.pack("<I", len(k) + 1 + len(v)) + k + b"=" + v
                      for k, v in header.items())  # fmt: skip
    return struct.pack("<I", len(fields)) + fields + struct.pack("<I", len(data)) + data


def test_ros1_connection_header_that_overruns_is_damage_not_valueerror():
    from forcesense.io.bags.scan import scan_ros1

    conn = _ros1_record({b"op": b"\x07", b"conn": struct.pack("<I", 0)},
                        struct.pack("<I", 1000) + b"topic=/x")  # fmt: skip
    damage: list = []
    events = list(scan_ros1(b"#ROSBAG V2.0\n" + conn, "x.bag", damage))  # ValueError before
    assert events == [] and len(damage) == 1
    assert "overruns its header" in damage[0].error and damage[0].offset == 13


def test_undecodable_messages_are_in_the_damage_report(tmp_path, ur3_plain):
    data = bytearray(CUT.read_bytes())
    with Reader1(CUT) as r:
        conn = r.connections[0]
        raws = [raw for _, _, raw in r.messages([conn])]
    # the first JointState's name list: a string length made to overrun the message
    start = data.find(raws[0])
    assert start > 0
    data[start + 4 + 4 + 8 + 4 + 4 + 4 : start + 4 + 4 + 8 + 4 + 4 + 8] = struct.pack("<I", 2**30)
    p = tmp_path / "flipped.bag"
    p.write_bytes(bytes(data))
    with pytest.warns(BagDamageWarning, match="undecodable"):
        log = load_bag(p, UR3_MAP)
    assert len(log.streams["arm.q"].values) == 699  # one message skipped ...
    (damage,) = log.damage  # ... and said so (the row count changed silently before)
    assert "1 undecodable message(s) skipped" in damage.error and damage.resumed
    assert log.topics["arm"]["undecodable_messages"] == 1


def test_a_record_with_a_mangled_op_is_in_the_damage_report(tmp_path):
    data = bytearray(CUT.read_bytes())
    with Reader1(CUT) as r:
        raws = [raw for _, _, raw in r.messages(r.connections)]
    start = data.find(raws[5])
    op = data.rfind(b"op=\x02", 0, start)
    assert 0 < op < start
    data[op : op + 2] = b"oq"  # rosbags gives up; the scanner skipped the record silently
    p = tmp_path / "op.bag"
    p.write_bytes(bytes(data))
    with pytest.warns(BagDamageWarning, match="1 record"):
        log = load_bag(p, UR3_MAP)
    assert len(log.streams["arm.q"].values) == 699
    (damage,) = log.damage
    assert "unknown op" in damage.error and damage.resumed

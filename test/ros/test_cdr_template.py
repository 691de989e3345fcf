"""The serialised per-step messages are byte for byte what a typed publish of the builders'
messages puts on the wire (ductbot_control.ros.cdr_template; the StepMessages of
ductbot_sim.sim_messages, ductbot_control.control_messages and localizer_messages)."""

from __future__ import annotations

import array
import dataclasses
import math

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from tf2_msgs.msg import TFMessage

from ductbot_control import control_messages as cm
from ductbot_control import localizer_messages as lm
from ductbot_control.core.command_auth import (
    AUTHENTIC,
    KEY_BYTES,
    CommandKey,
    CommandSigner,
    CommandVerifier,
)
from ductbot_control.core.controller import ControllerDiagnostics
from ductbot_control.core.params import load_platform_params
from ductbot_control.ros.cdr_template import CdrTemplate, _offset, stamp_fields, wire_bytes
from ductbot_msgs.msg import WheelTorques
from ductbot_sim import sim_messages as sm
from ductbot_sim.core.brush import BrushLoads, BrushParams
from ductbot_sim.core.duct import default_sensors
from ductbot_sim.core.plant import PlantOutputs, PlantState
from ductbot_sim.core.sensors import EncoderParams, GyroParams, OdometryReading
from ductbot_sim.sim_messages import StepMessages

RNG = np.random.default_rng(11)


def _tree(msg: object) -> object:
    """A message's field values as nested lists and dicts (np.testing compares NaN as equal)."""
    if hasattr(msg, "get_fields_and_field_types"):
        return {name: _tree(getattr(msg, name)) for name in msg.get_fields_and_field_types()}
    if isinstance(msg, (list, tuple)) or (hasattr(msg, "__len__") and not isinstance(
            msg, (str, bytes))):
        return [_tree(v) for v in msg]
    return msg


def _same(data: bytes, msg: object) -> None:
    """``data`` is ``msg`` as a typed publish sends it: its length and every field a reader
    gets (the CDR padding is uninitialised memory in rclpy's serialisation: not compared)."""
    wire = wire_bytes(msg)
    assert len(data) == len(wire)
    np.testing.assert_equal(_tree(deserialize_message(data, type(msg))),
                            _tree(deserialize_message(wire, type(msg))))
STAMPS_NS = [0, 1, 10_000_000, 999_999_999, 1_000_000_000, 61_230_000_000, 2**31 * 10**9 - 1]


def _state() -> PlantState:
    return PlantState(**{f.name: float(RNG.normal(0.0, 3.0))
                         for f in dataclasses.fields(PlantState)})


def _messages() -> tuple[StepMessages, BrushParams, np.ndarray, GyroParams, tuple]:
    platform = load_platform_params()
    brush, gyro = BrushParams(), GyroParams(rate_variance=3e-6)
    sensors = tuple(default_sensors(platform))
    loads = np.asarray(platform.static_wheel_loads_n, float)
    return StepMessages(brush, loads, sensors, gyro), brush, loads, gyro, sensors


def _truth() -> PlantOutputs:
    brush = BrushLoads(**{f.name: (RNG.normal(size=4) if f.name in ("F_z_n", "F_y_n")
                                   else float(RNG.normal()))
                          for f in dataclasses.fields(BrushLoads)})
    return PlantOutputs(tau_applied_nm=RNG.normal(size=2), slip_ratio=RNG.normal(size=4),
                        icr_x_m=float(RNG.normal()), icr_y_m=math.nan, brush=brush)


@pytest.mark.parametrize("stamp_ns", STAMPS_NS)
def test_every_step_message_equals_its_builders_serialisation(stamp_ns: int) -> None:
    fast, brush, loads, gyro, sensors = _messages()
    for _ in range(5):
        state, truth = _state(), _truth()
        _same(fast.odometry(state, stamp_ns), sm.odometry(state, stamp_ns))
        _same(fast.odometry(state, stamp_ns, truth=True),
            sm.truth_odometry(state, stamp_ns))
        _same(fast.joint_states(state, stamp_ns),
            sm.joint_states(state, stamp_ns))
        _same(fast.clock(stamp_ns), sm.Clock(clock=sm.stamp(stamp_ns)))
        rate = float(RNG.normal())
        _same(fast.imu(rate, stamp_ns), sm.imu(rate, gyro, stamp_ns))
        _same(fast.brush_state(truth, stamp_ns),
            sm.brush_state(truth, brush, loads, stamp_ns))
        applied = tuple(RNG.normal(size=2).tolist())
        for contact in (False, True):
            _same(fast.plant_truth(state, truth, applied, contact, stamp_ns),
                  sm.plant_truth(state, truth, applied, contact, stamp_ns))
        for i, sensor in enumerate(sensors):
            for reading in (float(RNG.uniform(0.0, 2.0)), math.inf, -math.inf):
                _same(fast.range_message(i, reading, stamp_ns),
                    sm.range_message(sensor, reading, stamp_ns))
        for variances in ((1e-4, 1e-3), (2e-5, 5e-4)):
            odo = OdometryReading(*RNG.normal(size=5).tolist(), params=dataclasses.replace(
                EncoderParams(), pose_variance=variances[0], twist_variance=variances[1]))
            _same(fast.wheel_odometry(odo, stamp_ns),
                sm.wheel_odometry(odo, stamp_ns))


def test_a_field_that_is_not_of_the_named_kind_is_refused() -> None:
    sensor = default_sensors(load_platform_params())[0]
    with pytest.raises(ValueError, match="range: no d field"):  # a float32 is 4 bytes, not 8
        CdrTemplate(sm.range_message(sensor, 0.0, 0), [*stamp_fields(), ("range", "d")])


def _deserialises_to(data: bytes, msg: WheelTorques) -> bool:
    try:
        return bool(deserialize_message(data, WheelTorques) == msg)
    except Exception:  # noqa: BLE001 - a changed length field: not padding
        return False


def test_a_padding_byte_holding_a_byte_sentinel_by_chance_is_not_taken_for_the_field() -> None:
    # rclpy leaves CDR padding uninitialised: a padding byte that is zero in the template may
    # hold the uint8 sentinel (0x5A) in the marked serialisation (a controller once failed to
    # start on it)
    msg = cm.wheel_torques(0, None)
    msg.auth_tag = array.array("B", bytes(16))
    template = CdrTemplate(msg, [("auth_tag[0]", "B")])
    base, field = template.base, template._packs[0][0]
    padding = [i for i in range(4, len(base)) if base[i] == 0 and i != field
               and _deserialises_to(base[:i] + bytes([0x5A]) + base[i + 1:], msg)]
    assert padding  # the 6 bytes between the bools and the uint64 counter at least
    lucky = bytearray(base)
    lucky[field] = lucky[padding[0]] = 0x5A

    def reads_back(i: int) -> bool:
        return template._reads_back(i, "auth_tag[0]", "<B", WheelTorques)
    assert _offset(base, bytes(lucky), "<B", 0x5A, lambda i: True) is None  # ambiguous by bytes
    assert _offset(base, bytes(lucky), "<B", 0x5A, reads_back) == field


def _diag(name: str) -> ControllerDiagnostics:
    sat = RNG.uniform(size=2) > 0.5
    return ControllerDiagnostics(
        controller=name, e_x_m=RNG.normal(), e_y_m=RNG.normal(), e_yaw_rad=RNG.normal(),
        e_v_r_mps=RNG.normal(), v_c_error=RNG.normal(size=2), v_c=RNG.normal(size=2),
        u=RNG.normal(size=2), tau_requested_nm=RNG.normal(size=2),
        tau_nm=RNG.normal(size=2), saturated=sat, icr_x_m=RNG.normal())


@pytest.mark.parametrize("signed", [False, True])
def test_controller_messages_equal_the_signed_builders(signed: bool) -> None:
    key = CommandKey(bytes(range(KEY_BYTES)))
    fast = cm.StepMessages(CommandSigner(key) if signed else None)
    reference = CommandSigner(key) if signed else None  # numbers the same commands
    for stamp_ns in STAMPS_NS:
        for diag in (_diag("pd_backstepping"), _diag("backstepping"), None):
            _same(fast.wheel_torques(stamp_ns, diag),
                cm.sign(cm.wheel_torques(stamp_ns, diag), reference))
            if diag is not None:
                _same(fast.tracking_error(stamp_ns, diag),
                    cm.tracking_error(stamp_ns, diag))
    if signed:  # and the verifier accepts what the fast path signed
        verifier = CommandVerifier(key)
        msg = deserialize_message(fast.wheel_torques(5, _diag("backstepping")), WheelTorques)
        assert cm.verify(msg, verifier) == AUTHENTIC


class _Loc:
    """The four readings the estimate message takes from a DuctLocalizer."""

    def __init__(self) -> None:
        self.pose = tuple(RNG.normal(size=3).tolist())
        a = RNG.normal(size=(3, 3))
        self.cov = a @ a.T
        self.vel = tuple(RNG.normal(size=3).tolist())
        self.var = tuple(RNG.uniform(size=3).tolist())

    def map_pose(self) -> tuple[float, ...]:
        return self.pose

    def pose_covariance(self) -> np.ndarray:
        return self.cov

    def twist(self) -> tuple[float, ...]:
        return self.vel

    def twist_variances(self) -> tuple[float, ...]:
        return self.var


@pytest.mark.parametrize("stamp_ns", STAMPS_NS)
def test_localizer_messages_equal_their_builders_serialisation(stamp_ns: int) -> None:
    fast = lm.StepMessages()
    for _ in range(5):
        loc = _Loc()
        _same(fast.estimate(loc, stamp_ns),  # type: ignore[arg-type]
              lm.estimate_odometry(loc.pose, loc.cov, loc.vel, loc.var, stamp_ns))
        odom = tuple(RNG.normal(size=3).tolist())
        _same(fast.map_to_odom(loc.pose, odom, stamp_ns),
            TFMessage(transforms=[lm.map_to_odom(loc.pose, odom, stamp_ns)]))


def test_template_bytes_are_the_wire_bytes_of_a_typed_publish(ros_domain: int) -> None:
    """Over DDS on loopback, a reader receives the same message of the same length from the
    template as from the builder's message (JointState: serialize_message is 4 bytes longer
    than the wire, and rosbags refuses those bytes)."""
    import time

    import rclpy
    from sensor_msgs.msg import JointState

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=ros_domain)
    try:
        node = rclpy.create_node("cdr_template_wire", context=context)
        pub = node.create_publisher(JointState, "/cdr_template/joints", 10)
        sub = node.create_subscription(JointState, "/cdr_template/joints", lambda _: None, 10,
                                       raw=True)
        deadline = time.monotonic() + 10.0
        while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
            time.sleep(0.01)  # discovery of the node's own reader (no message timing)
        state = _state()
        fast, *_ = _messages()
        received = []
        for data in (sm.joint_states(state, 10), fast.joint_states(state, 10)):
            pub.publish(data)
            taken = None
            while taken is None and time.monotonic() < deadline:
                with sub.handle:
                    taken = sub.handle.take_message(JointState, True)
            assert taken is not None, "nothing received on loopback within 10 s"
            received.append(taken[0])
        assert len(received[0]) == len(received[1])  # and the fields (padding: garbage)
        np.testing.assert_equal(*(_tree(deserialize_message(r, JointState)) for r in received))
        assert len(serialize_message(sm.joint_states(state, 10))) == len(received[0]) + 4
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)

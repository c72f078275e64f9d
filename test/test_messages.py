# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""Every custom message, published by one node and received by another in one executor."""

from clutch_actuator_interfaces import msg as ca_msg
from message_helpers import MESSAGE_TYPES, round_trip, sample_message
import pytest

pytestmark = pytest.mark.ros


def test_sample_messages_set_every_field():
    for msg_type in MESSAGE_TYPES:
        sample, default = sample_message(msg_type), msg_type()
        for name in msg_type.get_fields_and_field_types():
            if name == 'header':
                assert sample.header.stamp.sec != 0 and sample.header.frame_id
                continue
            assert getattr(sample, name) != getattr(default, name), (msg_type.__name__, name)


def test_every_message_round_trips_field_by_field(ros_context):
    results = round_trip(context=ros_context, timeout=20.0, seed=3)
    assert set(results) == {t.__name__ for t in MESSAGE_TYPES}
    for name, (sent, received) in results.items():
        assert received is not None, f'{name} was not received'
        for field in type(sent).get_fields_and_field_types():
            assert getattr(received, field) == getattr(sent, field), (name, field)


def test_message_constants_match_the_specification():
    c, s, a = ca_msg.EngagementCommand, ca_msg.EngagementStatus, ca_msg.ActuatorState
    assert (c.DISENGAGE, c.LAUNCH, c.HOLD, c.RESET, c.PREFILL, c.FORGET) == tuple(range(6))
    assert (s.DISENGAGED, s.APPROACH, s.SLIPPING, s.ENGAGED, s.RELEASING, s.HOLDING,
            s.FAULT, s.FILLED) == tuple(range(8))
    assert (a.OPEN, a.SLIPPING, a.LOCKED) == (0, 1, 2)


@pytest.mark.parametrize('msg_type,fields', [
    (ca_msg.EngagementCommand, {'header': 'std_msgs/Header', 'command': 'uint8',
                                'target_torque': 'double', 'engage_time': 'double'}),
    (ca_msg.PositionTarget, {'header': 'std_msgs/Header', 'position': 'double',
                             'velocity': 'double', 'acceleration': 'double',
                             'sequence': 'uint64', 'motor_off': 'boolean'}),
    (ca_msg.ControllerState, {'header': 'std_msgs/Header', 'reference': 'double',
                              'position': 'double', 'error': 'double',
                              'sliding_surface': 'double', 'voltage': 'double',
                              'saturated': 'boolean', 'period': 'double',
                              'sequence': 'uint64'}),
])
def test_message_fields(msg_type, fields):
    assert msg_type.get_fields_and_field_types() == fields


def test_status_and_ground_truth_fields():
    status = ca_msg.EngagementStatus.get_fields_and_field_types()
    assert status == {
        'header': 'std_msgs/Header', 'state': 'uint8', 'state_name': 'string',
        'slip_speed': 'double', 'clutch_torque_estimate': 'double',
        'target_position': 'double', 'position_error': 'double',
        'kiss_point_detected': 'boolean', 'kiss_point_position': 'double',
        'fault_code': 'uint32', 'detail': 'string',
        # added later (fields may be added, never renamed or removed)
        'command_count': 'uint64', 'command_accepted': 'boolean',
        'clutch_torque_target': 'double', 'learnt_kiss_position': 'double',
        'learnt_friction_coefficient': 'double', 'learnt_engagements': 'uint32',
        'engagement_mode': 'string'}
    assert list(status)[-5:] == ['clutch_torque_target', 'learnt_kiss_position',
                                 'learnt_friction_coefficient', 'learnt_engagements',
                                 'engagement_mode']
    truth = ca_msg.ActuatorState.get_fields_and_field_types()
    assert list(truth) == [
        'header', 'motor_current', 'motor_position', 'motor_velocity', 'plate_angle',
        'plate_velocity', 'stroke', 'normal_force', 'link_torque', 'clutch_torque',
        'slip_speed', 'phase', 'self_energizing', 'slip_power', 'dissipated_energy',
        'sequence',
        # added later (fields may be added, never renamed or removed)
        'clutch_temperature', 'friction_coefficient', 'kiss_point_shift']
    assert truth['phase'] == 'uint8' and truth['self_energizing'] == 'boolean'

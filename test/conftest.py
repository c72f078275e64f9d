# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""Shared fixtures: DDS kept on this machine, a ROS domain per test run, rclpy contexts."""

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

# Fast DDS's transport as scripts/env.sh chooses it (README "Middleware transport"): user
# data over UDPv4, through config/fastdds_udp.xml, unless the caller chose a transport or
# a profile; the node processes the tests start inherit it.
if not os.environ.get('FASTDDS_BUILTIN_TRANSPORTS'):
    os.environ['FASTDDS_BUILTIN_TRANSPORTS'] = 'UDPv4'
if os.environ['FASTDDS_BUILTIN_TRANSPORTS'] == 'UDPv4' and not any(
        key in os.environ for key in ('FASTRTPS_DEFAULT_PROFILES_FILE',
                                      'FASTDDS_DEFAULT_PROFILES_FILE')):
    os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(ROOT / 'config' / 'fastdds_udp.xml')

# Discovery stays on localhost; this test run gets a domain of its own so that
# parallel runs on the same machine never see each other's topics.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ['ROS_DOMAIN_ID'] = str(os.getpid() % 100 + 1)


@pytest.fixture
def ros_context():
    """Provide an initialised rclpy Context of the test's own; shut it down afterwards."""
    import rclpy
    from rclpy.context import Context
    context = Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)


@pytest.fixture
def repo_root():
    """Return the repository root."""
    return ROOT

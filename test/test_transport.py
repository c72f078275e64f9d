# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The Fast DDS transport the workspace chooses: user data over UDPv4, the user's choice kept.

``scripts/env.sh`` sets ``FASTDDS_BUILTIN_TRANSPORTS=UDPv4`` and, for UDPv4,
``FASTRTPS_DEFAULT_PROFILES_FILE=config/fastdds_udp.xml`` unless the user set
either; a node process started as ``ros2 run`` does then maps no Fast DDS
shared-memory port (``/dev/shm/fastrtps_port*``) and still talks to this
process. The same node with ``FASTDDS_BUILTIN_TRANSPORTS=DEFAULT`` maps some,
which shows that the check can see them.
"""

import os
from pathlib import Path
import subprocess
import time

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState

ROOT = Path(__file__).resolve().parent.parent
PROFILE = ROOT / 'config' / 'fastdds_udp.xml'
VARS = ('FASTDDS_BUILTIN_TRANSPORTS', 'FASTRTPS_DEFAULT_PROFILES_FILE',
        'FASTDDS_DEFAULT_PROFILES_FILE')


def sourced(**env):
    """Return the three variables after ``source scripts/env.sh`` with ``env`` set before."""
    base = {k: v for k, v in os.environ.items() if k not in VARS}
    script = 'source scripts/env.sh >/dev/null && ' + ' && '.join(
        f'echo "${{{k}-<unset>}}"' for k in VARS)
    out = subprocess.run(['bash', '-c', script], cwd=ROOT, env={**base, **env},
                         capture_output=True, text=True, timeout=60, check=True)
    return dict(zip(VARS, out.stdout.splitlines()))


def test_env_sh_defaults_to_udpv4_with_the_profile():
    assert sourced() == {'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4',
                         'FASTRTPS_DEFAULT_PROFILES_FILE': str(PROFILE),
                         'FASTDDS_DEFAULT_PROFILES_FILE': '<unset>'}
    assert sourced(FASTDDS_BUILTIN_TRANSPORTS='UDPv4')['FASTRTPS_DEFAULT_PROFILES_FILE'] == \
        str(PROFILE)


@pytest.mark.parametrize('choice', ['DEFAULT', 'SHM', 'LARGE_DATA'])
def test_env_sh_keeps_another_transport_without_the_profile(choice):
    assert sourced(FASTDDS_BUILTIN_TRANSPORTS=choice) == {
        'FASTDDS_BUILTIN_TRANSPORTS': choice, 'FASTRTPS_DEFAULT_PROFILES_FILE': '<unset>',
        'FASTDDS_DEFAULT_PROFILES_FILE': '<unset>'}


@pytest.mark.parametrize('var', ['FASTRTPS_DEFAULT_PROFILES_FILE',
                                 'FASTDDS_DEFAULT_PROFILES_FILE'])
def test_env_sh_keeps_the_users_profile(var):
    got = sourced(**{var: '/somewhere/my_profile.xml'})
    assert got[var] == '/somewhere/my_profile.xml'
    assert got['FASTDDS_BUILTIN_TRANSPORTS'] == 'UDPv4'
    other = ({'FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE'} - {var}).pop()
    assert got[other] == '<unset>'


def test_conftest_applied_the_same_default():
    # This process runs under conftest.py; a caller's own choice would be kept.
    if os.environ['FASTDDS_BUILTIN_TRANSPORTS'] == 'UDPv4' and \
            'FASTDDS_DEFAULT_PROFILES_FILE' not in os.environ:
        assert Path(os.environ['FASTRTPS_DEFAULT_PROFILES_FILE']).is_file()
    else:
        pytest.skip('the caller chose the transport: '
                    f'{os.environ["FASTDDS_BUILTIN_TRANSPORTS"]}')


def shm_ports(pid):
    with open(f'/proc/{pid}/maps') as f:
        return {line.split()[-1] for line in f if '/dev/shm/fastrtps_port' in line}


def run_plant(context, env):
    """Start plant_sim as ``ros2 run`` does; return the SHM ports it maps once it publishes."""
    node = rclpy.create_node('transport_probe', namespace='/transport_test', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    got = []
    node.create_subscription(JointState, 'joint_states', got.append, qos_profile_sensor_data)
    proc = subprocess.Popen(
        [str(ROOT / 'scripts' / 'ros2'), 'run', 'clutch_actuator', 'plant_sim', '--ros-args',
         '-r', '__ns:=/transport_test'], cwd=ROOT, env=env, stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60.0
        while not got and time.monotonic() < deadline and proc.poll() is None:
            executor.spin_once(timeout_sec=0.05)
        assert got, f'no joint_states from plant_sim (exit {proc.poll()})'
        return shm_ports(proc.pid)
    finally:
        if proc.poll() is None:
            proc.terminate()
        _, err = proc.communicate(timeout=30)
        assert proc.returncode in (0, -15), err
        executor.shutdown()
        node.destroy_node()


@pytest.mark.ros
@pytest.mark.timeout(120)
def test_a_node_maps_no_shared_memory_port_and_still_talks(ros_context):
    env = {k: v for k, v in os.environ.items() if k not in VARS}
    assert run_plant(ros_context, env) == set()


@pytest.mark.ros
@pytest.mark.timeout(120)
def test_with_default_transports_the_same_node_maps_shared_memory_ports(ros_context):
    env = {k: v for k, v in os.environ.items() if k not in VARS}
    env['FASTDDS_BUILTIN_TRANSPORTS'] = 'DEFAULT'
    assert run_plant(ros_context, env) != set()


def test_the_profile_drops_a_killed_participant_within_3_s():
    # Fast DDS's default lease is 20 s: a plant_sim restarted after SIGKILL counted as a
    # second writer on joint_states that long, and the controller refused to drive.
    import xml.etree.ElementTree as ET
    ns = {'d': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}
    config = ET.parse(PROFILE).getroot().find(
        './/d:participant/d:rtps/d:builtin/d:discovery_config', ns)
    lease = float(config.find('d:leaseDuration/d:sec', ns).text)
    announce = float(config.find('d:leaseAnnouncement/d:sec', ns).text)
    assert lease == 3.0 and announce <= lease / 3.0


def start_plant(env):
    return subprocess.Popen(
        [str(ROOT / 'scripts' / 'ros2'), 'run', 'clutch_actuator', 'plant_sim', '--ros-args',
         '-r', '__ns:=/transport_test'], cwd=ROOT, env=env, stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE, text=True, start_new_session=True)


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.timeout(120)
def test_a_plant_killed_and_restarted_is_one_writer_again_within_the_lease(ros_context):
    # What a user does: kill -9 plant_sim, start it again. The dead participant must leave
    # the graph (3 s lease), or the single-writer check refuses the motor meanwhile.
    node = rclpy.create_node('transport_probe', namespace='/transport_test',
                             context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    got = []
    node.create_subscription(JointState, 'joint_states', got.append, qos_profile_sensor_data)
    env = dict(os.environ)      # the transport and profile conftest.py chose, as env.sh does

    def spin_until(condition, timeout):
        deadline = time.monotonic() + timeout
        while not condition() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        return condition()

    procs = [start_plant(env)]
    try:
        assert spin_until(lambda: got, 60.0), 'no joint_states from the first plant_sim'
        procs[0].kill()
        procs[0].wait(timeout=10)
        procs.append(start_plant(env))
        del got[:]
        assert spin_until(lambda: got, 60.0), 'no joint_states from the restarted plant_sim'
        # Default Fast DDS (20 s lease) keeps the killed writer listed about 17 s more.
        assert spin_until(lambda: node.count_publishers('joint_states') == 1, 12.0), \
            f'{node.count_publishers("joint_states")} writers listed 12 s after the restart'
    finally:
        for p in procs:
            if p.poll() is None:
                p.terminate()
            p.communicate(timeout=30)
        executor.shutdown()
        node.destroy_node()

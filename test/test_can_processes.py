# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""can_hub, amplifier_emulator and bringup --backend can as three processes, as on a HIL rig."""

from pathlib import Path
import re
import time

from clutch_actuator.core.supervisor import State
from clutch_actuator.nodes.common import COMMAND_QOS, STATUS_QOS
from clutch_actuator_interfaces.msg import EngagementCommand, EngagementStatus
from process_helpers import output_tails, start_executable, start_node, stop_nodes
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor

ROOT = Path(__file__).resolve().parent.parent
pytestmark = pytest.mark.ros


def start_hub():
    """Start ``ros2 run clutch_actuator can_hub --port 0``; return (Popen, port)."""
    proc = start_executable('can_hub', ['--port', '0'])
    line = proc.stdout.readline().decode()
    match = re.match(r'can_hub: listening on 127\.0\.0\.1:(\d+), channels can0', line)
    if not match:
        stop_nodes([proc])
        raise AssertionError(f'can_hub did not start: {line!r}')
    return proc, int(match.group(1))


def overlay(path, port):
    """Write the shipped socketcand overlay with the hub's port; return its path."""
    text = (ROOT / 'config' / 'socketcand.yaml').read_text()
    path.write_text(text.replace('port: 29536', f'port: {port}'))
    return path


def launch_to_engaged(context, procs):
    """
    Send LAUNCH to the graph in ``procs``; return (kiss, engaged) in simulated s after APPROACH.

    Fails if a process exits or the supervisor does not reach ENGAGED.
    """
    node = rclpy.create_node('process_test', namespace='/clutch', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    statuses = []
    node.create_subscription(EngagementStatus, 'engagement_status', statuses.append,
                             STATUS_QOS)
    pub = node.create_publisher(EngagementCommand, 'engagement_command', COMMAND_QOS)
    try:
        deadline = time.monotonic() + 90.0
        while time.monotonic() < deadline and not (statuses and
                                                   pub.get_subscription_count() > 0):
            executor.spin_once(timeout_sec=0.05)
            assert all(p.poll() is None for p in procs), 'a process exited early'
        assert statuses, 'no engagement_status from the supervisor process'
        msg = EngagementCommand()
        msg.command = EngagementCommand.LAUNCH
        pub.publish(msg)
        # 6.5 s of simulated time; over CAN each sample crosses four processes' wakeups,
        # which a machine busy with SCHED_FIFO work delays most
        deadline = time.monotonic() + 240.0
        while time.monotonic() < deadline and not (statuses and
                                                   statuses[-1].state == State.ENGAGED):
            executor.spin_once(timeout_sec=0.05)
            assert all(p.poll() is None for p in procs), 'a process exited early'
    finally:
        executor.shutdown()
        node.destroy_node()
    states = [s.state for s in statuses]
    assert State.APPROACH in states and State.SLIPPING in states
    assert statuses[-1].state == State.ENGAGED, statuses[-1].detail
    assert statuses[-1].kiss_point_detected

    def stamp(status):
        return status.header.stamp.sec + 1e-9 * status.header.stamp.nanosec
    approach = stamp(next(s for s in statuses if s.state == State.APPROACH))
    kiss = stamp(next(s for s in statuses if s.kiss_point_detected))
    return kiss - approach, stamp(statuses[-1]) - approach


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_hub_emulator_and_bridge_as_processes_engage_as_plant_sim_does(ros_context, tmp_path):
    sim = [start_node(exe) for exe in ('plant_sim', 'controller', 'supervisor')]
    try:
        sim_times = launch_to_engaged(ros_context, sim)
    finally:
        codes = stop_nodes(sim)
    assert codes == [0, 0, 0], output_tails(sim)

    hub, port = start_hub()
    params = overlay(tmp_path / 'socketcand.yaml', port)
    procs = [hub]
    try:
        procs.append(start_node('amplifier_emulator', overlays=[params]))
        procs.append(start_node('bringup', args=['--backend', 'can', '--can-transport',
                                                 'socketcand'], overlays=[params]))
        can_times = launch_to_engaged(ros_context, procs)
    finally:
        # the graph first, the hub last: the nodes leave 0 V on the bus
        codes = stop_nodes(procs[:0:-1]) + stop_nodes(procs[:1])
    tails = output_tails(procs[:0:-1]) + output_tails(procs[:1])
    assert codes == [0] * len(procs), tails
    hub_log = tails[-1]
    assert hub_log.count('opened can0') >= 2 and 'stopped (' in hub_log, hub_log
    # kiss point and ENGAGED after APPROACH, within 5 % of plant_sim's (simulated time)
    print(f'after APPROACH [s]: kiss, ENGAGED: plant_sim {sim_times}, over can_hub {can_times}')
    for name, on_sim, on_can in zip(('kiss', 'engaged'), sim_times, can_times):
        assert abs(on_can - on_sim) <= 0.05 * on_sim, (name, on_sim, on_can)

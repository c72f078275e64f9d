# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The CAN fault cases across processes, observed from outside (real time).

``can_hub``, ``amplifier_emulator`` and the graph (``bringup --backend can
--can-transport socketcand``) run as processes, as on a HIL bench; a third
client on the hub sees the bridge's command frames, an rclpy node the
supervisor's status and the bridge's lifecycle services
(``bench/can_fault_rig.py``). Each case kills a process mid-engagement and
asserts what the user must get: 0 V with the amplifier disabled on the bus,
FAULT latched with a reason naming the bridge, and the recovery to ENGAGED
with the documented commands (``ros2 lifecycle set /clutch/can_bridge
deactivate`` / ``activate``, here through ``lifecycle_msgs/srv/ChangeState``,
then ``engage --reset`` and ``engage --launch``). Outcomes only: how fast the
reactions come is ``bench/bench_can_faults.py``'s. The watchdogs run with 30
to 50 times their shipped timeouts (:data:`LOADED_MACHINE`), in the same order,
so that a loaded machine (a process descheduled for 200 ms was seen here) does
not fault before the kill or after the recovery.
"""

from pathlib import Path
import socket
import sys
import time

from clutch_actuator.can.bus import load_protocol
from clutch_actuator.core.supervisor import Fault, State
import pytest
import yaml

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / 'bench'))
try:
    from can_fault_rig import GraphWatch, HubWatch, Rig, ROS2, wait_for  # noqa: E402
finally:
    sys.path.remove(str(ROOT / 'bench'))

pytestmark = [pytest.mark.ros, pytest.mark.slow]

LAUNCH, RESET = 1, 3
LOADED_MACHINE = {
    # the shipped 20 ms / 20 ms / 10 ms / 100 ms, the bridge's still before the supervisor's
    '/**/can_bridge': {'receive_timeout': 1.0},
    '/**/amplifier_emulator': {'command_timeout': 1.0},
    '/**/controller': {'controller': {'stale_timeout': 0.5}},
    '/**/supervisor': {'supervisor': {'sensor_timeout': 3.0}},
}
DRIVEN_FOR = 1.0        # kill this long into the approach (the motor is driven) [s]


class Bench:
    """The rig and its two observers, for one test."""

    def __init__(self, context, workdir, start=True):
        """Start hub, emulator (its frames on the hub first, as a device), then the graph."""
        self.rig = Rig(workdir, extra_params=LOADED_MACHINE)
        self.hub = self.watch = None
        self.context = context
        if start:
            self.rig.start_hub()
            self.hub = HubWatch(load_protocol(''), self.rig.port)
            self.rig.start_emulator()
            assert wait_for(lambda: self.hub.encoders_after(0.0), 90, fail_if=self.problem), \
                'no encoder frame from the emulator on the hub'
            self.rig.start_graph()
            self.observe()

    def observe(self):
        """Create the graph observer; wait for the supervisor and the bridge's enabled frames."""
        if self.hub is None:
            self.hub = HubWatch(load_protocol(''), self.rig.port)
        self.watch = GraphWatch(self.context)
        assert wait_for(self.watch.ready, 90, fail_if=self.problem), 'no supervisor'
        assert wait_for(lambda: any(c.enable for c in self.hub.commands_after(0.0)), 60,
                        fail_if=self.problem), 'the bridge sends no enabled command frame'

    def problem(self):
        """Return a failure text if a process of the rig exited."""
        exited = self.rig.exited()
        return f'exited: {exited}\n{self.rig.logs()}' if exited else ''

    def drive(self):
        """LAUNCH and wait until the motor is driven in APPROACH; return the LAUNCH time."""
        t = self.watch.send(LAUNCH)
        approach = wait_for(lambda: self.watch.first_after(t, lambda s: s.state == State.APPROACH),
                            30, fail_if=self.problem)
        assert approach, f'no APPROACH: {self.watch.latest()}'
        assert wait_for(lambda: any(c.enable and abs(c.voltage) > 0.0 for c in
                                    self.hub.commands_after(approach.t + DRIVEN_FOR)),
                        30, fail_if=self.problem), 'the motor is not driven'
        latest = self.watch.latest()
        assert latest.state in (State.APPROACH, State.SLIPPING), latest
        return t

    def fault_after(self, t, timeout=30.0):
        """Return the first FAULT status after ``t`` (fail if none)."""
        fault = wait_for(lambda: self.watch.first_after(t, lambda s: s.state == State.FAULT),
                         timeout)
        assert fault, f'no FAULT after the kill: {self.watch.latest()}\n{self.rig.logs()}'
        return fault

    def assert_latched_off(self, t, hold=0.5):
        """
        Assert the bridge switched the amplifier off after ``t`` and keeps it off.

        The first disabled command frame after ``t`` carries 0 V, and so does every
        frame for ``hold`` s after it (the faulted bridge's keep-alive).
        """
        off = wait_for(lambda: next((c for c in self.hub.commands_after(t) if not c.enable),
                                    None), 30)
        assert off is not None, 'no disabled command frame after the kill'
        assert off.voltage == 0.0
        time.sleep(hold)
        after = self.hub.commands_after(off.t)
        assert after, 'the faulted bridge sends no keep-alive'
        assert all(not c.enable and c.voltage == 0.0 for c in after), after[:5]
        return off

    def recover(self):
        """Deactivate / activate the bridge, engage --reset, engage --launch: ENGAGED."""
        assert self.watch.lifecycle('deactivate')
        assert self.watch.bridge_state() == 'inactive'
        t = time.monotonic()
        assert self.watch.lifecycle('activate'), self.rig.logs()
        assert self.watch.bridge_state() == 'active'
        assert wait_for(lambda: any(c.enable for c in self.hub.commands_after(t)), 30), \
            'no enabled frame after activate'
        code, out = self.rig.run_tool(['engage', '--reset'])
        assert code == 0, out
        code, out = self.rig.run_tool(['engage', '--launch', '--timeout', '90'], timeout=150)
        assert code == 0 and 'ENGAGED' in out, f'{out}\n{self.rig.logs()}'
        # engage saw ENGAGED; this process's own subscription may get it a little later
        assert wait_for(lambda: self.watch.latest().state == State.ENGAGED, 30), \
            self.watch.latest()

    def close(self):
        """End the observers and every process; print the logs (shown for a failure)."""
        if self.watch is not None:
            self.watch.close()
            self.watch = None
        if self.hub is not None:
            self.hub.close()
            self.hub = None
        codes = self.rig.stop()
        if codes:
            print(codes)
            print(self.rig.logs())
        return codes

    def assert_clean_exit(self):
        """Stop what still runs: every process that was not killed exits with 0."""
        codes = self.close()
        assert codes and all(code == 0 for code in codes.values()), (codes, self.rig.logs())


@pytest.fixture
def bench(ros_context, tmp_path):
    """Provide a started :class:`Bench`; end it afterwards."""
    made = Bench(ros_context, tmp_path)
    try:
        yield made
    finally:
        made.close()


@pytest.mark.timeout(400)
def test_killing_the_emulator_mid_engagement_gives_0_v_disabled_and_a_fault_naming_the_bridge(
        bench):
    t_launch = bench.drive()
    t_kill = bench.rig.kill('amplifier_emulator')
    fault = bench.fault_after(t_kill)
    assert not any(s.state == State.FAULT for s in bench.watch.statuses_after(t_launch)
                   if s.t < t_kill)
    assert fault.fault_code == int(Fault.EXTERNAL), fault
    assert fault.detail.startswith(
        'FAULT EXTERNAL: /clutch/can_bridge: no valid encoder frame for '), fault.detail
    assert '(receive_timeout 1.0 s)' in fault.detail
    off = bench.assert_latched_off(t_kill)
    # latched in the bridge: a RESET of the supervisor does not switch the amplifier on
    bench.watch.send(RESET)
    bench.assert_latched_off(off.t)
    assert bench.watch.bridge_state() == 'active'
    bench.assert_clean_exit()


@pytest.mark.timeout(400)
def test_a_restarted_emulator_comes_back_through_deactivate_activate_and_engages(bench):
    bench.drive()
    t_kill = bench.rig.kill('amplifier_emulator')
    bench.fault_after(t_kill)
    off = bench.assert_latched_off(t_kill)
    t_start = time.monotonic()
    bench.rig.start_emulator()
    assert wait_for(lambda: bench.hub.encoders_after(t_start), 90, fail_if=bench.problem)
    time.sleep(0.3)
    # the device is back, the FAULT stays latched until deactivate / activate
    assert all(not c.enable for c in bench.hub.commands_after(off.t))
    assert bench.watch.latest().state == State.FAULT
    bench.recover()
    bench.assert_clean_exit()


@pytest.mark.timeout(400)
def test_killing_the_hub_both_sides_reconnect_and_the_bridge_recovers(bench):
    port = bench.rig.port
    bench.drive()
    t_kill = bench.rig.kill('can_hub')
    fault = bench.fault_after(t_kill)
    assert fault.fault_code == int(Fault.EXTERNAL), fault
    # the hub's RST or its close, whichever the bridge reads first
    assert fault.detail.startswith(
        f'FAULT EXTERNAL: /clutch/can_bridge: socketcand 127.0.0.1:{port}'), fault.detail
    assert any(words in fault.detail for words in (
        'receive failed', 'closed the connection', 'send failed')), fault.detail
    emulator = bench.rig.procs['amplifier_emulator']
    assert wait_for(lambda: 'reopening the bus in' in emulator.output(), 30), emulator.output()
    t_hub = time.monotonic()
    bench.rig.start_hub()               # back on the same port
    assert bench.rig.port == port
    assert wait_for(lambda: bench.hub.encoders_after(t_hub), 90), 'the emulator did not return'
    assert wait_for(lambda: bench.hub.commands_after(t_hub), 90), 'the bridge did not return'
    assert 'bus reopened' in emulator.output()
    time.sleep(0.3)
    back = bench.hub.commands_after(t_hub)
    assert all(not c.enable and c.voltage == 0.0 for c in back), back[:5]  # FAULT latched
    assert bench.watch.latest().state == State.FAULT
    assert bench.rig.procs['can_hub'].output().count('opened can0') >= 3   # bridge, emulator, us
    bench.recover()
    bench.assert_clean_exit()


def free_port():
    """Return a TCP port nothing listens on."""
    with socket.socket() as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


@pytest.mark.timeout(400)
def test_the_launch_files_socketcand_emulator_graph_started_at_once_comes_up_and_engages(
        ros_context, tmp_path):
    """Every process of ``backend:=can can_interface:=socketcand emulator:=true`` at once."""
    from test_launch_file import describe, nodes
    loaded = tmp_path / 'loaded.yaml'
    loaded.write_text(yaml.safe_dump({block: {'ros__parameters': values}
                                      for block, values in LOADED_MACHINE.items()}))
    port = free_port()
    actions = nodes(describe(backend='can', can_interface='socketcand', emulator=True,
                             can_port=str(port), overrides_file=str(loaded)))
    assert set(actions) == {'can_hub', 'amplifier_emulator', 'can_bridge', 'controller',
                            'supervisor'}
    made = Bench(ros_context, tmp_path, start=False)
    made.rig.port = port
    try:
        # as launch_ros runs a <node>: its arguments, then the ROS arguments, its files,
        # and a params file of its own with what <param name=...> set
        for name, action in actions.items():
            argv = [str(ROS2), 'run', 'clutch_actuator', action['exec'], *action['args'],
                    '--ros-args', '-r', f'__node:={name}', '-r',
                    f'__ns:={action["namespace"]}']
            for path in action['files']:
                argv += ['--params-file', path]
            if action['params']:
                own = tmp_path / f'{name}_launch_params.yaml'
                own.write_text(yaml.safe_dump({f'{action["namespace"]}/{name}': {
                    'ros__parameters': action['params']}}))
                argv += ['--params-file', str(own)]
            made.rig.start(name, argv)
        made.observe()
        assert wait_for(lambda: made.hub.encoders_after(0.0), 60, fail_if=made.problem)
        time.sleep(1.0)
        assert not any(s.state == State.FAULT for s in made.watch.statuses_after(0.0)), \
            made.watch.latest()
        code, out = made.rig.run_tool(['engage', '--launch', '--timeout', '90'], timeout=150)
        assert code == 0 and 'ENGAGED' in out, f'{out}\n{made.rig.logs()}'
        assert made.rig.procs['can_hub'].output().count('opened can0') >= 3
        made.assert_clean_exit()
    finally:
        made.close()

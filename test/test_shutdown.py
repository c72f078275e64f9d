# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Bounded shutdown of ``run_nodes``: a hang on the way out never keeps the process, nor the motor.

Each case runs a small node process (``SCRIPT``) whose ``on_shutdown``
publishes 0 V on ``probe_voltage``, as the controller does, and which hangs
where the real nodes once did: in the node's destruction, inside C code, with
the GIL released (a glibc mutex locked twice through ``ctypes.CDLL``) or held
(the same through ``ctypes.PyDLL``), or in a callback before the shutdown
even starts. This test process listens to ``probe_voltage`` and sends the
signals. The hangs never end by themselves, so which way the process ended
is told by its exit code and its one line on stderr, not by timing.
"""

import os
from pathlib import Path
import select
import signal
import subprocess
import sys
import time

from clutch_actuator.nodes import common
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64

ROOT = Path(__file__).resolve().parent.parent
pytestmark = pytest.mark.ros

VOLTAGE_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                         depth=10, durability=DurabilityPolicy.VOLATILE)

SCRIPT = """
import ctypes
import sys
import time

import rclpy
from clutch_actuator.nodes.common import run_nodes
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64

MODE = sys.argv[1]      # normal, destroy, destroy-gil, callback, busy
QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                 depth=10, durability=DurabilityPolicy.VOLATILE)


def hang_in_c(hold_gil):
    # A glibc mutex (zeroed: PTHREAD_MUTEX_INITIALIZER) locked twice by one thread never
    # returns, and signals do not interrupt it: a C call stuck for good.
    lib = ctypes.PyDLL(None) if hold_gil else ctypes.CDLL(None)
    mutex = ctypes.create_string_buffer(64)
    lib.pthread_mutex_lock(mutex)
    print('hanging', flush=True)
    lib.pthread_mutex_lock(mutex)


def build(context):
    node = rclpy.create_node('shutdown_probe', context=context)
    pub = node.create_publisher(Float64, 'probe_voltage', QOS)
    node.shut = False

    def on_shutdown():
        node.shut = True
        pub.publish(Float64(data=0.0))
    node.on_shutdown = on_shutdown
    if MODE in ('destroy', 'destroy-gil'):
        node.destroy_node = lambda: hang_in_c(MODE == 'destroy-gil')

    def ready():
        if pub.get_subscription_count():
            timer.cancel()
            pub.publish(Float64(data=6.0))
            print('ready', flush=True)
            if MODE == 'callback':
                node.create_timer(0.01, lambda: hang_in_c(False))
            if MODE == 'busy':
                node.create_timer(0.001, overrun)

    def overrun():
        # A 1 kHz control timer that overruns every period: the executor is never idle.
        # (Sleeping, not spinning: a pure-Python spin kept the GIL from the signal
        # watcher's thread for seconds on a loaded machine, which is not what this
        # test is about.)
        time.sleep(0.002)
        if node.shut:
            print('timer after shutdown', file=sys.stderr, flush=True)

    timer = node.create_timer(0.01, ready)
    return node


sys.exit(run_nodes(build, args=['probe'], prog='probe'))
"""


class Probe:
    """The node process and this process's subscription to its ``probe_voltage``."""

    def __init__(self, context, mode, timeout=None):
        """
        Start the node process and subscribe.

        :param context: rclpy context of this test
        :param mode: normal, destroy, destroy-gil or callback (see ``SCRIPT``)
        :param timeout: shutdown timeout [s] for the node process (None: the default)
        """
        env = dict(os.environ)
        env.pop(common.SHUTDOWN_TIMEOUT_ENV, None)
        if timeout is not None:
            env[common.SHUTDOWN_TIMEOUT_ENV] = str(timeout)
        self.node = rclpy.create_node('shutdown_listener', context=context)
        self.received = []
        self.sub = self.node.create_subscription(Float64, 'probe_voltage',
                                                 lambda m: self.received.append(m.data),
                                                 VOLTAGE_QOS)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.proc = subprocess.Popen([sys.executable, '-c', SCRIPT, mode], cwd=ROOT, env=env,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        self.lines, self._partial = [], b''

    def wait_for_line(self, expected, timeout=30.0):
        """Spin until the process has printed the line ``expected``."""
        deadline = time.monotonic() + timeout
        fd = self.proc.stdout.fileno()
        while expected not in self.lines and time.monotonic() < deadline and \
                self.proc.poll() is None:
            self.executor.spin_once(timeout_sec=0.01)
            readable, _, _ = select.select([fd], [], [], 0.01)
            if readable:
                *done, self._partial = (self._partial + os.read(fd, 4096)).split(b'\n')
                self.lines.extend(line.decode().strip() for line in done)
        assert expected in self.lines, (f'no {expected!r} from the node process: {self.lines}, '
                                        f'exit {self.proc.poll()}')

    def ready(self):
        """Wait until both sides matched and the first message (6 V) arrived."""
        self.wait_for_line('ready')
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline and 6.0 not in self.received:
            self.executor.spin_once(timeout_sec=0.02)
        assert 6.0 in self.received, 'the node process and this test never matched'

    def finish(self, timeout=30.0):
        """Wait for the process to exit; spin for what it sent last; return (code, stderr)."""
        try:
            _, err = self.proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            _, err = self.proc.communicate()
            raise AssertionError(f'the node process did not exit within {timeout:g} s: '
                                 f'{err.decode(errors="replace")}')
        err = err.decode(errors='replace')
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline and 0.0 not in self.received:
            self.executor.spin_once(timeout_sec=0.02)
        return self.proc.returncode, err

    def close(self):
        """Kill the process if it is still there; destroy this side."""
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.communicate()
        self.executor.shutdown()
        self.node.destroy_node()


def wait_delivered(pid, signum, timeout=10.0):
    """
    Wait until no ``signum`` is pending for process ``pid``.

    Two signals of one kind sent back to back may merge into one while the
    first is still pending; this tells when the next one counts on its own.
    """
    bit = 1 << (signum - 1)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        with open(f'/proc/{pid}/status') as f:
            pending = [int(line.split()[1], 16) for line in f
                       if line.startswith(('SigPnd:', 'ShdPnd:'))]
        if not any(p & bit for p in pending):
            return
        time.sleep(0.001)
    raise AssertionError(f'signal {signum} still pending for process {pid}')


def forced_lines(err):
    return [line for line in err.splitlines() if 'exiting now' in line]


@pytest.mark.timeout(90)
def test_sigterm_still_exits_0_and_publishes_0v(ros_context):
    probe = Probe(ros_context, 'normal')
    try:
        probe.ready()
        probe.proc.send_signal(signal.SIGTERM)
        code, err = probe.finish()
        assert code == 0, err
        assert forced_lines(err) == []
        assert probe.received[-1] == 0.0
    finally:
        probe.close()


@pytest.mark.timeout(90)
def test_a_timer_that_always_overruns_stops_before_the_flush_and_the_exit_is_clean(ros_context):
    # Found under load: the flush after on_shutdown kept running a 1 kHz timer's backlog
    # past the 3 s deadline (exit 124). The timers stop first; none runs after on_shutdown.
    probe = Probe(ros_context, 'busy')
    try:
        probe.ready()
        time.sleep(0.2)                 # let the overrun build up
        probe.proc.send_signal(signal.SIGTERM)
        code, err = probe.finish()
        assert code == 0, err
        assert 'timer after shutdown' not in err
        assert forced_lines(err) == []
        assert probe.received[-1] == 0.0
    finally:
        probe.close()


@pytest.mark.timeout(90)
def test_destroy_hung_in_c_exits_at_the_deadline_with_0v_published(ros_context):
    probe = Probe(ros_context, 'destroy', timeout=1.0)
    try:
        probe.ready()
        probe.proc.send_signal(signal.SIGTERM)
        code, err = probe.finish()
        assert code == common.EXIT_SHUTDOWN_TIMEOUT, err
        assert forced_lines(err) == [
            'probe: shutdown not finished 1 s after SIGTERM: exiting now (code 124); '
            'stuck in: destroying the nodes; on_shutdown: done'], err
        assert 0.0 in probe.received
    finally:
        probe.close()


@pytest.mark.timeout(90)
def test_destroy_hung_holding_the_gil_is_ended_by_the_faulthandler_backstop(ros_context):
    # No Python thread can run: the C watchdog of faulthandler ends the process,
    # with the traceback of the stuck main thread.
    probe = Probe(ros_context, 'destroy-gil', timeout=1.0)
    try:
        probe.ready()
        probe.proc.send_signal(signal.SIGTERM)
        code, err = probe.finish()
        assert code == 1, err
        assert 'Timeout (0:00:02)!' in err and 'hang_in_c' in err, err
        assert 0.0 in probe.received
    finally:
        probe.close()


@pytest.mark.timeout(90)
def test_second_signal_exits_at_once(ros_context):
    # The deadline (10 min) is far beyond the test's limit: only the second signal
    # can end this process.
    probe = Probe(ros_context, 'destroy', timeout=600.0)
    try:
        probe.ready()
        probe.proc.send_signal(signal.SIGTERM)
        probe.wait_for_line('hanging')
        probe.proc.send_signal(signal.SIGINT)
        code, err = probe.finish()
        assert code == 128 + signal.SIGINT, err
        assert forced_lines(err) == [
            'probe: second SIGINT during shutdown: exiting now (code 130); '
            'stuck in: destroying the nodes; on_shutdown: done'], err
        assert 0.0 in probe.received
    finally:
        probe.close()


@pytest.mark.timeout(90)
def test_forced_exit_publishes_0v_when_a_callback_hung_before_the_shutdown(ros_context):
    # The main thread never leaves the hung callback, so it never reaches on_shutdown:
    # the forced exit runs it from its own thread first.
    probe = Probe(ros_context, 'callback', timeout=600.0)
    try:
        probe.ready()
        probe.wait_for_line('hanging')
        probe.proc.send_signal(signal.SIGTERM)
        wait_delivered(probe.proc.pid, signal.SIGTERM)
        probe.proc.send_signal(signal.SIGTERM)
        code, err = probe.finish()
        assert code == 128 + signal.SIGTERM, err
        assert forced_lines(err) == [
            'probe: second SIGTERM during shutdown: exiting now (code 143); '
            'stuck in: spinning; on_shutdown: run by the forced exit'], err
        assert 0.0 in probe.received
    finally:
        probe.close()


def test_shutdown_timeout_comes_from_the_argument_the_environment_or_the_default(monkeypatch):
    monkeypatch.delenv(common.SHUTDOWN_TIMEOUT_ENV, raising=False)
    assert common.shutdown_timeout() == common.DEFAULT_SHUTDOWN_TIMEOUT == 3.0
    assert common.shutdown_timeout(0.5) == 0.5
    monkeypatch.setenv(common.SHUTDOWN_TIMEOUT_ENV, '7.5')
    assert common.shutdown_timeout() == 7.5
    assert common.shutdown_timeout(2) == 2.0
    monkeypatch.setenv(common.SHUTDOWN_TIMEOUT_ENV, ' ')
    assert common.shutdown_timeout() == 3.0


@pytest.mark.parametrize('text', ['0', '-1', 'nan', 'inf', 'soon', '3 s'])
def test_a_bad_shutdown_timeout_in_the_environment_is_one_line_and_exit_2(monkeypatch, capsys,
                                                                          text):
    monkeypatch.setenv(common.SHUTDOWN_TIMEOUT_ENV, text)
    with pytest.raises(ValueError, match=common.SHUTDOWN_TIMEOUT_ENV):
        common.shutdown_timeout()
    assert common.run_nodes(lambda context: [], args=['probe'], prog='probe') == 2
    err = capsys.readouterr().err
    assert err.startswith(f"probe: error: {common.SHUTDOWN_TIMEOUT_ENV}='{text}'") and \
        err.endswith(': expected a number of seconds > 0\n') and err.count('\n') == 1, err
    assert not rclpy.ok()


@pytest.mark.parametrize('value', [0.0, -2.0, float('nan'), float('inf'), True, '3'])
def test_a_bad_shutdown_timeout_argument_is_refused(value):
    with pytest.raises(ValueError, match='shutdown timeout'):
        common.shutdown_timeout(value)


def test_stop_signals_complete_the_future_from_the_watcher_and_restore_handlers():
    before = signal.getsignal(signal.SIGUSR1)
    guard = common.StopSignals(signals=(signal.SIGUSR1,)).install()
    try:
        assert signal.getsignal(signal.SIGUSR1) is not before
        os.kill(os.getpid(), signal.SIGUSR1)
        deadline = time.monotonic() + 10.0
        while not guard.future.done() and time.monotonic() < deadline:
            time.sleep(0.01)
        assert guard.future.result() == 'SIGUSR1'
        os.kill(os.getpid(), signal.SIGUSR1)       # a repeat without force changes nothing
        deadline = time.monotonic() + 10.0
        while len(guard.received) < 2 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert guard.received == ['SIGUSR1', 'SIGUSR1']
    finally:
        guard.close()
    assert signal.getsignal(signal.SIGUSR1) is before
    assert signal.set_wakeup_fd(-1) == -1          # no descriptor left behind

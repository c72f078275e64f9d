# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The CAN rig as a user runs it across processes, and what an observer outside it sees.

Used by ``test/test_can_faults.py`` (outcomes) and ``bench/bench_can_faults.py``
(timing). :class:`Rig` starts ``can_hub``, ``amplifier_emulator`` and the graph
(``bringup --backend can --can-transport socketcand``: bridge, controller and
supervisor in one process), each as ``scripts/ros2 run clutch_actuator ...`` in
a session of its own with its output in a file, in real time (no lockstep),
on the shipped params file and ``config/socketcand.yaml`` with the hub's port,
and kills or stops them by their process group. Two observers, neither part
of the graph:

* :class:`HubWatch`: a third client on the hub (python-can's socketcand
  interface, as the nodes) that keeps every AmplifierCommand frame the bridge
  sends (voltage, enable) and the arrival of every encoder frame of the
  device, stamped with ``time.monotonic`` on arrival; it reconnects by itself
  when the hub comes back.
* :class:`GraphWatch`: an rclpy node that keeps ``engagement_status``, sends
  engagement commands, and drives the bridge's lifecycle through its
  ``change_state`` service (``lifecycle_msgs/srv/ChangeState``), as
  ``ros2 lifecycle set /clutch/can_bridge deactivate`` does.

Times are ``time.monotonic()`` of this process (CLOCK_MONOTONIC, the same in
every process of the machine).
"""

from dataclasses import dataclass
import os
from pathlib import Path
import re
import signal
import subprocess
import threading
import time

import can
from clutch_actuator.can.bus import open_bus
from clutch_actuator.can.protocol import COMMAND, ENCODER, FrameError
from clutch_actuator.core.errors import ParameterError

ROOT = Path(__file__).resolve().parent.parent
ROS2 = ROOT / 'scripts' / 'ros2'
PARAMS = ROOT / 'config' / 'clutch_actuator.yaml'
OVERLAY = ROOT / 'config' / 'socketcand.yaml'
NAMESPACE = '/clutch'
BRIDGE = f'{NAMESPACE}/can_bridge'
HUB_LINE = re.compile(r'can_hub: listening on 127\.0\.0\.1:(\d+), channels can0')


def overlay_text(port):
    """Return the shipped socketcand overlay with the hub's ``port``."""
    text = OVERLAY.read_text()
    if 'port: 29536' not in text:
        raise ValueError(f'{OVERLAY}: no "port: 29536" to replace')
    return text.replace('port: 29536', f'port: {port}')


class Process:
    """One process of the rig: its own session, its output in a file."""

    def __init__(self, name, argv, log_path, env=None):
        """Start ``argv``; its output goes to ``log_path``."""
        self.name, self.argv, self.log_path = name, list(argv), Path(log_path)
        self.log = open(self.log_path, 'ab')
        self.proc = subprocess.Popen(self.argv, stdout=self.log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, cwd=str(ROOT),
                                     env=dict(env or os.environ), start_new_session=True)

    @property
    def pid(self):
        """Return the process id (also its process group's)."""
        return self.proc.pid

    def running(self):
        """Return True while it runs."""
        return self.proc.poll() is None

    def signal(self, signum):
        """Send ``signum`` to its process group while it runs; return the monotonic time."""
        t = time.monotonic()
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signum)
            except ProcessLookupError:
                pass
        return t

    def stop(self, timeout=15.0):
        """SIGTERM, SIGKILL after ``timeout``; return the exit code."""
        self.signal(signal.SIGTERM)
        try:
            return self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.signal(signal.SIGKILL)
            return self.proc.wait(timeout=5.0)
        finally:
            self.log.close()

    def output(self):
        """Return everything it printed so far."""
        try:
            return self.log_path.read_text(errors='replace')
        except OSError:
            return ''


class Rig:
    """
    Hub, emulator and graph as processes, started and ended as a user does.

    :param workdir: folder for the overlay and the logs
    :param extra_params: ``{node block: {parameter: value}}`` written after the overlay
        (e.g. longer timeouts for a loaded machine); None: none
    :param env: environment of the processes (None: this one's)
    """

    def __init__(self, workdir, extra_params=None, env=None):
        """Prepare; nothing starts before :meth:`start_hub`."""
        self.workdir = Path(workdir)
        self.workdir.mkdir(parents=True, exist_ok=True)
        self.extra_params = extra_params or {}
        self.env = dict(env or os.environ)
        self.port = None
        self.procs = {}
        self.starts = {}
        self.ended = []             # processes stopped or killed, for their logs

    def _log(self, name):
        self.starts[name] = self.starts.get(name, 0) + 1
        return self.workdir / f'{name}.{self.starts[name]}.log'

    def params_files(self):
        """Return the params files of the nodes: shipped, overlay, extra (written here)."""
        overlay = self.workdir / 'socketcand.yaml'
        overlay.write_text(overlay_text(self.port))
        files = [PARAMS, overlay]
        if self.extra_params:
            import yaml
            extra = self.workdir / 'extra.yaml'
            extra.write_text(yaml.safe_dump({block: {'ros__parameters': values}
                                             for block, values in self.extra_params.items()}))
            files.append(extra)
        return files

    def start_hub(self, timeout=30.0):
        """Start ``can_hub`` (a free port the first time, the same port again); return it."""
        port = 0 if self.port is None else self.port
        proc = Process('can_hub', [str(ROS2), 'run', 'clutch_actuator', 'can_hub',
                                   '--port', str(port)], self._log('can_hub'), self.env)
        self.procs['can_hub'] = proc
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            match = HUB_LINE.search(proc.output())
            if match:
                self.port = int(match.group(1))
                return proc
            if not proc.running():
                break
            time.sleep(0.02)
        raise RuntimeError(f'can_hub did not start: {proc.output()[-2000:]!r}')

    def _node(self, name, exe, args=()):
        argv = [str(ROS2), 'run', 'clutch_actuator', exe, *args, '--ros-args']
        for path in self.params_files():
            argv += ['--params-file', str(path)]
        argv += ['-r', f'__ns:={NAMESPACE}']
        proc = Process(name, argv, self._log(name), self.env)
        self.procs[name] = proc
        return proc

    def start_emulator(self):
        """Start ``amplifier_emulator`` on the hub's can0."""
        return self._node('amplifier_emulator', 'amplifier_emulator')

    def start_graph(self):
        """Start ``bringup --backend can --can-transport socketcand`` (bridge, controller, ...)."""
        return self._node('bringup', 'bringup',
                          ['--backend', 'can', '--can-transport', 'socketcand'])

    def start(self, name, argv):
        """Start any command as a process of the rig (e.g. what ros2 launch would run)."""
        proc = Process(name, argv, self._log(name), self.env)
        self.procs[name] = proc
        return proc

    def run_tool(self, args, timeout=60.0):
        """Run ``scripts/ros2 run clutch_actuator <args>`` to its end; return (code, output)."""
        done = subprocess.run([str(ROS2), 'run', 'clutch_actuator', *args], cwd=str(ROOT),
                              env=self.env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                              stdin=subprocess.DEVNULL, timeout=timeout, text=True)
        return done.returncode, done.stdout

    def kill(self, name, signum=signal.SIGKILL):
        """Send ``signum`` to a process of the rig; return the monotonic time just before."""
        proc = self.procs.pop(name)
        t = proc.signal(signum)
        proc.proc.wait(timeout=10.0)
        proc.log.close()
        self.ended.append(proc)
        return t

    def exited(self):
        """Return ``{name: exit code}`` of the processes of the rig that exited on their own."""
        return {name: p.proc.returncode for name, p in self.procs.items() if not p.running()}

    def stop(self):
        """End every process, the graph first (it leaves 0 V on the bus), the hub last."""
        late = ('amplifier_emulator', 'can_hub')
        order = [n for n in self.procs if n not in late] + [n for n in late if n in self.procs]
        codes = {}
        for name in order:
            proc = self.procs.pop(name)
            codes[name] = proc.stop()
            self.ended.append(proc)
        return codes

    def logs(self, chars=3000):
        """Return the end of every process's output, for a failure message."""
        out = []
        for proc in self.ended + list(self.procs.values()):
            out.append(f'--- {proc.name} ({proc.log_path.name}) ---\n'
                       f'{proc.output()[-chars:]}')
        return '\n'.join(out)


@dataclass(frozen=True)
class CommandFrame:
    """An AmplifierCommand frame seen on the hub."""

    t: float
    voltage: float
    enable: bool


class HubWatch:
    """
    A client of the hub that keeps the bridge's command frames and the device's encoder frames.

    :param protocol: :class:`~clutch_actuator.can.protocol.Protocol` of the frames
    :param port: the hub's TCP port
    """

    def __init__(self, protocol, port, host='127.0.0.1'):
        """Connect (retrying until the hub listens) and start the reading thread."""
        self.protocol, self.host, self.port = protocol, host, port
        self.command_id = protocol.frame_id(COMMAND)
        self.encoder_id = protocol.frame_id(ENCODER)
        self.commands = []          # CommandFrame
        self.encoders = []          # arrival times of encoder frames
        self.connects = []          # monotonic times of each (re)connect
        self.losses = []            # monotonic times of each lost connection
        self.bad = 0
        self.lock = threading.Lock()
        self.stopped = threading.Event()
        self.bus = None
        self.thread = threading.Thread(target=self._run, name='hub_watch', daemon=True)
        self.thread.start()

    def _connect(self):
        try:
            self.bus = open_bus('socketcand', 'can0', 0, self.host, self.port)
        except ParameterError:
            self.bus = None
            return False
        with self.lock:
            self.connects.append(time.monotonic())
        return True

    def _run(self):
        while not self.stopped.is_set():
            if self.bus is None and not self._connect():
                self.stopped.wait(0.02)
                continue
            try:
                message = self.bus.recv(timeout=0.05)
            except (can.CanError, OSError):
                t = time.monotonic()
                self._close()
                with self.lock:
                    self.losses.append(t)
                continue
            if message is not None:
                self._keep(message, time.monotonic())
        self._close()

    def _close(self):
        if self.bus is not None:
            try:
                self.bus.shutdown()
            except (can.CanError, OSError):
                pass
            self.bus = None

    def _keep(self, message, t):
        if message.arbitration_id == self.encoder_id:
            with self.lock:
                self.encoders.append(t)
            return
        if message.arbitration_id != self.command_id:
            return
        try:
            decoded = self.protocol.decode(message, COMMAND)
        except FrameError:
            self.bad += 1
            return
        with self.lock:
            self.commands.append(CommandFrame(t, float(decoded['voltage']),
                                              bool(decoded['enable'])))

    def commands_after(self, t):
        """Return the command frames that arrived after ``t``."""
        with self.lock:
            return [c for c in self.commands if c.t > t]

    def encoders_after(self, t):
        """Return the arrival times of the encoder frames after ``t``."""
        with self.lock:
            return [e for e in self.encoders if e > t]

    def first_connect_after(self, t):
        """Return the first (re)connect after ``t``, or None."""
        with self.lock:
            return next((c for c in self.connects if c > t), None)

    def close(self):
        """Stop the thread and close the bus."""
        self.stopped.set()
        self.thread.join(timeout=5.0)


@dataclass(frozen=True)
class StatusSeen:
    """An engagement_status as it arrived here."""

    t: float
    state: int
    fault_code: int
    detail: str
    command_count: int
    command_accepted: bool


class GraphWatch:
    """
    An rclpy node outside the graph: engagement_status, commands, the bridge's lifecycle.

    :param context: initialised rclpy Context
    """

    def __init__(self, context):
        """Create the node and spin it on a thread of its own."""
        from clutch_actuator.nodes.common import COMMAND_QOS, STATUS_QOS
        from clutch_actuator_interfaces.msg import EngagementCommand, EngagementStatus
        from lifecycle_msgs.srv import ChangeState, GetState
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        self.EngagementCommand = EngagementCommand
        self.context = context
        self.node = rclpy.create_node('fault_watch', namespace=NAMESPACE, context=context)
        self.statuses = []
        self.lock = threading.Lock()
        self.node.create_subscription(EngagementStatus, 'engagement_status', self._on_status,
                                      STATUS_QOS)
        self.pub = self.node.create_publisher(EngagementCommand, 'engagement_command',
                                              COMMAND_QOS)
        self.change_state = self.node.create_client(ChangeState, f'{BRIDGE}/change_state')
        self.get_state = self.node.create_client(GetState, f'{BRIDGE}/get_state')
        self.ChangeState, self.GetState = ChangeState, GetState
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.stopped = threading.Event()
        self.thread = threading.Thread(target=self._spin, name='graph_watch', daemon=True)
        self.thread.start()

    def _spin(self):
        while not self.stopped.is_set() and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def _on_status(self, msg):
        seen = StatusSeen(time.monotonic(), int(msg.state), int(msg.fault_code), msg.detail,
                          int(msg.command_count), bool(msg.command_accepted))
        with self.lock:
            self.statuses.append(seen)

    def latest(self):
        """Return the latest status, or None."""
        with self.lock:
            return self.statuses[-1] if self.statuses else None

    def statuses_after(self, t):
        """Return the statuses that arrived after ``t``."""
        with self.lock:
            return [s for s in self.statuses if s.t > t]

    def first_after(self, t, predicate):
        """Return the first status after ``t`` for which ``predicate(status)``, or None."""
        return next((s for s in self.statuses_after(t) if predicate(s)), None)

    def ready(self):
        """Return True once a status came and the supervisor reads commands."""
        return self.latest() is not None and self.pub.get_subscription_count() > 0

    def send(self, code, torque=0.0, engage_time=0.0):
        """Publish an EngagementCommand stamped now; return the monotonic time."""
        msg = self.EngagementCommand(command=int(code), target_torque=float(torque),
                                     engage_time=float(engage_time))
        msg.header.stamp = self.node.get_clock().now().to_msg()
        t = time.monotonic()
        self.pub.publish(msg)
        return t

    def _call(self, client, request, timeout):
        if not client.wait_for_service(timeout_sec=timeout):
            raise TimeoutError(f'{client.srv_name}: no service within {timeout} s')
        future = client.call_async(request)
        deadline = time.monotonic() + timeout
        while not future.done():
            if time.monotonic() > deadline:
                raise TimeoutError(f'{client.srv_name}: no answer within {timeout} s')
            time.sleep(0.01)
        return future.result()

    def lifecycle(self, transition, timeout=10.0):
        """
        Ask the bridge for a lifecycle ``transition`` ('deactivate', 'activate', ...).

        What ``ros2 lifecycle set /clutch/can_bridge <transition>`` does. Return
        True if the bridge carried it out.
        """
        from lifecycle_msgs.msg import Transition
        request = self.ChangeState.Request()
        request.transition.id = getattr(Transition, f'TRANSITION_{transition.upper()}')
        return bool(self._call(self.change_state, request, timeout).success)

    def bridge_state(self, timeout=10.0):
        """Return the bridge's lifecycle state label ('active', 'inactive', ...)."""
        return self._call(self.get_state, self.GetState.Request(), timeout).current_state.label

    def close(self):
        """Stop spinning and destroy the node."""
        self.stopped.set()
        self.thread.join(timeout=5.0)
        self.executor.shutdown()
        self.node.destroy_node()


def wait_for(condition, timeout, poll=0.01, fail_if=None):
    """
    Wait until ``condition()`` is true; return it, or None after ``timeout`` s.

    :param fail_if: ``callable() -> str`` checked meanwhile; a non-empty text raises
        AssertionError with it (a process that exited)
    """
    deadline = time.monotonic() + timeout
    while True:
        value = condition()
        if value:
            return value
        if fail_if is not None:
            problem = fail_if()
            if problem:
                raise AssertionError(problem)
        if time.monotonic() > deadline:
            return None
        time.sleep(poll)

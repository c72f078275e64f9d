# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The ``can`` backend: the motor amplifier and Hall encoder on a CAN bus.

:meth:`CanBackend.configure` loads the DBC (``dbc_file``, '' for the packaged
``config/clutch_actuator.dbc``; ``can.mapping_file`` an optional YAML file with
the logical-name mapping) and opens the bus (``can.interface``,
``can.channel``, ``can.bitrate``; for 'socketcand' ``can.host`` and
``can.port``, see :mod:`clutch_actuator.can.bus`).

Writing: one AmplifierCommand frame per new command, and the same value again
every ``keepalive_period`` (the node's periodic call) or as soon as it
changes. A refused send (full transmit queue, OS error) is counted, never
raised.

Reading: in real time with ``can.receive_thread`` (default) on a bus
another process feeds (every interface but 'virtual'), a
:class:`~clutch_actuator.can.reader.FrameReader` thread waits in
``bus.recv(timeout)`` and wakes the node at each frame
(:meth:`CanBackend.start_receiving`); the node's executor then takes the
queued frames and the backend decodes them, as it does polled ones. Without
the thread (lockstep, made-up time, 'virtual', whose device is in this
process and queues its frames from this process's own executor, or
``can.receive_thread`` false) every waiting frame is read at each poll
(``bus.recv(timeout=0)``, at most :data:`MAX_RX_PER_POLL`). A bad frame is
dropped and counted per reason (:class:`~clutch_actuator.can.protocol.Inbox`).
Real time: each
valid encoder frame completes a sample (position from the unwrapped count /
resolution + offset, velocity by differencing counts over the samples the
alive counter says passed, current from the latest status frame, the shaft
sensors' latest frames). Lockstep: a sample is complete once every frame of
it has arrived.

Failures (:attr:`~clutch_actuator.backends.base.ActuatorBackend.failure`):
a bus-off error frame, :data:`BUS_ERRORS_TO_RESTART` send or receive errors
in a row, or a lost socketcand connection (the server closed or reset it:
the first failed call). The backend sends 0 V, disabled, while it can. The
node's FAULT stays latched until deactivate / activate, whatever happens to
the bus meanwhile:

* a lost socketcand connection (the hub or the daemon went away): the bus is
  closed and opened again after ``restart_backoff``, doubled on every failed
  try (at most 2**8 times the first), whatever ``restart_policy`` says: the
  connection is the transport, not the CAN bus, and a reconnect sends nothing
  but 0 V, disabled, while the FAULT is latched;
* bus-off or errors in a row: ``restart_policy`` 'none' (default) leaves the
  bus as it is (a SocketCAN controller restarts by itself with the kernel's
  ``restart-ms``); 'reopen' closes it and reopens it with the same back-off.

:meth:`CanBackend.activate` opens a closed bus at once (it raises the
:class:`~clutch_actuator.core.errors.ParameterError` of the open, and the
activate transition fails with it), so deactivate / activate recovers without
waiting for the back-off.
"""

from collections import Counter
from itertools import chain
import time

import can
from clutch_actuator.backends.base import ActuatorBackend, Reading, setting
from clutch_actuator.can.bus import (
    CAN_LOG_PARAMETERS, is_connection_lost, load_protocol, open_configured_bus,
    SOCKETCAND_PARAMETERS, VIRTUAL_ONLY_IN_PROCESS, virtual_peers)
from clutch_actuator.can.protocol import (
    COMMAND, DEVICE_FRAMES, ENCODER, EncoderTracker, Inbox, Sender, SENSOR_FRAMES, STATUS)
from clutch_actuator.can.reader import FrameReader
from clutch_actuator.core.errors import ParameterError

CAN_ERR_BUSOFF = 0x040
"""SocketCAN error class (linux/can/error.h): the controller went bus-off."""
MAX_RX_PER_POLL = 1000
"""Most frames one read takes (a flood never starves the executor)."""
BUS_ERRORS_TO_RESTART = 10
"""Consecutive receive or send errors that count as a lost bus."""


def _policy(value):
    return None if value in ('none', 'reopen') else "'none' or 'reopen'"


SPECS = [
    setting('can.interface', 'virtual', 'python-can interface: virtual (emulator in this '
            'process), socketcand (a can_hub or a socketcand daemon), socketcan (can0 of '
            'this machine), replay (a recorded log, can.channel its path), ...', '-', None,
            read_only=True),
    setting('can.channel', 'clutch', 'python-can channel (can0 on the rig and on a '
            'socketcand server)', '-', None, read_only=True),
    setting('can.bitrate', 1000000, 'CAN bit rate (for interfaces that take one; the 6 frames '
            'of a 1 ms sample need 0.81 Mbit/s with worst-case bit stuffing)', 'bit/s',
            (10000, 1000000), read_only=True, integer=True),
] + [setting(name, default, text, unit, limits, read_only=True, integer=name == 'can.port')
     for name, default, text, unit, limits in SOCKETCAND_PARAMETERS + CAN_LOG_PARAMETERS] + [
    setting('can.mapping_file', '', 'YAML file mapping logical names to DBC messages '
            "and signals ('': the default mapping)", '-', None, read_only=True),
    setting('can.poll_period', 0.0005, 'period of the receive poll (real time with '
            'can.receive_thread: frames wake the node, the timer only keeps the watchdog and '
            'the keep-alive going)', 's', (1e-4, 0.1), read_only=True),
    setting('can.receive_thread', True, "real time, every interface but 'virtual': a "
            'thread waits for frames (blocking recv) and wakes the node at each arrival '
            '(false: the node polls the bus every can.poll_period)', '-', None,
            read_only=True),
    setting('dbc_file', '', "DBC database ('': the packaged config/clutch_actuator.dbc)",
            '-', None, read_only=True),
    setting('keepalive_period', 0.01, 'the command frame is repeated at least this often '
            'while enabled', 's', (1e-3, 1.0), read_only=True),
    setting('restart_policy', 'none', "on bus-off or errors in a row: 'none' (leave the bus "
            "as it is) or 'reopen' (reopen it after restart_backoff); a lost socketcand "
            'connection is always reopened; the FAULT stays latched until deactivate / '
            'activate', '-', None, validator=_policy),
    setting('restart_backoff', 0.5, 'first wait before reopening the bus (doubled on each '
            'failure, at most 256 times)', 's', (0.01, 60.0)),
]


class CanBackend(ActuatorBackend):
    """python-can bus, DBC protocol, alive counters and checksums, bus loss and reopening."""

    SPECS = SPECS
    DESCRIPTION = 'CAN bridge'
    HARDWARE_ID = 'CAN amplifier and encoder'
    SILENCE = 'no valid encoder frame'

    def __init__(self, params, cfg, lockstep=False):
        """Keep the settings; the DBC is loaded and the bus opened at :meth:`configure`."""
        super().__init__(params, cfg, lockstep)
        sp = params.sensors
        self.dt = sp.sample_period
        self.resolution = sp.encoder_resolution
        self.encoder_offset = sp.encoder_offset
        self.bus = self.protocol = self.inbox = self.sender = None
        self.reader = None
        self.v_limits = super().voltage_limits()
        self.sample_set = set()
        self._rate_base = ({}, None)
        self._reset_run()

    def _reset_run(self):
        self.voltage = 0.0
        self.enabled = False
        self.last_tx = None
        self.sent = None            # (voltage, enable) of the last frame sent
        self.status = None
        self.sensors = {}
        self.seen = set()
        self.prev_count = None
        self.prev_lost = 0
        self.position = self.velocity = 0.0
        self.tracker = None
        self.restart_at = None
        self.backoff = None
        self.restarts_failed = 0
        self.bus_errors_in_row = 0
        self.bus_error = ''          # the latest send / receive error, for the failure reason
        self.connection_lost = False

    # --- configure / activate -----------------------------------------------

    @property
    def poll_period(self):
        """Return the receive poll's period [s] (``can.poll_period``)."""
        return self.cfg['can.poll_period']

    def voltage_limits(self):
        """Return the DBC's voltage range within the supply [V]."""
        return self.v_limits

    def configure(self):
        """Load the DBC and mapping, open the bus; ParameterError names what is wrong."""
        protocol = load_protocol(self.cfg['dbc_file'], self.cfg['can.mapping_file'])
        self.bus = open_configured_bus(self.cfg, at_start=True)
        self.protocol = protocol
        received = [n for n in DEVICE_FRAMES if protocol.has(n)]
        self.inbox = Inbox(protocol, received)
        self.sender = Sender(protocol, COMMAND)
        lo, hi = protocol.limits(COMMAND, 'voltage')
        supply = self.params.motor.supply_voltage
        self.v_limits = (max(lo, -supply), min(hi, supply))
        self.sample_set = set(received)
        self._reset_run()

    def opened_text(self):
        """Return the log line of an opened bus."""
        endpoint = ''
        if self.cfg['can.interface'] == 'socketcand':
            endpoint = f' at {self.cfg["can.host"]}:{self.cfg["can.port"]}'
        return (f'bus {self.cfg["can.interface"]}:{self.cfg["can.channel"]} open{endpoint}, '
                f'DBC {self.protocol.path}')

    def activate(self, now):
        """
        Open a closed bus, reset counters and receivers; real time: enable with a 0 V frame.

        :raises ParameterError: the closed bus cannot be opened (nothing changed)
        """
        if self.bus is None:
            self.bus = open_configured_bus(self.cfg)
            self.stats['restarts'] += 1
        super().activate(now)
        self._reset_run()
        self.tracker = EncoderTracker(self.protocol.bits(ENCODER, 'count'), self.resolution)
        for receiver in self.inbox.receivers.values():
            receiver.reset()
        self.enabled = True
        if not self.lockstep:
            self._send(0.0, True, now)

    def start_receiving(self, wake):
        """
        Real time: start the reader thread, which calls ``wake()`` when frames wait.

        :return: True if the thread runs (False: ``can.receive_thread`` is off, lockstep,
            or 'virtual')
        """
        if self.lockstep or not self.cfg.get('can.receive_thread', True):
            return False
        if self.cfg['can.interface'] == 'virtual':
            # The device is in this process: its frames are queued by this process's
            # own executor, which polls them at once; a thread would only contend with
            # it for the interpreter.
            return False
        if self.reader is None:
            self.reader = FrameReader(lambda: self.bus, wake, name='can_bridge_rx')
        self.reader.wake = wake
        self.reader.start()
        return True

    def stop_receiving(self):
        """Stop the reader thread (bounded wait); the frames it queued are still read."""
        if self.reader is not None:
            self.reader.stop()

    @property
    def receiving(self):
        """Return True while the reader thread runs."""
        return self.reader is not None and self.reader.running

    def deactivate(self, now):
        """Stop the reader thread, then 0 V, disabled."""
        self.stop_receiving()
        super().deactivate(now)

    def cleanup(self):
        """Stop the reader thread, send 0 V, disabled, if the bus is open, and close it."""
        self.stop_receiving()
        super().cleanup()
        self.enabled = False
        if self.bus is not None:
            self._send(0.0, False, None)
            try:
                self.bus.shutdown()
            except (can.CanError, OSError):
                pass
            self.bus = None

    # --- writing ------------------------------------------------------------

    def write(self, voltage, enable, now, new):
        """Send a new command at once; repeat the last one when the keep-alive is due."""
        self.voltage, self.enabled = voltage, bool(enable)
        if not new and self.sent == (voltage, self.enabled) and self.last_tx is not None \
                and now - self.last_tx < self.cfg['keepalive_period']:
            return True
        return self._send(voltage, self.enabled, now)

    def _send(self, voltage, enable, now):
        """Put one command frame on the bus; return True if the bus took it."""
        if self.bus is None or self.sender is None:
            return False
        try:
            message = self.sender.message({'voltage': voltage, 'enable': int(bool(enable))})
        except ValueError as err:
            self.stats['encode_errors'] += 1
            self.bus_error = f'command not encoded: {err}'
            return False
        self.last_tx = now if now is not None else time.monotonic()
        try:
            self.bus.send(message, timeout=0.0)
        except (can.CanError, OSError) as err:
            self.stats['tx_errors'] += 1
            self._bus_failed(err)
            return False
        self.sent = (voltage, bool(enable))
        self.bus_errors_in_row = 0
        self.stats['tx_frames'] += 1
        return True

    # --- reading ------------------------------------------------------------

    def read(self, now):
        """Read every waiting frame (the reader's queue, or the bus); return the samples."""
        out = []
        if self.bus is None:
            if self.reader is not None:
                self.reader.take()          # what the closed bus gave meanwhile
            self._maybe_reopen(now)
            return out
        items = self.reader.take() if self.reader is not None else ()
        if not self.receiving:
            items = chain(items, self._poll_bus())
        for bus, item in items:
            if bus is not self.bus:
                self.stats['rx_stale'] += 1     # queued from a bus closed since
                continue
            if isinstance(item, BaseException):
                self.stats['rx_errors'] += 1
                self._bus_failed(item)
                continue
            try:
                reading = self._on_frame(item, now)
            except Exception:  # a bad frame must never stop the bridge
                self.stats['handler_errors'] += 1
                continue
            if reading is not None:
                out.append(reading)
            if self.bus is None:
                return out          # bus-off: closed for a restart
        if self.bus_errors_in_row >= BUS_ERRORS_TO_RESTART:
            self._lost_bus(now, self.bus_error or f'{self.bus_errors_in_row} bus errors in a row')
        return out

    def _poll_bus(self):
        """Yield ``(bus, frame or exception)`` for every frame waiting on the bus now."""
        bus = self.bus
        for _ in range(MAX_RX_PER_POLL):
            try:
                message = bus.recv(timeout=0.0)
            except (can.CanError, OSError) as err:
                yield bus, err
                return
            if message is None:
                return
            yield bus, message
            if self.bus is not bus:
                return

    def _on_frame(self, message, now):
        self.stats['rx_frames'] += 1
        if message.is_error_frame:
            self.stats['error_frames'] += 1
            if message.arbitration_id & CAN_ERR_BUSOFF:
                self.inbox.accept(message)
                self._lost_bus(now, 'bus-off')
                return None
        decoded = self.inbox.accept(message)
        if decoded is None or self.tracker is None:
            return None
        name = decoded.name
        self.stats[f'rx_{name}'] += 1
        if name == STATUS:
            self.status = decoded.values
        elif name == ENCODER:
            self._on_encoder(decoded)
        else:
            self.sensors[name] = decoded.values
        if self.lockstep:
            self.seen.add(name)
            if self.seen >= self.sample_set:
                self.seen = set()
                return self._reading()
        elif name == ENCODER:
            return self._reading()
        return None

    def _on_encoder(self, decoded):
        count = self.tracker.update(decoded['count'])
        lost = self.inbox.receivers[ENCODER].lost
        steps = 1 + max(0, lost - self.prev_lost)
        self.prev_lost = lost
        if self.prev_count is None:
            self.velocity = 0.0
        else:
            self.velocity = (count - self.prev_count) / (self.resolution * self.dt * steps)
        self.prev_count = count
        self.position = count / self.resolution + self.encoder_offset

    def _reading(self):
        if self.prev_count is None:
            return None         # no encoder frame yet
        current = float(self.status['current']) if self.status else 0.0
        speeds = torques = None
        sensors = self.sensors
        if sensors:
            speeds, torques = [], []
            for name in SENSOR_FRAMES:
                values = sensors.get(name, {})
                speeds.append(float(values.get('speed', 0.0)))
                torques.append(float(values.get('torque', 0.0)))
        return Reading(float(self.position), float(self.velocity), current, speeds, torques)

    # --- bus loss and restart -----------------------------------------------

    def _bus_failed(self, err):
        """Count a failed send or receive; a lost connection counts as a lost bus at once."""
        self.bus_errors_in_row += 1
        self.bus_error = ' '.join(str(err).split()) or type(err).__name__
        if is_connection_lost(err):
            self.connection_lost = True
            self.bus_errors_in_row = max(self.bus_errors_in_row, BUS_ERRORS_TO_RESTART)

    def _lost_bus(self, now, reason):
        self.stats['bus_off'] += 1
        self.fail(reason)
        self._send(0.0, False, now)
        if self.connection_lost:
            self.stats['connection_lost'] += 1
        elif self.cfg['restart_policy'] != 'reopen':
            return          # bus-off, errors: the bus stays as it is
        self.connection_lost = False
        self.bus_errors_in_row = 0
        try:
            self.bus.shutdown()
        except (can.CanError, OSError):
            pass
        self.bus = None
        self.backoff = self.cfg['restart_backoff'] * 2 ** min(self.restarts_failed, 8)
        self.restart_at = now + self.backoff

    def _maybe_reopen(self, now):
        if self.restart_at is None or now < self.restart_at:
            return
        try:
            self.bus = open_configured_bus(self.cfg)
        except ParameterError as err:
            self.restarts_failed += 1
            self.backoff = self.cfg['restart_backoff'] * 2 ** min(self.restarts_failed, 8)
            self.restart_at = now + self.backoff
            self.bus_error = f'reopen failed ({err})'
            return
        self.stats['restarts'] += 1
        self.restarts_failed = 0
        self.restart_at = None
        self.bus_errors_in_row = 0

    # --- diagnostics --------------------------------------------------------

    def configure_warning(self, own_process):
        """
        Return what the user should know about the configured bus, or ''.

        A bridge alone in its process on 'virtual' meets no device. On a real bus (every
        interface but 'virtual' and 'replay'), the frames of one sample (the command and
        every device frame) must fit in the sample period at ``can.bitrate``: beyond the
        worst case (bit stuffing) frames queue and come late.
        """
        interface = self.cfg['can.interface']
        if own_process and interface == 'virtual':
            return (f'runs as its own process on virtual channel '
                    f'{self.cfg["can.channel"]!r}: {VIRTUAL_ONLY_IN_PROCESS}')
        if interface in ('virtual', 'replay') or self.protocol is None:
            return ''
        period, bitrate = self.params.sensors.sample_period, self.cfg['can.bitrate']
        names = [n for n in (COMMAND,) + DEVICE_FRAMES if self.protocol.has(n)]
        nominal, worst = self.protocol.bus_load(names, bitrate, period)
        if worst <= 1.0:
            return ''
        needed = worst * bitrate                  # [bit/s] with worst-case stuffing
        return (f'can.bitrate {bitrate} bit/s: the {len(names)} frames of one '
                f'{1e3 * period:g} ms sample take {100 * nominal:.0f} % of the bus '
                f'({100 * worst:.0f} % with worst-case bit stuffing): frames will queue and '
                f'come late; the bus needs at least {needed / 1e3:.0f} kbit/s '
                f'(1 Mbit/s: {100 * needed / 1e6:.0f} %)')

    def silence_hint(self):
        """Return the 'virtual reaches only this process' text if nobody here shares the bus."""
        if self.bus is not None and virtual_peers(self.bus) == 0:
            return (f'nobody else in this process is on virtual channel '
                    f'{self.cfg["can.channel"]!r}: {VIRTUAL_ONLY_IN_PROCESS}')
        return ''

    def _rates(self):
        """Frame rates [1/s] since the last diagnostics update, per received message and sent."""
        now = time.monotonic()
        counts = {k: v for k, v in self.stats.items() if k.startswith(('rx_', 'tx_frames'))}
        previous, since = self._rate_base
        self._rate_base = (dict(counts), now)
        if since is None or now <= since:
            return {}
        return {f'rate.{k}': f'{(v - previous.get(k, 0)) / (now - since):.1f}'
                for k, v in sorted(counts.items())}

    def diagnostics(self):
        """Return a warning ('bus errors', the virtual hint) and the bus's values."""
        drops = self.inbox.total_drops() if self.inbox is not None else Counter()
        bus_state = 'closed'
        if self.bus is not None:
            state = getattr(self.bus, 'state', None)
            bus_state = getattr(state, 'name', str(state)).lower()
        values = {'bus': bus_state, 'interface': self.cfg['can.interface'],
                  'channel': self.cfg['can.channel'], 'enabled': self.enabled,
                  'dropped': sum(drops.values())}
        values.update({f'drops.{k}': v for k, v in sorted(drops.items())})
        values.update(sorted(self.stats.items()))
        values.update(self._rates())
        if self.inbox is not None:
            values['lost_frames'] = sum(r.lost for r in self.inbox.receivers.values())
        if self.restart_at is not None:
            values['reopen_in_s'] = f'{self.backoff:.2f}'
        values['receive_thread'] = 'running' if self.receiving else 'off'
        if self.reader is not None:
            values.update({f'reader.{k}': v for k, v in sorted(self.reader.stats.items())})
        if hasattr(self.bus, 'frames_logged'):     # a LoggingBus (can.log_file)
            values['log_file'] = str(self.bus.path)
            values['log_frames'] = self.bus.frames_logged
            values['log_write_errors'] = self.bus.write_errors
        hint = self.silence_hint() if self.stats['rx_frames'] == 0 else ''
        if hint:
            return f'no frame from the device; {hint}', values
        if self.stats['error_frames'] or self.stats['tx_errors'] or self.stats['rx_errors']:
            return 'bus errors', values
        if values.get('log_write_errors'):
            return f'raw CAN log: {values["log_write_errors"]} write errors', values
        return '', values

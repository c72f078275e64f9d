# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The CAN fault cases across processes, timed from outside.

Run ``source scripts/env.sh && python bench/bench_can_faults.py [--case both|emulator|hub]
[--kills N] [--hub-down S] [--json FILE] [--domain-id N]`` after ``make setup``. It
prints figures and asserts nothing; the default (one emulator kill, one hub kill)
takes about 10 s, ``--kills 3`` 20-35 s.

The rig is the one of ``test/test_can_faults.py`` (``bench/can_fault_rig.py``):
``can_hub``, ``amplifier_emulator`` and ``bringup --backend can --can-transport
socketcand`` as processes, in real time, on the shipped params file and
``config/socketcand.yaml`` (the shipped timeouts: the bridge's ``receive_timeout``
20 ms, the controller's ``stale_timeout`` 10 ms, the supervisor's
``sensor_timeout`` 100 ms, ``restart_backoff`` 0.5 s). Observers outside it: a
client on the hub (every command frame of the bridge, every encoder frame of the
device, stamped on arrival) and a node reading ``engagement_status``. Times are
this process's CLOCK_MONOTONIC from the SIGKILL (sent while a LAUNCH drives the
motor, 1 s into the approach):

* emulator kill: to the first 0 V command frame (the controller's stale-sensor
  0 V, still enabled), to the first disabled frame (the bridge's FAULT), to FAULT
  on engagement_status, and its reason; then the recovery: a new emulator's first
  frame, deactivate / activate (the first enabled frame after it), RESET;
* hub kill: to FAULT on engagement_status and its reason, to the emulator's log
  line of the lost bus (its own time stamp); the hub is started again on the same
  port after ``--hub-down`` s, and from its "listening" line to the emulator's and
  the bridge's first frames on it (both reconnect with back-off), then the same
  recovery.
"""

import argparse
import json
import os
from pathlib import Path
import random
import re
import signal
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / 'bench'))

from can_fault_rig import GraphWatch, HubWatch, Rig, wait_for  # noqa: E402
from clutch_actuator.can.bus import load_protocol  # noqa: E402
import yaml  # noqa: E402

LAUNCH, RESET = 1, 3
APPROACH, ENGAGED, FAULT = 1, 3, 6
STATE_NAMES = {0: 'DISENGAGED', 1: 'APPROACH', 2: 'SLIPPING', 3: 'ENGAGED', 4: 'RELEASING',
               5: 'HOLDING', 6: 'FAULT'}
SUMMARY = {
    'emulator': ('kill_to_0v_frame_ms', 'kill_to_disabled_frame_ms', 'kill_to_fault_status_ms',
                 'restart_to_first_frame_ms', 'activate_to_enabled_frame_ms'),
    'hub': ('kill_to_fault_status_ms', 'kill_to_emulator_lost_log_ms',
            'hub_up_to_emulator_frame_ms', 'hub_up_to_bridge_frame_ms',
            'activate_to_enabled_frame_ms'),
}
DRIVEN_FOR = 1.0
WAIT = 30.0
LOG_STAMP = re.compile(r'^\[\w+\] \[(\d+\.\d+)\] \[[^\]]+\]: (.*)$')


def shipped_timeouts():
    """Return the timeouts the figures are compared with, from the shipped params file."""
    doc = yaml.safe_load((ROOT / 'config' / 'clutch_actuator.yaml').read_text())

    def block(name):
        return doc[f'/**/{name}']['ros__parameters']
    return {'receive_timeout': block('can_bridge')['receive_timeout'],
            'stale_timeout': block('controller')['controller']['stale_timeout'],
            'sensor_timeout': block('supervisor')['supervisor']['sensor_timeout'],
            'restart_backoff': block('can_bridge')['restart_backoff'],
            'emulator_restart_backoff': block('amplifier_emulator')['restart_backoff']}


def ms(value):
    """Return ``value`` [s] in ms, rounded, or None."""
    return None if value is None else round(1e3 * value, 1)


class Run:
    """One run: the rig up, the kills, the figures."""

    def __init__(self, context, workdir):
        """Start hub, emulator (its frames first), graph; wait until the bridge is enabled."""
        self.rig = Rig(workdir)
        self.hub = self.watch = None
        self.spurious = []          # FAULTs before a kill, their reasons
        self.rig.start_hub()
        self.hub = HubWatch(load_protocol(''), self.rig.port)
        self.rig.start_emulator()
        self._need(lambda: self.hub.encoders_after(0.0), "the emulator's frames")
        self.rig.start_graph()
        self.watch = GraphWatch(context)
        self._need(self.watch.ready, 'the supervisor')
        self._need(lambda: any(c.enable for c in self.hub.commands_after(0.0)),
                   "the bridge's enabled frames")

    def _need(self, condition, what, timeout=90.0):
        value = wait_for(condition, timeout, fail_if=self._problem)
        if not value:
            raise RuntimeError(f'no {what} within {timeout} s\n{self.rig.logs()}')
        return value

    def _problem(self):
        exited = self.rig.exited()
        return f'exited: {exited}\n{self.rig.logs()}' if exited else ''

    def drive(self):
        """
        LAUNCH; return the state once the motor is driven (1 s into the approach).

        A FAULT meanwhile (the shipped timeouts on a loaded machine) is noted in
        :attr:`spurious` and cleared as a user would (the bridge's: deactivate /
        activate; then RESET), and the LAUNCH is tried again, three times at most
        (then None: this kill is skipped).
        """
        for _ in range(3):
            latest = self.watch.latest()
            if latest.state == FAULT:
                self.spurious.append(latest.detail)
                if '/can_bridge: ' in latest.detail:
                    self.watch.lifecycle('deactivate')
                    self.watch.lifecycle('activate')
                t = self.watch.send(RESET)
                self._need(lambda: self.watch.first_after(t, lambda s: s.state != FAULT),
                           'answer to RESET', WAIT)
            t = self.watch.send(LAUNCH)
            approach = self._need(lambda: self.watch.first_after(
                t, lambda s: s.state in (APPROACH, FAULT)), 'APPROACH', WAIT)
            if approach.state == FAULT:
                continue
            driven = wait_for(lambda: self.watch.latest().state == FAULT or any(
                c.enable and c.voltage != 0.0
                for c in self.hub.commands_after(approach.t + DRIVEN_FOR)), WAIT)
            if driven and self.watch.latest().state != FAULT:
                return STATE_NAMES.get(self.watch.latest().state)
        return None

    def recover(self, out):
        """Deactivate / activate the bridge (the first enabled frame after it), RESET."""
        t = time.monotonic()
        out['deactivate_ok'] = self.watch.lifecycle('deactivate')
        t_act = time.monotonic()
        out['activate_ok'] = self.watch.lifecycle('activate')
        enabled = wait_for(lambda: next((c for c in self.hub.commands_after(t_act) if c.enable),
                                        None), WAIT)
        out['deactivate_activate_ms'] = ms(t_act - t)
        out['activate_to_enabled_frame_ms'] = ms(enabled.t - t_act) if enabled else None
        t = self.watch.send(RESET)
        out['reset_ok'] = bool(wait_for(lambda: self.watch.first_after(
            t, lambda s: s.state != FAULT), WAIT))

    def _fault(self, t_kill):
        fault = wait_for(lambda: self.watch.first_after(t_kill, lambda s: s.state == FAULT),
                         WAIT)
        return (ms(fault.t - t_kill), fault.detail) if fault else (None, None)

    def kill_emulator(self):
        """SIGKILL the emulator while driving; time 0 V, disabled, FAULT; restart, recover."""
        state = self.drive()
        if state is None:
            return {'case': 'emulator', 'skipped': 'no driven LAUNCH in three tries'}
        last_encoder = self.hub.encoders_after(0.0)[-1]
        t_kill = self.rig.kill('amplifier_emulator')
        wait_for(lambda: self.watch.first_after(t_kill, lambda s: s.state == FAULT) and
                 any(not c.enable for c in self.hub.commands_after(t_kill)), WAIT)
        frames = self.hub.commands_after(t_kill)
        zero = next((c for c in frames if c.voltage == 0.0), None)
        off = next((c for c in frames if not c.enable), None)
        fault_ms, detail = self._fault(t_kill)
        out = {'case': 'emulator', 'state_at_kill': state,
               'last_encoder_before_kill_ms': ms(t_kill - last_encoder),
               'kill_to_0v_frame_ms': ms(zero.t - t_kill) if zero else None,
               'kill_to_disabled_frame_ms': ms(off.t - t_kill) if off else None,
               'kill_to_fault_status_ms': fault_ms, 'fault_detail': detail,
               'names_the_bridge': bool(detail) and detail.startswith(
                   'FAULT EXTERNAL: /clutch/can_bridge: ')}
        t_start = time.monotonic()
        self.rig.start_emulator()
        first = self._need(lambda: self.hub.encoders_after(t_start), 'restarted emulator')
        out['restart_to_first_frame_ms'] = ms(first[0] - t_start)
        self.recover(out)
        return out

    def kill_hub(self, down):
        """SIGKILL the hub while driving; FAULT, both sides' reconnect after ``down`` s."""
        state = self.drive()
        if state is None:
            return {'case': 'hub', 'skipped': 'no driven LAUNCH in three tries'}
        emulator = self.rig.procs['amplifier_emulator']
        t_kill_wall = time.time()
        t_kill = self.rig.kill('can_hub')
        fault_ms, detail = self._fault(t_kill)
        time.sleep(max(0.0, t_kill + down - time.monotonic()))
        t_start = time.monotonic()
        self.rig.start_hub()
        t_up = time.monotonic()        # its "listening" line was read
        encoder = self._need(lambda: self.hub.encoders_after(t_up), 'emulator on the new hub')
        command = self._need(lambda: self.hub.commands_after(t_up), 'bridge on the new hub')
        lost = next((float(m.group(1)) for m in map(LOG_STAMP.match,
                                                    emulator.output().splitlines())
                     if m and float(m.group(1)) >= t_kill_wall and
                     'reopening the bus in' in m.group(2)), None)
        out = {'case': 'hub', 'state_at_kill': state, 'hub_down_s': down,
               'kill_to_fault_status_ms': fault_ms, 'fault_detail': detail,
               'names_the_bridge': bool(detail) and detail.startswith(
                   'FAULT EXTERNAL: /clutch/can_bridge: socketcand '),
               'kill_to_emulator_lost_log_ms': ms(lost - t_kill_wall) if lost else None,
               'hub_start_to_listening_ms': ms(t_up - t_start),
               'hub_up_to_emulator_frame_ms': ms(encoder[0] - t_up),
               'hub_up_to_bridge_frame_ms': ms(command[0].t - t_up),
               'bridge_frames_disabled_before_activate': all(
                   not c.enable for c in self.hub.commands_after(t_up))}
        self.recover(out)
        return out

    def close(self):
        """End the observers and the processes; return their exit codes."""
        if self.watch is not None:
            self.watch.close()
        if self.hub is not None:
            self.hub.close()
        return self.rig.stop()


def print_result(r, timeouts):
    """Print one kill's figures."""
    rt = 1e3 * timeouts['receive_timeout']
    if 'skipped' in r:
        print(f'{r["case"]} kill skipped: {r["skipped"]}')
        return
    if r['case'] == 'emulator':
        print(f'emulator SIGKILL in {r["state_at_kill"]} '
              f'({r["last_encoder_before_kill_ms"]} ms after its last encoder frame):')
        print(f'  kill -> 0 V command frame (controller, stale {1e3 * timeouts["stale_timeout"]:g}'
              f' ms)   {r["kill_to_0v_frame_ms"]} ms')
        print(f'  kill -> disabled 0 V frame (bridge FAULT, 2 x receive_timeout = {2 * rt:g} ms)'
              f'   {r["kill_to_disabled_frame_ms"]} ms')
        print(f'  kill -> FAULT on engagement_status   {r["kill_to_fault_status_ms"]} ms: '
              f'{r["fault_detail"]}')
        print(f'  the reason names the bridge: {r["names_the_bridge"]}')
        print(f'  restarted emulator -> its first frame   {r["restart_to_first_frame_ms"]} ms')
    else:
        print(f'hub SIGKILL in {r["state_at_kill"]}, down {r["hub_down_s"]:g} s:')
        print(f'  kill -> FAULT on engagement_status   {r["kill_to_fault_status_ms"]} ms: '
              f'{r["fault_detail"]}')
        print(f'  kill -> emulator logs the lost bus (its stamp)   '
              f'{r["kill_to_emulator_lost_log_ms"]} ms')
        print(f'  hub start -> listening   {r["hub_start_to_listening_ms"]} ms')
        print(f'  hub listening -> emulator frame / bridge frame   '
              f'{r["hub_up_to_emulator_frame_ms"]} / {r["hub_up_to_bridge_frame_ms"]} ms '
              f'(back-off from {timeouts["restart_backoff"]:g} s, doubled per failed try); '
              f'bridge frames disabled until activate: '
              f'{r["bridge_frames_disabled_before_activate"]}')
    print(f'  deactivate + activate   {r["deactivate_activate_ms"]} ms (ok: '
          f'{r["deactivate_ok"] and r["activate_ok"]}); activate -> enabled frame   '
          f'{r["activate_to_enabled_frame_ms"]} ms; RESET cleared the FAULT: {r["reset_ok"]}')


def _stop(signum, frame):
    """SIGTERM: unwind as Ctrl-C does, so that every process of the rig is ended."""
    raise KeyboardInterrupt(f'signal {signum}')


def print_summary(results):
    """Print min / median / max of each figure over the kills of each case, and the reasons."""
    import statistics
    for case, keys in SUMMARY.items():
        rows = [r for r in results if r['case'] == case and 'skipped' not in r]
        if len(rows) < 2:
            continue
        print(f'{case} kills: {len(rows)}; the FAULT named the bridge in '
              f'{sum(r["names_the_bridge"] for r in rows)}')
        for key in keys:
            values = [r[key] for r in rows if r[key] is not None]
            if values:
                print(f'  {key}: min {min(values)} / median {statistics.median(values)} / '
                      f'max {max(values)} ms ({len(values)} of {len(rows)})')


def build_parser():
    """Return the command-line parser."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0].strip())
    parser.add_argument('--case', choices=('both', 'emulator', 'hub'), default='both')
    parser.add_argument('--kills', type=int, default=1, help='kills per case (default 1)')
    parser.add_argument('--hub-down', type=float, default=1.0, metavar='S',
                        help='the hub is started again this long after its kill (default 1)')
    parser.add_argument('--json', metavar='FILE', help='also write the figures as JSON')
    parser.add_argument('--domain-id', type=int, default=None,
                        help='ROS_DOMAIN_ID of every process (default: $ROS_DOMAIN_ID, '
                        'else a random one in 150-229)')
    return parser


def main(argv=None):
    """Run the kills; print the figures."""
    opts = build_parser().parse_args(argv)
    domain = opts.domain_id if opts.domain_id is not None else \
        int(os.environ.get('ROS_DOMAIN_ID') or random.randint(150, 229))
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    import rclpy
    from rclpy.context import Context
    timeouts = shipped_timeouts()
    print(f'bench_can_faults: ROS_DOMAIN_ID {domain}, load {os.getloadavg()[0]:.1f} on '
          f'{os.cpu_count()} cores; shipped timeouts: receive {timeouts["receive_timeout"]} s, '
          f'stale {timeouts["stale_timeout"]} s, sensor {timeouts["sensor_timeout"]} s, '
          f'restart_backoff {timeouts["restart_backoff"]} s', flush=True)
    context = Context()
    rclpy.init(context=context)
    results, run, codes, spurious = [], None, None, []
    started = time.monotonic()
    signal.signal(signal.SIGTERM, _stop)
    try:
        with tempfile.TemporaryDirectory(prefix='bench_can_faults_') as workdir:
            run = Run(context, workdir)
            print(f'rig up in {time.monotonic() - started:.1f} s', flush=True)
            for _ in range(opts.kills):
                if opts.case in ('both', 'emulator'):
                    results.append(run.kill_emulator())
                    print_result(results[-1], timeouts)
                if opts.case in ('both', 'hub'):
                    results.append(run.kill_hub(opts.hub_down))
                    print_result(results[-1], timeouts)
            spurious = run.spurious
            codes = run.close()
            run = None
    finally:
        if run is not None:
            run.close()
        rclpy.try_shutdown(context=context)
    print_summary(results)
    print(f'FAULTs before a kill (cleared, LAUNCH again): {len(spurious)}'
          + ''.join(f'\n  {detail}' for detail in spurious))
    print(f'exit codes {codes}; {time.monotonic() - started:.1f} s in all')
    if opts.json:
        Path(opts.json).write_text(json.dumps({'timeouts': timeouts, 'results': results,
                                               'spurious_faults': spurious,
                                               'exit_codes': codes}, indent=2))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())

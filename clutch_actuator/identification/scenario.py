# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The identification tests through the node graph: the actuator driven open loop.

:class:`IdentificationRun` composes the actuator side of the graph
(:func:`clutch_actuator.nodes.bringup.actuator_nodes`: ``plant_sim``, or
``can_bridge`` with ``amplifier_emulator`` on a virtual bus of the run's own
or the bridge alone on socketcand or socketcan) with
:class:`~clutch_actuator.nodes.identification.ExcitationDriver`, which stands
where the controller stands and plays the program under the safety limits of
:mod:`clutch_actuator.identification.safety`, and optionally the recorder.

* :func:`run_identification` runs it in lockstep time (by default): the run
  is deterministic and on ``plant_sim`` gives the same arrays as stepping
  :class:`~clutch_actuator.core.plant.ClutchPlant` with the same voltages;
  over CAN the same within the frames' resolution (0.025 V per command, 0.01 A
  per current reading). ``demo`` and the tests use it.
* :func:`run_on_command_line` is the ``identification`` executable's run, in
  real time unless the parameters say ``lockstep``: SIGINT and SIGTERM stop the
  program with 0 V, and the exit code says how it ended.

The way out is the same in both: the driver's 0 V, the actuator's
``on_shutdown`` (the CAN bridge sends 0 V with enable = 0 and closes its bus),
the last messages flushed into the bag, and the run's result (outcome, the
stop's reason, position range, peak current, the limits) written into the
bag's ``run_info.yaml`` under ``identification``, with ``model.yaml``, the
model parameters the run used (all params files merged), for ``identify
--params``.
"""

from pathlib import Path
import sys
import time
import uuid

from clutch_actuator.core.config import default_config_path, load_model_params, to_yaml
from clutch_actuator.identification.excitation import (
    Excitation, free_motion_range, motor_bench_params, Rest)
from clutch_actuator.identification.fit import IdentificationError, SETUPS
from clutch_actuator.nodes.bringup import actuator_nodes, DEFAULT_NAMESPACE
from clutch_actuator.nodes.common import make_executor, spin_until_complete
from clutch_actuator.nodes.identification import (  # noqa: F401 (re-exported)
    ExcitationDriver, EXIT_STOPPED, EXIT_USAGE, NODE_NAME)
import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter
from rclpy.task import Future

#: ``model.yaml`` in a bag: the model parameters the run used, as a params file.
MODEL_FILE = 'model.yaml'
#: The amplifier's command watchdog [s] (the emulator's ``command_timeout``): a stall
#: of the driving process longer than this may have cut the voltage.
AMPLIFIER_WATCHDOG = 0.02


def _changed(base, other, prefix=''):
    """Return the dotted names and values where ``other`` differs from ``base``."""
    from clutch_actuator.core.params import to_dict
    a, b = to_dict(base), to_dict(other)
    out = {}

    def walk(x, y, pre):
        for key, value in y.items():
            if isinstance(value, dict):
                walk(x[key], value, pre + key + '.')
            elif x[key] != value:
                out[pre + key] = value
    walk(a, b, prefix)
    return out


def bench_overrides(params):
    """Return the ``model.*`` Parameters that make ``params`` the motor-alone bench."""
    return [Parameter('model.' + name, value=value)
            for name, value in _changed(params, motor_bench_params(params)).items()]


def actuator_overrides(backend, lockstep, listeners, can_transport=None, model=(),
                       force=True):
    """
    Return ``(overrides, can_transport)`` for :func:`bringup.actuator_nodes` in a run.

    :param backend: 'sim' or 'can'
    :param lockstep: the run is in lockstep
    :param listeners: joint_states subscribers the actuator waits for in lockstep
    :param can_transport: None, 'virtual' or 'socketcand' (None in lockstep: 'virtual',
        the emulator must step with the run)
    :param model: ``model.*`` Parameters for the simulated plant only (``plant_sim``,
        ``amplifier_emulator``; a real amplifier is what it is)
    :param force: set ``lockstep`` on the nodes (False: the params already say it)
    """
    from clutch_actuator.scenarios import LOCKSTEP_CAN_POLL_PERIOD
    forced = [Parameter('lockstep', value=bool(lockstep))] if force else []
    gate = [Parameter('lockstep_min_subscribers', value=listeners)] if lockstep else []
    if backend == 'sim':
        return {'plant_sim': forced + gate + list(model)}, None
    if can_transport is None and lockstep:
        can_transport = 'virtual'
    poll = [Parameter('can.poll_period', value=LOCKSTEP_CAN_POLL_PERIOD)] if lockstep else []
    bridge = forced + gate + poll
    emulator = forced + poll + list(model)
    if can_transport == 'virtual':
        # A bus of the run's own: nothing else in this process meets it.
        bus = [Parameter('can.interface', value='virtual'),
               Parameter('can.channel', value=f'identification-{uuid.uuid4().hex}')]
        bridge, emulator = bridge + bus, emulator + bus
    return {'can_bridge': bridge, 'amplifier_emulator': emulator}, can_transport


class IdentificationRun:
    """The nodes of one identification run on a context, their executor and the way out."""

    def __init__(self, context, setup='actuator', seed=0, duration=None, excitation=None,
                 namespace=DEFAULT_NAMESPACE, backend='sim', can_transport=None, lockstep=True,
                 bag=None, params_files=None, cli_args=None, parameter_overrides=None,
                 progress=None, run_info=None):
        """
        Create the nodes (driver, actuator, recorder) and their executor.

        :param context: an initialised rclpy Context (its arguments reach every node)
        :param setup: ``actuator`` or ``motor``
        :param seed: seed of the PRBS of the default programs
        :param duration: seconds of the program to play (None: all of it)
        :param excitation: the program (None: the default one of ``setup``)
        :param namespace: namespace of the nodes
        :param backend: 'sim' or 'can' (:func:`bringup.actuator_nodes`)
        :param can_transport: None, 'virtual' or 'socketcand'
        :param lockstep: True or False forces the mode on every node; None: the params
        :param bag: record into this bag folder (None: no recorder)
        :param params_files: the run's params files, stored with the bag
        :param cli_args: ROS arguments for every node (a context of the caller's)
        :param parameter_overrides: node name -> list of Parameters, added last
        :param progress: ``callable(text)`` for the driver's progress lines
        :param run_info: extra entries for the bag's run_info.yaml
        :raises ParameterError, ConfigError, RecordingError, ValueError: bad input
        """
        if setup not in SETUPS:
            raise IdentificationError(f'setup {setup!r}: expected one of {", ".join(SETUPS)}')
        self.context = context
        self.nodes, self.executor = [], None
        self.recorder = None
        self.bag = bag
        extra = dict(parameter_overrides or {})
        kwargs = {'context': context}
        if cli_args is not None:
            kwargs['cli_args'] = cli_args
        recording = bag is not None
        forced = [] if lockstep is None else [Parameter('lockstep', value=bool(lockstep))]
        try:
            self.driver = ExcitationDriver(
                excitation, duration, namespace=namespace, setup=setup, seed=seed,
                wait_for={'joint_states': 1 + recording, 'motor_voltage': 1 + recording,
                          'controller_state': int(recording)},
                progress=progress, parameter_overrides=forced + extra.get(NODE_NAME, []),
                **kwargs)
            self.nodes.append(self.driver)
            self.lockstep = self.driver.lockstep
            self.params = self.driver.params
            model = bench_overrides(self.params) if setup == 'motor' else []
            overrides, self.can_transport = actuator_overrides(
                backend, self.lockstep, 1 + recording, can_transport, model,
                force=lockstep is not None)
            for name, more in extra.items():
                if name != NODE_NAME:
                    overrides[name] = overrides.get(name, []) + list(more)
            self.actuator = actuator_nodes(context, backend, namespace, overrides,
                                           self.can_transport,
                                           **{k: v for k, v in kwargs.items() if k != 'context'})
            self.nodes.extend(self.actuator)
            if recording:
                from clutch_actuator.nodes.recorder import RecorderNode
                info = {'identification': {'setup': setup, 'seed': seed, 'backend': backend}}
                info.update(run_info or {})
                self.recorder = RecorderNode(
                    str(bag), namespace=namespace, params_file=params_files or None,
                    run_info=info, parameter_overrides=[
                        Parameter('use_sim_time', value=self.lockstep)], **kwargs)
                self.nodes.append(self.recorder)
                self.recorder.bag.write_file(MODEL_FILE, model_params_file(self.params))
            self.executor = make_executor(context)
            for node in self.nodes:
                self.executor.add_node(node)
        except BaseException:
            self._destroy()
            raise

    def spin(self, future=None, timeout=None):
        """
        Spin until ``future`` (default: the driver's end) is done or ``timeout`` s passed.

        :return: True if it is done
        """
        future = self.driver.finished if future is None else future
        return spin_until_complete(self.executor, self.context, future, timeout_sec=timeout)

    def close(self, flush=0.1):
        """
        Leave the actuator at 0 V, flush the last messages, write the result, destroy.

        :param flush: seconds of spinning for the last messages to reach the bag
        :return: the driver's result dict
        """
        result = self.driver.result()
        try:
            if self.executor is not None and self.context.ok():
                for node in self.nodes:         # driver, then the actuator
                    hook = getattr(node, 'on_shutdown', None)
                    if callable(hook):
                        hook()
                for node in self.nodes:
                    for timer in list(node.timers):
                        timer.cancel()
                spin_until_complete(self.executor, self.context, Future(), timeout_sec=flush,
                                    idle_period=0.01)
            if self.recorder is not None:
                self.recorder.update_run_info({'identification': {
                    **self.recorder.bag.run_info.get('identification', {}), **result}})
        finally:
            self._destroy()
        return result

    def _destroy(self):
        if self.executor is not None:
            self.executor.shutdown()
            self.executor = None
        for node in self.nodes:
            node.destroy_node()         # the recorder closes its bag here
        self.nodes = []


def model_params_file(params):
    """Return ``params`` as a params file (``/**: ros__parameters: model:``)."""
    return ('# The model parameters of an identification run (all params files merged);\n'
            '# identify --params reads them.\n'
            '/**:\n  ros__parameters:\n    model:\n' + to_yaml(params, indent=6))


def run_identification(params_file=None, duration=None, excitation=None, setup='actuator',
                       seed=0, namespace=DEFAULT_NAMESPACE, context=None, wall_timeout=300.0,
                       domain_id=None, bag=None, backend='sim', can_transport=None,
                       lockstep=True, parameter_overrides=None):
    """
    Run an identification program through the actuator (lockstep by default); return the arrays.

    :param params_file: ROS params file of the nodes (None: the packaged config)
    :param duration: seconds of the program to run (default: all of it)
    :param excitation: the program (default: :func:`identification_sequence` of the
        file's parameters for ``setup='actuator'``, :func:`motor_bench_sequence`
        for ``setup='motor'``)
    :param setup: ``actuator`` (the plant as configured) or ``motor`` (the motor
        uncoupled from the screw, :func:`motor_bench_params`)
    :param seed: seed of the PRBS of the default programs
    :param namespace: namespace of the nodes
    :param context: an initialised rclpy Context to use (default: one of the run's own)
    :param wall_timeout: give up after this many wall seconds
    :param domain_id: ROS domain of the run's own context (None: ROS_DOMAIN_ID)
    :param bag: if given, also record the run into this bag folder (the recorder node)
    :param backend: 'sim' (``plant_sim``) or 'can' (``can_bridge``; in lockstep with
        ``amplifier_emulator`` on a virtual bus of the run's own unless
        ``can_transport`` is 'socketcand')
    :param can_transport: None, 'virtual' or 'socketcand', as for ``bringup``
    :param lockstep: run in lockstep (deterministic); False: real time
    :param parameter_overrides: node name -> list of Parameters (e.g. safety limits of
        ``identification_driver``)
    :return: dict of arrays ``t``, ``voltage`` (held from t[k] to t[k+1]), ``position``
        (encoder), ``velocity`` (differenced encoder), ``effort`` (k_t i_m), one
        entry per sample answered (after a stop: the hold at 0 V included), and
        ``setup``, ``stop`` (the Stop, or None when the program ran to its end) and
        ``result`` (the dict written into the bag's run_info.yaml)
    :raises IdentificationError: the run timed out or lost samples
    """
    if setup not in SETUPS:
        raise IdentificationError(f'setup {setup!r}: expected one of {", ".join(SETUPS)}')
    params_file = str(params_file or default_config_path())
    load_model_params(params_file)      # a bad file is one clear error before any node
    own = context is None
    if own:
        context = Context()
        rclpy.init(args=['--ros-args', '--params-file', params_file], context=context,
                   domain_id=domain_id)
        cli_args = None
    else:
        cli_args = ['--ros-args', '--params-file', params_file]
    try:
        run = IdentificationRun(context, setup, seed, duration, excitation, namespace, backend,
                                can_transport, lockstep, bag, params_file, cli_args,
                                parameter_overrides)
        driver = run.driver
        try:
            if not run.spin(timeout=wall_timeout):
                raise IdentificationError(
                    f'identification run: timed out after {wall_timeout:.0f} s at sample '
                    f'{driver.last_index + 1} of {driver.samples_needed}')
            out = driver.arrays()
        finally:
            result = run.close(flush=0.2 if bag is not None else 0.0)
    finally:
        if own:
            rclpy.try_shutdown(context=context)
    out.update(setup=setup, stop=driver.stop, result=result)
    return out


# --- the executable's run ---------------------------------------------------------

def _describe_actuator(run, backend):
    if backend == 'sim':
        return 'plant_sim'
    bridge = run.actuator[0]
    value = {name: bridge.get_parameter(name).value
             for name in ('can.interface', 'can.channel', 'can.host', 'can.port')}
    where = f'{value["can.interface"]} {value["can.channel"]}'
    if value['can.interface'] == 'socketcand':
        where += f' at {value["can.host"]}:{value["can.port"]}'
    if len(run.actuator) > 1:
        where += ', amplifier_emulator in this process'
    return f'can_bridge on {where}'


def _expected(run):
    """Return the program's motor range and peak current on the run's model, or None."""
    driver = run.driver
    params = motor_bench_params(run.params) if driver.setup == 'motor' else run.params
    try:
        span = free_motion_range(driver.excitation, params)
    except Exception:   # a custom program without duration: nothing to predict
        return None
    start = params.simulation.initial_motor_position
    if driver.limits.relative:
        span = dict(span, min=span['min'] - start, max=span['max'] - start)
    return span


def _next_command(bag, setup):
    model = bag / MODEL_FILE
    if setup == 'actuator':
        return (f'ros2 run clutch_actuator identify {bag} --motor MOTOR_BAG --params {model} '
                '--out identified.yaml\n      (MOTOR_BAG: a run with --setup motor, the motor '
                "uncoupled; without --motor identify lumps the motor's friction with the "
                "worm shaft's)")
    return (f'ros2 run clutch_actuator identify ACTUATOR_BAG --motor {bag} --params {model} '
            '--out identified.yaml\n      (ACTUATOR_BAG: a run with --setup actuator)')


def run_on_command_line(argv, setup='actuator', seed=0, duration=None, bag=None,
                        namespace=DEFAULT_NAMESPACE, backend='sim', can_transport=None,
                        prog='identification', out=None, check=None):
    """
    Run one identification program as the ``identification`` executable does.

    :param argv: the full command line (its ROS arguments reach every node)
    :param setup: ``actuator`` or ``motor``
    :param seed: seed of the PRBS
    :param duration: seconds of the program to play (None: all of it)
    :param bag: bag folder (None: ``out/identification/<setup>/<timestamp>``)
    :param namespace: namespace of the nodes
    :param backend: 'sim' or 'can'
    :param can_transport: None, 'virtual' or 'socketcand'
    :param prog: program name for the messages
    :param out: stream for the progress lines (default: stdout)
    :param check: instead of the program, 0 V for this many seconds, then the first
        checks (encoder reading, sample rate, the actuator's /diagnostics from the bag)
    :return: 0 (the program ran to its end), 1 (stopped: a limit, a stale or missing
        actuator, an error; 0 V, bag kept), 2 (bad parameters; nothing moved), 130 / 143
        (stopped by SIGINT / SIGTERM; 0 V, bag kept)
    """
    from clutch_actuator.core.errors import ClutchActuatorError, ConfigError
    from clutch_actuator.nodes.common import init_rclpy, shutdown_timeout, StopSignals
    from clutch_actuator.nodes.recorder import default_bag_path, params_files_from_args
    from clutch_actuator.recording.bag import RecordingError
    from rclpy.exceptions import ParameterException
    from rclpy.signals import SignalHandlerOptions
    out = out or sys.stdout

    def say(text):
        print(text, file=out, flush=True)

    def error(text):
        print(f'{prog}: error: {" ".join(str(text).split())}', file=sys.stderr, flush=True)

    folder = 'check' if check is not None else setup
    bag = Path(bag) if bag is not None else default_bag_path(Path('out') / 'identification' /
                                                             folder)
    if bag.exists():
        error(f'bag folder {bag} exists already; choose another --bag')
        return EXIT_USAGE
    try:
        deadline = shutdown_timeout()
        context = init_rclpy(argv, context=Context(),
                             signal_handler_options=SignalHandlerOptions.NO)
    except (ConfigError, ValueError) as err:
        error(err)
        return EXIT_USAGE
    run = None
    signals = StopSignals(deadline=deadline, force_on_repeat=True, prog=prog,
                          before_exit=lambda: run is not None and run.driver.on_shutdown())
    signals.install()
    try:
        try:
            program = None if check is None else Excitation([Rest(check, name='check (0 V)')])
            run = IdentificationRun(
                context, setup, seed, duration, program, namespace, backend, can_transport,
                None, bag, params_files_from_args(argv) or None, progress=say,
                run_info={'command': ' '.join([prog] + list(argv[1:])),
                          'check': check is not None})
        except (ClutchActuatorError, ValueError, ParameterException, RecordingError) as err:
            error(err)
            return EXIT_USAGE
        driver = run.driver
        clock = 'lockstep (simulated time)' if run.lockstep else 'real time'
        what = f'check: 0 V for {check:g} s' if check is not None else \
            f'{setup} program, seed {seed}, {driver.duration:.2f} s'
        say(f'{prog}: {what}, {clock}, {_describe_actuator(run, backend)}, '
            f'namespace {namespace}')
        say(f'{prog}: safety ({setup}): {driver.limits.describe()}')
        span = _expected(run) if check is None else None
        if span is not None:
            lo, hi = driver.limits.position_min, driver.limits.position_max
            rel = ' from the start' if driver.limits.relative else ''
            say(f'{prog}: on the model the program moves the motor {span["min"]:.3f} to '
                f'{span["max"]:.3f} rad{rel}')
            if span['min'] < lo or span['max'] > hi:
                say(f'{prog}: warning: that leaves the safety window [{lo:g}, {hi:g}] rad: '
                    'the run will stop there (check the window, or the model)')
        say(f'{prog}: recording to {bag}')
        wake = Future()
        for future in (driver.finished, signals.future):
            future.add_done_callback(lambda _: wake.done() or wake.set_result(True))
        limit = driver.duration + driver.limits.start_timeout + 60.0
        started = time.monotonic()
        run.spin(wake, timeout=None if run.lockstep else limit)
        if not driver.finished.done():
            if signals.future.done():
                driver.request_stop('interrupted', f'interrupted by {signals.future.result()}')
            else:
                driver.request_stop('internal', f'the run did not end within {limit:.0f} s')
            run.spin(timeout=driver.cfg['stop_hold_time'] + 2.0)
        wall = time.monotonic() - started
        result = run.close()
    finally:
        if run is not None and run.nodes:
            run.close(flush=0.0)
        rclpy.try_shutdown(context=context)
        signals.close()
    remote = backend == 'can' and len(run.actuator) == 1
    if check is not None:
        return _report_check(say, prog, result, driver, bag, setup, wall, argv)
    return _report(say, prog, result, driver, bag, setup, wall, remote)


def actuator_diagnostics(bag, names=('can_bridge', 'plant_sim')):
    """
    Return the last /diagnostics status of the actuator in a bag, or None.

    :param bag: bag folder
    :param names: node names whose status counts (the status name starts with one)
    :return: ``(level, message, dict of values)``, level as OK / WARN / ERROR / STALE
    """
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import get_typestore, Stores
    last = None
    with AnyReader([Path(bag)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        conns = [c for c in reader.connections if c.topic == '/diagnostics']
        for conn, _, raw in reader.messages(connections=conns):
            for status in reader.deserialize(raw, conn.msgtype).status:
                if status.name.split(':')[0].strip() in names:
                    last = status
    if last is None:
        return None
    level = {0: 'OK', 1: 'WARN', 2: 'ERROR', 3: 'STALE'}.get(int(last.level), str(last.level))
    return level, last.message, {kv.key: kv.value for kv in last.values}


#: The values of the actuator's diagnostics a first check prints, when present.
CHECK_VALUES = ('interface', 'channel', 'bus', 'lifecycle', 'fault', 'enabled', 'voltage_v',
                'samples', 'rate.rx_encoder', 'rate.rx_amplifier_status', 'rate.tx_frames',
                'dropped', 'lost_frames', 'error_frames', 'rx_errors', 'tx_errors', 'timeouts',
                'command_timeouts', 'refused_samples', 'own_stalls', 'longest_own_stall_ms',
                'safe_state_entries', 'realtime.scheduling', 'realtime.kernel')


def _report_check(say, prog, result, driver, bag, setup, wall, argv):
    """Print what a first check found; return 0 when nothing stopped it."""
    import textwrap
    samples = result['samples']
    stop = driver.stop
    if samples:
        say(f'{prog}: check: {samples} joint_states samples in {wall:.1f} s wall time, '
            f'start-up included')
        lo, hi = result['position_min_rad'], result['position_max_rad']
        say(f'{prog}: check: the encoder reads {lo:.3f} to {hi:.3f} rad at 0 V; the '
            f'{setup} window is [{driver.limits.position_min:g}, '
            f'{driver.limits.position_max:g}] rad'
            + (' from the start' if driver.limits.relative else '')
            + (f'; peak current {result["peak_current_a"]:.2f} A'
               if result['peak_current_a'] is not None else ''))
    try:
        diag = actuator_diagnostics(bag)
    except Exception as err:  # the check's figures above stand; say why this one is missing
        diag = None
        say(f'{prog}: check: cannot read /diagnostics from {bag}: {type(err).__name__}: {err}')
    if diag is None:
        say(f'{prog}: check: no /diagnostics status of the actuator in the bag (it publishes '
            'one a second: check longer)')
    else:
        level, message, values = diag
        say(f"{prog}: check: the actuator's last diagnostics: {level}: {message}")
        shown = [f'{k}={values[k]}' for k in dict.fromkeys(CHECK_VALUES) if k in values]
        for line in textwrap.wrap(', '.join(shown), 92):
            say('    ' + line)
    say(f'bag: {bag}')
    if stop is not None:
        say(f'{prog}: check STOPPED: {stop.message}')
        return 130 if stop.limit == 'interrupted' else EXIT_STOPPED
    rest = list(argv[1:])
    for option in ('--check', '--bag'):
        if option in rest:
            i = rest.index(option)
            del rest[i:i + 2]
    say(f'next: ros2 run clutch_actuator identification {" ".join(rest)}'.rstrip()
        + '\n      (the same without --check plays the program; add --bag DIR to name its bag)')
    return 0


def _report(say, prog, result, driver, bag, setup, wall, remote=False):
    """Print how the run ended, where the bag is and the next command; return the code."""
    stall = result.get('longest_own_stall_s') or 0.0
    if remote and stall > AMPLIFIER_WATCHDOG:
        say(f'{prog}: warning: this process stalled for up to {stall * 1e3:.0f} ms '
            f'({result["own_stalls"]} times): beyond the amplifier\'s command watchdog '
            f'({AMPLIFIER_WATCHDOG * 1e3:.0f} ms) it may have given 0 V while the record says '
            "otherwise; check the bridge's diagnostics (FaultCommandTimeout) in the bag")
    span = ''
    if result['position_min_rad'] is not None:
        span = (f', motor position {result["position_min_rad"]:.3f} to '
                f'{result["position_max_rad"]:.3f} rad, peak current '
                f'{result["peak_current_a"]:.2f} A')
    samples = result['samples']
    stop = driver.stop
    if stop is None:
        say(f'{prog}: completed: {samples} samples ({samples * driver.dt:.3f} s of the '
            f'program){span}; {wall:.1f} s wall time')
    else:
        say(f'{prog}: STOPPED: {stop.message}; the motor got 0 V from then on '
            f'({samples} samples{span})')
    say(f'bag: {bag} (run_info.yaml: identification.outcome {result["outcome"]}'
        + (', identification.stop says why' if stop is not None else '') + ')')
    if stop is None:
        say('next: ' + _next_command(bag, setup))
        return 0
    if stop.limit == 'interrupted':
        return 143 if 'SIGTERM' in stop.message else 130
    say('next: fix the cause above, then run again (the bag of a stopped run is kept for '
        'the record; identify can read the part before the stop)')
    return EXIT_STOPPED


__all__ = ['IdentificationRun', 'MODEL_FILE', 'actuator_overrides', 'bench_overrides',
           'ExcitationDriver', 'run_identification', 'run_on_command_line']

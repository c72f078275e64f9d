# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
``identify``: plant parameters from recorded bags (Sec. V-B of the paper).

``ros2 run clutch_actuator identify BAG... [--motor BAG]... [--out FILE.yaml]``
reads rosbag2 bags (MCAP or sqlite3, through ``rosbags.highlevel.AnyReader``)
and fits the parameters with :mod:`clutch_actuator.identification.fit`:

* a bag whose encoder stays before the kiss point is a free-motion test of
  the actuator (``identification_sequence``); ``--motor BAG`` marks a test of
  the motor uncoupled from the screw (``motor_bench_sequence``). Used:
  ``joint_states`` (joint ``motor``: encoder position and velocity, header
  stamps) and the voltage of every sample, from ``controller_state`` (stamped
  with the sample it answers) when the bag has it, else from ``motor_voltage``
  (std_msgs/Float64, no stamp) held from its receive time, each command
  applying from the last ``joint_states`` received before it. The record starts
  at the first 50 ms without an encoder change (at rest). Sample times are the
  ``joint_states`` stamps, which must be one sample period apart, except for a
  bag the ``identification`` executable recorded in real time (its
  ``run_info.yaml`` says ``identification.clock: real time``): there the stamps
  are receive times that jitter, and sample k is at ``k * dt``, every sample
  counted, which holds when the bag lost none (a ``controller_state`` answer
  whose ``joint_states`` sample is missing is refused as a lost sample).
* a bag whose encoder passes the kiss point is an engagement test, for the
  clutch characteristic T_c(x_p) (Fig. 14): clutch torque and slip from
  ``drivetrain_state`` (torque transducer on the output shaft, shaft speeds),
  stroke from ``actuator_state`` when recorded, else from the encoder and the
  motor torque (:func:`~clutch_actuator.identification.fit.stroke_from_encoder`).

Known parameters and starting values come from ``--params`` (default: the
packaged config). The report lists every estimate with its 95 % confidence
half-width (a block sandwich over the residuals' correlation length with a
model-error term, :mod:`clutch_actuator.identification.uncertainty`; the
method and its settings are printed and written), whether the data determine
it, and which parameters are weakly identifiable and why; ``--json`` writes
all of it as JSON; ``--out`` writes a params file
(``/**: ros__parameters: model:``) with the identified values that the graph
loads (``--ros-args --params-file FILE``). Exit 0 on success, 2 on bad input
(unreadable bag, missing topic, too little or non-finite data).
"""

import argparse
import json
from pathlib import Path
import sys

from clutch_actuator.core.config import load_model_params
from clutch_actuator.core.errors import ClutchActuatorError
from clutch_actuator.nodes.cli import tool_text
import numpy as np
import yaml

#: A bag's encoder must stay this far before the kiss point to count as free motion [rad].
KISS_MARGIN = 0.1
#: Samples without an encoder change that make a start at rest.
REST_SAMPLES = 50


class BagReadError(ClutchActuatorError, ValueError):
    """A bag cannot be read or lacks what identification needs."""


def _topic(connections, name, namespace, path, required=True):
    """Return the one connection whose topic ends in ``name`` (inside ``namespace``)."""
    if namespace:
        wanted = '/' + namespace.strip('/') + '/' + name
        found = [c for c in connections if c.topic == wanted]
    else:
        found = [c for c in connections if c.topic == name or c.topic.endswith('/' + name)
                 or c.topic == '/' + name]
    topics = sorted({c.topic for c in found})
    if len(topics) > 1:
        raise BagReadError(f'{path}: several {name} topics ({", ".join(topics)}); choose one '
                           'with --namespace')
    if not found:
        if required:
            have = ', '.join(sorted({c.topic for c in connections})) or 'none'
            raise BagReadError(f'{path}: no {name} topic (topics: {have})')
        return None
    return found


def _stamp_ns(msg):
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def read_bag(path, namespace=None):
    """
    Read the topics identification uses from one bag.

    :param path: bag folder (or file) path
    :param namespace: namespace of the graph's topics (None: the only one found)
    :return: dict with ``joints`` (stamp_ns, log_ns, position, velocity, effort),
        ``voltage`` (``('state', stamp_ns, voltage)`` from controller_state or
        ``('command', log_ns, voltage)`` from motor_voltage), and optionally
        ``drive`` (stamp_ns, input_speed, output_speed, output_torque) and
        ``truth`` (stamp_ns, stroke)
    :raises BagReadError: unreadable bag, missing topic or message field
    """
    from rosbags.highlevel import AnyReader, AnyReaderError
    from rosbags.typesys import get_typestore, Stores
    path = Path(path)
    if not path.exists():
        raise BagReadError(f'{path}: no such bag')
    try:
        with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
            conns = reader.connections
            js = _topic(conns, 'joint_states', namespace, path)
            cs = _topic(conns, 'controller_state', namespace, path, required=False)
            mv = _topic(conns, 'motor_voltage', namespace, path, required=False)
            dr = _topic(conns, 'drivetrain_state', namespace, path, required=False)
            tr = _topic(conns, 'actuator_state', namespace, path, required=False)
            kinds = {}
            for group, kind in ((js, 'js'), (cs, 'cs'), (mv, 'mv'), (dr, 'dr'), (tr, 'tr')):
                for conn in group or ():
                    kinds[conn.topic] = kind
            wanted = [c for c in conns if c.topic in kinds]
            joints, states, commands, drive, truth = [], [], [], [], []
            for conn, log_ns, raw in reader.messages(connections=wanted):
                kind = kinds[conn.topic]
                msg = reader.deserialize(raw, conn.msgtype)
                if kind == 'js':
                    names = list(msg.name)
                    if 'motor' not in names:
                        continue
                    i = names.index('motor')
                    joints.append((_stamp_ns(msg), log_ns, _item(msg.position, i),
                                   _item(msg.velocity, i), _item(msg.effort, i)))
                elif kind == 'cs':
                    states.append((_stamp_ns(msg), float(msg.voltage)))
                elif kind == 'mv':
                    commands.append((log_ns, float(msg.data)))
                elif kind == 'dr':
                    names = list(msg.name)
                    try:
                        a, b = names.index('input_shaft'), names.index('output_shaft')
                    except ValueError:
                        continue
                    drive.append((_stamp_ns(msg), _item(msg.velocity, a),
                                  _item(msg.velocity, b), _item(msg.effort, b)))
                elif kind == 'tr':
                    truth.append((_stamp_ns(msg), float(msg.stroke)))
    except BagReadError:
        raise
    except AnyReaderError as err:
        raise BagReadError(f'{path}: cannot read the bag: {err}') from None
    except (OSError, KeyError, AttributeError, TypeError, ValueError) as err:
        raise BagReadError(f'{path}: cannot read the bag: {type(err).__name__}: {err}') \
            from None
    if not joints:
        raise BagReadError(f'{path}: joint_states has no sample of the joint "motor"')
    out = {'joints': _columns(joints), 'path': str(path)}
    if states:
        out['voltage'] = ('state',) + tuple(_columns(states))
    elif commands:
        out['voltage'] = ('command',) + tuple(_columns(commands))
    else:
        out['voltage'] = None
    if drive:
        out['drive'] = _columns(drive)
    if truth:
        out['truth'] = _columns(truth)
    return out


def _item(values, i):
    try:
        return float(values[i])
    except (IndexError, TypeError):
        return float('nan')


def _columns(rows):
    return [np.array(col) for col in zip(*rows)]


def recording_clock(path):
    """
    Return the clock an identification run recorded on ('lockstep', 'real time'), or None.

    Read from the bag's ``run_info.yaml`` (``identification.clock``), which the
    ``identification`` executable and ``demo`` write; None for any other bag.

    :param path: bag folder (or a file in it)
    """
    folder = Path(path)
    folder = folder if folder.is_dir() else folder.parent
    try:
        info = yaml.safe_load((folder / 'run_info.yaml').read_text(encoding='utf-8'))
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        return None
    entry = info.get('identification') if isinstance(info, dict) else None
    clock = entry.get('clock') if isinstance(entry, dict) else None
    return clock if clock in ('lockstep', 'real time') else None


def counted_times(stamp, data, sample_period):
    """
    Return the time of each sample of a real-time recording, counted: ``k * dt`` [s].

    :param stamp: the unique joint_states stamps [ns], sorted
    :param data: what :func:`read_bag` returned (its controller_state answers are checked)
    :param sample_period: dt [s]
    :raises BagReadError: an answer's sample is missing from joint_states (lost samples)
    """
    if data['voltage'] is not None and data['voltage'][0] == 'state':
        answered = np.unique(data['voltage'][1])
        inside = answered[(answered >= stamp[0]) & (answered <= stamp[-1])]
        lost = np.setdiff1d(inside, stamp)
        if lost.size:
            raise BagReadError(
                f'{data["path"]}: {lost.size} controller_state answers to joint_states samples '
                f'the bag lacks (the first {(lost[0] - stamp[0]) / 1e9:.3f} s after the first '
                'sample): samples were lost in recording, so counting them would shift the '
                'time base')
    return np.arange(stamp.size) * float(sample_period)


def _unique_by_stamp(stamp, *cols):
    """Keep the first message of every stamp (the plant resends an unanswered sample)."""
    order = np.argsort(stamp, kind='stable')
    stamp = stamp[order]
    keep = np.concatenate([[True], np.diff(stamp) != 0])
    return (stamp[keep],) + tuple(c[order][keep] for c in cols)


def sample_voltages(data):
    """
    Return the voltage of each joint_states sample (held until the next sample) [V].

    :param data: what :func:`read_bag` returned
    :raises BagReadError: no voltage topic
    """
    stamp, log, *_ = data['joints']
    if data['voltage'] is None:
        raise BagReadError(f'{data["path"]}: neither controller_state nor motor_voltage has '
                           'messages')
    kind, key, volts = data['voltage']
    out = np.zeros(stamp.size)
    if kind == 'state':
        answers = dict(zip(key.tolist(), volts.tolist()))
        last = 0.0
        for k, s in enumerate(stamp.tolist()):
            last = answers.get(s, last)
            out[k] = last
        return out
    order = np.argsort(key, kind='stable')
    key, volts = key[order], volts[order]
    # Sample k's command is the last one received before sample k+1 arrived.
    nxt = np.append(log[1:], np.iinfo(np.int64).max)
    idx = np.searchsorted(key, nxt, side='left') - 1
    out = np.where(idx >= 0, volts[np.maximum(idx, 0)], 0.0)
    return out


def start_at_rest(position, samples=REST_SAMPLES, name='record'):
    """
    Return the first sample of the first stretch of ``samples`` without an encoder change.

    :param position: encoder positions
    :param samples: length of the stretch
    :param name: label for the error message
    :raises BagReadError: the encoder never stands still that long
    """
    change = np.diff(position) != 0.0
    run = 0        # encoder steps without a change, ending at sample k
    for k in range(1, position.size):
        run = 0 if change[k - 1] else run + 1
        if run >= samples - 1:
            return k - run
    raise BagReadError(f'{name}: the encoder never stands still for {samples} samples, so '
                       'the record has no start at rest')


def records_from_bag(path, params, setup=None, namespace=None):
    """
    Turn one bag into a free-motion :class:`Record` or an :class:`EngagementRecord`.

    :param path: bag path
    :param params: :class:`ModelParams` (sample period, kinematics)
    :param setup: ``motor`` for a motor-alone test, None to decide from the data
    :param namespace: namespace of the topics
    :return: (kind, record) with kind ``free`` or ``engagement``
    """
    from clutch_actuator.identification.fit import make_engagement, make_record, \
        stroke_error_from_encoder, stroke_from_encoder
    data = read_bag(path, namespace)
    stamp, log, pos, vel, eff = data['joints']
    stamp, log, pos, vel, eff = _unique_by_stamp(stamp, log, pos, vel, eff)
    data['joints'] = (stamp, log, pos, vel, eff)
    finite = np.isfinite(pos)
    if not np.all(finite):
        k = int(np.flatnonzero(~finite)[0])
        raise BagReadError(f'{path}: joint_states position is {pos[k]!r} at sample {k}')
    name = Path(path).name
    lower = params.plate.lower_stop * params.kinematics.conversion_ratio
    if setup is None and np.min(pos) < lower - KISS_MARGIN:
        raise BagReadError(f'{path}: the encoder reads {np.min(pos):.2f} rad, beyond the '
                           f'released end stop of the actuator ({lower:.2f} rad): a test of '
                           'the motor alone? Give it with --motor')
    if setup == 'motor' or np.max(pos) < -KISS_MARGIN:
        volts = sample_voltages(data)
        k0 = start_at_rest(pos, name=str(path))
        if recording_clock(path) == 'real time':
            t = counted_times(stamp[k0:], data, params.sensors.sample_period)
        else:
            t = (stamp[k0:] - stamp[k0]) / 1e9
        return 'free', make_record(t, volts[k0:], pos[k0:], setup or 'actuator', name,
                                   params.sensors.sample_period)
    if 'drive' not in data:
        raise BagReadError(f'{path}: the encoder passes the kiss point (engagement test) but '
                           'the bag has no drivetrain_state for the clutch torque')
    d_stamp, w_in, w_out, torque = _unique_by_stamp(*data['drive'])
    common, i_js, i_dr = np.intersect1d(stamp, d_stamp, return_indices=True)
    if common.size == 0:
        raise BagReadError(f'{path}: no drivetrain_state sample has the stamp of a '
                           'joint_states sample')
    if 'truth' in data:
        t_stamp, stroke_all = _unique_by_stamp(*data['truth'])
        common2, j, k = np.intersect1d(common, t_stamp, return_indices=True)
        stroke = stroke_all[k]
        i_dr = i_dr[j]
        error = 0.0
    else:
        stroke = stroke_from_encoder(pos[i_js], eff[i_js], params)
        error = stroke_error_from_encoder(params)
    return 'engagement', make_engagement(stroke, torque[i_dr], w_in[i_dr] - w_out[i_dr],
                                         name, output_speed=w_out[i_dr], stroke_error=error)


def main(args=None):
    """Identify from bags; return the exit code."""
    argv = sys.argv[1:] if args is None else list(args)
    parser = argparse.ArgumentParser(
        allow_abbrev=False, prog='identify', description=__doc__.splitlines()[1],
        epilog=tool_text('--params'),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('bags', nargs='*', metavar='BAG',
                        help='actuator bags: free-motion tests and engagement tests')
    parser.add_argument('--motor', action='append', default=[], metavar='BAG',
                        help='a bag of the motor alone, uncoupled from the screw (repeatable)')
    parser.add_argument('--out', metavar='FILE.yaml',
                        help='write the identified parameters as a params file')
    parser.add_argument('--json', metavar='FILE.json',
                        help='write every estimate with its 95 %% interval, status and the '
                             'interval method with its settings as JSON')
    parser.add_argument('--params', metavar='FILE',
                        help='known parameters and starting values (default: the packaged '
                             'config)')
    parser.add_argument('--namespace', help='namespace of the topics (default: the only one)')
    parser.add_argument('--max-ci', type=float, default=0.05, metavar='FRACTION',
                        help='hold a parameter whose 95 %% half-width exceeds this fraction '
                             'of its value (default 0.05)')
    opts = parser.parse_args(argv)
    if not opts.bags and not opts.motor:
        parser.print_usage(sys.stderr)
        print('identify: error: give at least one bag', file=sys.stderr)
        return 2
    if not 0.0 < opts.max_ci < 10.0:
        print(f'identify: error: --max-ci {opts.max_ci!r}: expected a fraction in (0, 10)',
              file=sys.stderr)
        return 2
    from clutch_actuator.identification.fit import identify
    try:
        params = load_model_params(opts.params, reader='identify')
        records, engagements, used = [], [], []
        for path, setup in [(p, None) for p in opts.bags] + [(p, 'motor') for p in opts.motor]:
            kind, rec = records_from_bag(path, params, setup, opts.namespace)
            if kind == 'free':
                records.append(rec)
                counted = ', counted: a real-time recording' if \
                    recording_clock(path) == 'real time' else ''
                used.append(f'{path} ({"motor alone" if rec.setup == "motor" else "free motion"}'
                            f', {rec.t.size} samples{counted})')
            else:
                engagements.append(rec)
                used.append(f'{path} (engagement, {rec.stroke.size} samples)')
        for line in used:
            print('using ' + line)
        result = identify(records, engagements, params, sources=tuple(used),
                          max_relative_ci=opts.max_ci)
    except (ClutchActuatorError, ValueError) as err:
        print(f'identify: error: {" ".join(str(err).split())}', file=sys.stderr)
        return 2
    print(result.report())
    if opts.out:
        try:
            result.write(opts.out)
        except OSError as err:
            print(f'identify: error: cannot write {opts.out}: {err.strerror}', file=sys.stderr)
            return 2
        print(f'wrote {opts.out}')
    if opts.json:
        try:
            Path(opts.json).write_text(json.dumps(result.summary(), indent=2) + '\n')
        except OSError as err:
            print(f'identify: error: cannot write {opts.json}: {err.strerror}',
                  file=sys.stderr)
            return 2
        print(f'wrote {opts.json}')
    return 0


if __name__ == '__main__':
    sys.exit(main())

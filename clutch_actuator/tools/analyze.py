# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
KPIs, the paper's figures and a Markdown report from recorded bags.

``ros2 run clutch_actuator analyze BAG... [--out DIR]`` reads rosbag2 bags
(sqlite3 or MCAP storage: the project's own recordings or ``ros2 bag record``
of the graph's topics), splits them into engagements, and writes
``metrics.json``, ``report.md`` and the figures (Figs. 13-17, Table II) into
DIR (default ``out/analysis``). A bag that cannot be read is named on stderr
with what is wrong; the others are still analysed; the exit code is then 2.
"""

import argparse
from pathlib import Path
import sys

from clutch_actuator.analysis.bagdata import BagError, read_bag
from clutch_actuator.core.errors import ClutchActuatorError
from clutch_actuator.nodes.cli import non_ros_args, tool_text

PROG = 'analyze'


def _positive(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected a number of seconds, got {text!r}')
    if not value >= 0.0 or value == float('inf'):
        raise argparse.ArgumentTypeError(f'expected a finite time >= 0 s, got {text!r}')
    return value


def build_parser():
    """Return the command-line parser."""
    parser = argparse.ArgumentParser(
        allow_abbrev=False, prog=PROG, description=__doc__.strip().splitlines()[0],
        epilog=tool_text(None, ros='ignored'),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('bags', nargs='+', metavar='BAG',
                        help='rosbag2 folder (with metadata.yaml) or a .mcap / .db3 file')
    parser.add_argument('--out', default='out/analysis',
                        help='output folder (default: out/analysis)')
    parser.add_argument('--settle-time', type=_positive, default=0.5, metavar='S',
                        help='whole-recording tracking RMS counts from S seconds after the '
                             'first sample (default 0.5, as the launch scenario)')
    parser.add_argument('--no-progress', action='store_true',
                        help='no progress bar (by default one is shown on a terminal)')
    return parser


def main(args=None):
    """Analyse the bags; return 0, or 2 if any input was bad or nothing could be written."""
    argv = non_ros_args(sys.argv if args is None else args)
    opts = build_parser().parse_args(argv[1:])
    try:
        return _run(opts)
    except KeyboardInterrupt:
        return 130


def _run(opts):
    bags, errors = [], []
    for path in opts.bags:
        try:
            bags.append(read_bag(path, progress=False if opts.no_progress else None))
        except BagError as err:
            errors.append((path, str(err)))
            print(f'{PROG}: error: {err}', file=sys.stderr)
    if not bags:
        return 2
    from clutch_actuator.analysis.report import analyze
    try:
        metrics = analyze(bags, opts.out, settle_time=opts.settle_time, errors=errors)
    except OSError as err:
        print(f'{PROG}: error: cannot write {opts.out}: {err.strerror or err}', file=sys.stderr)
        return 2
    except ClutchActuatorError as err:
        print(f'{PROG}: error: {" ".join(str(err).split())}', file=sys.stderr)
        return 2
    out = Path(opts.out)
    n_eng = sum(len(b['engagements']) for b in metrics['bags'].values())
    print(f'{len(bags)} bag(s), {n_eng} engagement(s), {len(metrics["figures"])} figure(s), '
          f'{len(metrics["skipped"])} skipped; wrote {out / "report.md"} and '
          f'{out / "metrics.json"}')
    return 2 if errors else 0


if __name__ == '__main__':
    sys.exit(main())

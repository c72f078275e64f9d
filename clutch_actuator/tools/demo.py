# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The main job: run the project's scenarios and write ``out/demo/metrics.json``.

``ros2 run clutch_actuator demo [--out DIR]``. Scenarios so far:

* ``interfaces``: every custom message published by one node and received by
  another in one executor, compared field by field.
"""

import argparse
import json
from pathlib import Path
import sys

import rclpy
from rclpy.executors import ExternalShutdownException


def scenario_interfaces():
    from clutch_actuator.graph_check import fields_equal, round_trip
    verdicts = {}
    for name, (sent, received) in round_trip().items():
        diff = None if received is None else fields_equal(sent, received)
        verdicts[name] = ('not received' if diff is None else
                          'differs in ' + ', '.join(diff) if diff else 'ok')
    return all(v == 'ok' for v in verdicts.values()), {'messages': verdicts}


SCENARIOS = {'interfaces': scenario_interfaces}


def main(args=None):
    parser = argparse.ArgumentParser(description='Run the clutch_actuator scenarios.')
    parser.add_argument('--out', default='out/demo', help='output folder (default: out/demo)')
    parser.add_argument('--scenario', action='append', choices=sorted(SCENARIOS),
                        help='run only this scenario (repeatable)')
    opts = parser.parse_args(rclpy.utilities.remove_ros_args(args or sys.argv)[1:])
    rclpy.init(args=args)
    metrics, failed = {}, []
    try:
        for name in opts.scenario or list(SCENARIOS):
            ok, result = SCENARIOS[name]()
            metrics[name] = result
            print(f'{name}: {"ok" if ok else "FAILED"}')
            for key, value in result.items():
                print(f'  {key}: {value}')
            if not ok:
                failed.append(name)
    except (KeyboardInterrupt, ExternalShutdownException):
        return 130
    finally:
        rclpy.try_shutdown()
    out = Path(opts.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / 'metrics.json').write_text(json.dumps(metrics, indent=2, sort_keys=True) + '\n')
    print(f'wrote {out / "metrics.json"}')
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main())

# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The ``design`` executable: the static design table of the clutch (Secs. IV-A, IV-B).

``ros2 run clutch_actuator design [--params FILE] [--alpha DEG] [--mu-min MU]
[--mu-max MU] [--mu MU] [--target-torque NM] [--allow-self-locking] [--json]
[--plot FILE.png]``

Prints the gains (15), the releasable-locking margin (22), the admissible angle
(27), the torque amplification (16) and the motor torque that holds the target
clutch torque with and without the wedge (see :mod:`clutch_actuator.core.design`).
``--plot`` draws Fig. 10 (left and right) and Fig. 2 into one PNG.

JSON output (``--json``) is ``json.dumps`` of :func:`design_table`, with
non-finite numbers encoded as ``null``: a self-locking design (only accepted
with ``--allow-self-locking``) has ``releasable: false`` and ``upsilon_*: null``
where the amplification is infinite. The output is always strict JSON.

Exit codes: 0 success, 2 bad input (bad option value, unreadable or malformed
params file, a parameter out of range, condition (22) violated without
``--allow-self-locking``, unwritable plot file); the error is one line on stderr.
No ROS needed: rclpy is not imported.
"""

import argparse
import json
import math
from pathlib import Path
import sys

from clutch_actuator.core.config import default_config_path, read_model_block
from clutch_actuator.core.design import (
    amplification_curves, belleville_extrema, belleville_force, DEFAULT_DIAPHRAGM_SPRING,
    DEFAULT_TARGET_TORQUE, design_table, gain_characteristics)
from clutch_actuator.core.errors import ClutchActuatorError, DesignError
from clutch_actuator.core.params import from_dict
from clutch_actuator.nodes.cli import RaisingParser as _Parser, tool_text, UsageError

PROG = 'design'

# (key, label, unit, equation) of the human-readable table, in order.
ROWS = [
    ('alpha_deg', 'inclined surface angle alpha', 'deg', 'IV-B'),
    ('alpha_min_deg', 'admissible alpha > alpha_min', 'deg', '(27)'),
    ('mu_min', 'friction coefficient mu_min', '-', '(17)'),
    ('mu', 'friction coefficient mu (nominal)', '-', '(11)'),
    ('mu_max', 'friction coefficient mu_max', '-', '(17)'),
    ('clutch_radius', 'clutch mean radius R_c', 'm', '(11)'),
    ('pinion_radius', 'pinion position radius r_p', 'm', '(13)'),
    ('gamma1_min', 'gamma_1min = mu_min R_c', 'm', '(17)'),
    ('gamma1', 'gamma_1 = mu R_c', 'm', '(15)'),
    ('gamma1_max', 'gamma_1max = mu_max R_c', 'm', '(17)'),
    ('gamma2', 'gamma_2 = 2 r_p tan(alpha)', 'm', '(15)'),
    ('passivity_margin', 'margin 1 - gamma_1max/gamma_2', '-', '(22)'),
    ('releasable', 'releasable (margin > 0)', '-', '(22)'),
    ('upsilon_min', 'amplification Upsilon at mu_min', '-', '(16)'),
    ('upsilon_nominal', 'amplification Upsilon at mu', '-', '(16)'),
    ('upsilon_max', 'amplification Upsilon at mu_max', '-', '(16)'),
    ('upsilon_reverse_nominal', 'reverse gamma_1/(gamma_1+gamma_2) at mu', '-', '(15)'),
    ('conversion_ratio', 'conversion ratio N_g', '-', '(40)'),
    ('target_torque', 'target clutch torque T_c', 'N*m', ''),
    ('normal_force', 'normal force F_n = T_c/gamma_1', 'N', '(11)'),
    ('actuator_torque_forward', 'plate torque T_a, wedge, forward', 'N*m', '(15)'),
    ('actuator_torque_reverse', 'plate torque T_a, wedge, reverse', 'N*m', '(15)'),
    ('actuator_torque_without_wedge', 'plate torque T_a, no wedge', 'N*m', 'IV-A'),
    ('motor_torque_forward', 'motor torque T_a/N_g, wedge, forward', 'N*m', '(9)'),
    ('motor_torque_reverse', 'motor torque T_a/N_g, wedge, reverse', 'N*m', '(9)'),
    ('motor_torque_without_wedge', 'motor torque T_a/N_g, no wedge', 'N*m', '(9)'),
    ('diaphragm_spring_preload', 'conventional diaphragm spring force', 'N', '(1)'),
]


def _finite(text):
    """Parse a finite float option value (argparse ``type``)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a number: {text!r}') from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f'not a finite number: {text!r}')
    return value


def _non_negative(text):
    """Parse a finite float >= 0 (argparse ``type``)."""
    value = _finite(text)
    if value < 0.0:
        raise argparse.ArgumentTypeError(f'must be >= 0, got {text}')
    return value


def build_parser():
    """Return the argument parser of the ``design`` executable."""
    parser = _Parser(allow_abbrev=False, prog=PROG, description=(
        'Static design of the self-energizing clutch: gains (15), releasable-locking '
        'margin (22), admissible inclined angle (27), torque amplification (16) and the '
        'motor torque for a target clutch torque.'), epilog=tool_text('--params'),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--params', metavar='FILE', type=Path,
                        help='ROS 2 params file with a "model" block (default: the packaged '
                             'config/clutch_actuator.yaml)')
    parser.add_argument('--alpha', metavar='DEG', type=_finite,
                        help='inclined surface angle alpha [deg] (plate.inclined_angle_deg)')
    parser.add_argument('--mu-min', metavar='MU', type=_finite,
                        help='lower friction bound mu_min (clutch.friction_coefficient_min)')
    parser.add_argument('--mu-max', metavar='MU', type=_finite,
                        help='upper friction bound mu_max (clutch.friction_coefficient_max)')
    parser.add_argument('--mu', metavar='MU', type=_finite,
                        help='nominal friction coefficient (clutch.friction_coefficient); '
                             'must lie within [mu_min, mu_max]')
    parser.add_argument('--target-torque', metavar='NM', type=_non_negative,
                        default=DEFAULT_TARGET_TORQUE,
                        help='target clutch torque T_c [N*m] (default: %(default)s)')
    parser.add_argument('--allow-self-locking', action='store_true',
                        help='accept a design violating condition (22) and report it as '
                             'not releasable, with infinite amplification')
    parser.add_argument('--json', action='store_true',
                        help='print the table as JSON (non-finite numbers as null)')
    parser.add_argument('--plot', metavar='FILE.png', type=Path,
                        help='write Fig. 10 (left, right) and Fig. 2 into this PNG file')
    return parser


def _set(tree, dotted, value):
    """Set a dotted key in nested dicts, leaving malformed trees for from_dict to report."""
    node = tree
    *parents, leaf = dotted.split('.')
    for part in parents:
        if not isinstance(node, dict):
            return
        node = node.setdefault(part, {})
    if isinstance(node, dict):
        node[leaf] = value


def load_params(opts):
    """
    Return the ModelParams of the params file with the command-line overrides applied.

    Overrides are merged into the file's ``model`` block before validation, so a
    file that violates (22) can be studied with ``--allow-self-locking`` or fixed
    with ``--alpha``.

    :param opts: parsed options of :func:`build_parser`
    :raises ClutchActuatorError: unreadable file, invalid parameter or violated (22)
    """
    path = opts.params if opts.params is not None else default_config_path()
    block = read_model_block(path, PROG)
    overrides = {'plate.inclined_angle_deg': opts.alpha,
                 'clutch.friction_coefficient_min': opts.mu_min,
                 'clutch.friction_coefficient_max': opts.mu_max,
                 'clutch.friction_coefficient': opts.mu}
    if opts.mu_min is not None and opts.mu_max is not None and opts.mu_min > opts.mu_max:
        raise UsageError(f'--mu-min {opts.mu_min} is larger than --mu-max {opts.mu_max}')
    for dotted, value in overrides.items():
        if value is not None:
            _set(block, dotted, value)
    if opts.allow_self_locking and isinstance(block, dict):
        block['allow_self_locking'] = True
    return from_dict(block)


def json_safe(table):
    """
    Return a copy of the design table with non-finite floats replaced by None.

    :param table: dict from :func:`design_table`
    """
    return {key: (None if isinstance(value, float) and not math.isfinite(value) else value)
            for key, value in table.items()}


def format_table(table):
    """
    Return the design table as aligned text with units and equation numbers.

    :param table: dict from :func:`design_table`
    """
    width = max(len(label) for _, label, _, _ in ROWS)
    lines = [f'{"quantity":<{width}}  {"value":>12}  {"unit":<4}  eq.']
    for key, label, unit, eq in ROWS:
        value = table[key]
        if isinstance(value, bool):
            text = 'yes' if value else 'NO (self-locking)'
        elif math.isinf(value):
            text = 'inf'
        elif key.startswith(('gamma', 'clutch_radius', 'pinion_radius')):
            text = f'{value:.5f}'
        elif abs(value) >= 100.0:
            text = f'{value:.1f}'
        else:
            text = f'{value:.4f}'
        lines.append(f'{label:<{width}}  {text:>12}  {unit:<4}  {eq}'.rstrip())
    return '\n'.join(lines)


def write_plot(path, params, table):
    """
    Draw Fig. 10 (left: gains over alpha; right: Upsilon over mu) and Fig. 2 into a PNG.

    Uses matplotlib's Agg canvas directly (no pyplot, no display).

    :param path: output PNG file
    :param params: the ModelParams of the table
    :param table: dict from :func:`design_table`
    """
    import numpy as np
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    r_c, r_p = table['clutch_radius'], table['pinion_radius']
    mu_min, mu_max, alpha = table['mu_min'], table['mu_max'], table['alpha_deg']
    fig = Figure(figsize=(16, 5), layout='constrained')
    FigureCanvasAgg(fig)
    left, right, spring = fig.subplots(1, 3)

    # Fig. 10 (left): gamma_1min, gamma_1max and gamma_2 over alpha.
    alphas = np.linspace(0.0, 30.0, 301)
    gains = gain_characteristics(alphas, mu_min, mu_max, r_c, r_p)
    left.plot(alphas, gains['gamma2'] * 1e3, label=r'$\gamma_2 = 2 r_p \tan\alpha$')
    left.plot(alphas, gains['gamma1_max'] * 1e3, '--',
              label=rf'$\gamma_{{1\max}} = \mu_{{\max}} R_c$ ($\mu_{{\max}}$ = {mu_max:g})')
    left.plot(alphas, gains['gamma1_min'] * 1e3, ':',
              label=rf'$\gamma_{{1\min}} = \mu_{{\min}} R_c$ ($\mu_{{\min}}$ = {mu_min:g})')
    left.axvspan(0.0, gains['alpha_min_deg'], color='tab:red', alpha=0.12,
                 label=rf'violates (22): $\alpha$ < {gains["alpha_min_deg"]:.2f}°')
    left.axvline(alpha, color='k', lw=0.8, label=rf'design $\alpha$ = {alpha:g}°')
    left.set(title='Fig. 10 (left): gain characteristics', xlabel=r'inclined angle $\alpha$ [deg]',
             ylabel=r'gain $\gamma$ [mm]', xlim=(0.0, 30.0))
    left.legend(loc='upper left', fontsize='small')
    left.grid(True, alpha=0.3)

    # Fig. 10 (right): Upsilon(mu) for several alpha; infinite (self-locking) not drawn.
    mus = np.linspace(0.0, 0.7, 701)
    alphas_shown = sorted({10.0, 12.0, 14.0, 16.0, 20.0, float(alpha)})
    for a_deg, ups in amplification_curves(mus, alphas_shown, r_c, r_p).items():
        shown = np.where(np.isfinite(ups), ups, np.nan)
        right.plot(mus, shown, lw=2.0 if a_deg == alpha else 1.0,
                   label=rf'$\alpha$ = {a_deg:g}°')
    right.axvspan(mu_min, mu_max, color='tab:green', alpha=0.12,
                  label=rf'$\mu$ range {mu_min:g} to {mu_max:g}')
    right.set(title='Fig. 10 (right): torque amplification (16)',
              xlabel=r'friction coefficient $\mu$ [-]',
              ylabel=r'$\Upsilon = T_c / T_a$ [-]', xlim=(0.0, 0.7), ylim=(0.0, 20.0))
    right.legend(loc='upper left', fontsize='small')
    right.grid(True, alpha=0.3)

    # Fig. 2: diaphragm-spring characteristics for several h/e, eq. (1), normalised.
    ref = DEFAULT_DIAPHRAGM_SPRING
    default_ratio = ref.height / ref.thickness
    ratios = sorted({0.5, 1.0, math.sqrt(2.0), 2.0, 2.5, 2 * math.sqrt(2.0), default_ratio})
    rel = np.linspace(0.0, 2.0, 401)
    for ratio in ratios:
        height = ratio * ref.thickness
        shape = (ref.outer_diameter, ref.inner_diameter, ref.thickness, height,
                 ref.youngs_modulus, ref.poisson_ratio)
        force = belleville_force(rel * height, *shape) / belleville_force(height, *shape)
        is_default = math.isclose(ratio, default_ratio)
        spring.plot(rel, force, lw=2.0 if is_default else 1.0,
                    label=rf'$h/e$ = {ratio:.2f}' + (' (default)' if is_default else ''))
    ext = belleville_extrema(ref.thickness, ref.height)
    if ext is not None:
        spring.axvspan(ext[0] / ref.height, ext[1] / ref.height, color='tab:orange',
                       alpha=0.12, label='negative slope (default)')
    spring.set(title=f'Fig. 2: diaphragm spring, eq. (1) (default {ref.preload:.0f} N at '
               r'$\delta = h$)', xlabel=r'relative deflection $\delta / h$ [-]',
               ylabel=r'$F_n / F_n(\delta = h)$ [-]', xlim=(0.0, 2.0), ylim=(0.0, 2.5))
    spring.legend(loc='upper left', fontsize='small')
    spring.grid(True, alpha=0.3)

    fig.suptitle(f'Self-energizing clutch design: alpha = {alpha:g} deg, '
                 f'mu = {mu_min:g} to {mu_max:g}, margin (22) = '
                 f'{table["passivity_margin"]:.3f}')
    fig.savefig(path, format='png', dpi=110)


def main(args=None):
    """
    Run the ``design`` executable.

    :param args: command-line arguments without the program name (default: sys.argv[1:])
    :return: exit code, 0 on success and 2 on bad input
    """
    argv = sys.argv[1:] if args is None else [str(a) for a in args]
    try:
        opts = build_parser().parse_args(argv)
        if opts.plot is not None and opts.plot.suffix.lower() != '.png':
            raise UsageError(f'--plot: expected a .png file name, got {str(opts.plot)!r}')
        params = load_params(opts)
        table = design_table(params, opts.target_torque)
        if opts.plot is not None:
            write_plot(opts.plot, params, table)
    except SystemExit as exc:  # --help
        return exc.code if isinstance(exc.code, int) else 0
    except DesignError as err:
        print(f'{PROG}: error: {err} (on the command line: --allow-self-locking)',
              file=sys.stderr)
        return 2
    except (UsageError, ClutchActuatorError) as err:
        print(f'{PROG}: error: {err}', file=sys.stderr)
        return 2
    except OSError as err:
        print(f'{PROG}: error: cannot write {opts.plot}: {err.strerror or err}',
              file=sys.stderr)
        return 2
    if opts.json:
        print(json.dumps(json_safe(table), indent=2, allow_nan=False))
    else:
        print(format_table(table))
        if opts.plot is not None:
            print(f'wrote {opts.plot}')
    return 0


if __name__ == '__main__':
    sys.exit(main())

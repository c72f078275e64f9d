# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Static design relations of the self-energizing clutch (Secs. II-A, IV-A, IV-B).

Pure functions, no ROS. Symbols follow the paper, quantities are SI except
the inclined surface angle, which is given in degrees (``alpha_deg``) as in
the parameter file:

* mu [-] dry friction coefficient, mu_min <= mu <= mu_max (Assumption 1);
* R_c [m] clutch mean friction radius, r_p [m] pinion position radius;
* alpha [deg] inclined surface angle of the racks;
* gamma_1 = mu R_c [m] mean frictional torque gain, gamma_2 = 2 r_p tan(alpha)
  [m] self-energizing torque gain (15);
* T_c [N*m] clutch torque, T_a [N*m] actuator driving torque on the plate,
  N_g [-] motor-to-plate conversion ratio (40), F_n [N] normal force.

Equations implemented: (1) diaphragm (Belleville) spring force, (11) and (15)
static balance, (16) torque amplification, (22) releasable-locking condition
and its margin, (27) the admissible inclined angle, and the curves of Fig. 2
and Fig. 10. Deviations from the printed text (see
``shared/reference/model-notes.md``) are stated in each docstring.

Functions taking ``mu``, ``alpha_deg`` or ``deflection`` accept scalars or
numpy arrays (broadcast together); all-scalar inputs give a Python float.
"""

from dataclasses import dataclass
import math

import numpy as np

from .errors import ParameterError

#: Default target clutch torque of a launch [N*m] (the calibration target of params.py).
DEFAULT_TARGET_TORQUE = 80.0


def _array(name, value, lo=-math.inf, hi=math.inf, lo_open=False, hi_open=False):
    """Return ``value`` as a float array after checking it is finite and in range."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(name, value, 'a number or an array of numbers') from None
    if not np.all(np.isfinite(arr)):
        raise ParameterError(name, value, 'finite numbers')
    below = arr <= lo if lo_open else arr < lo
    above = arr >= hi if hi_open else arr > hi
    if np.any(below) or np.any(above):
        left, right = '(' if lo_open else '[', ')' if hi_open else ']'
        raise ParameterError(name, value, f'values in {left}{lo}, {hi}{right}')
    return arr


def _result(arr, *inputs):
    """Return a Python float when every input was a scalar, else the array."""
    if all(np.ndim(x) == 0 for x in inputs):
        return float(arr)
    return arr


def _length(name, value):
    """Check a positive finite length [m] and return it as a float."""
    return float(_array(name, value, lo=0.0, lo_open=True))


def gamma1(mu, clutch_radius):
    """
    Return the mean frictional torque gain gamma_1 = mu R_c, eq. (15) [m].

    :param mu: dry friction coefficient mu [-], scalar or array, >= 0
    :param clutch_radius: clutch mean friction radius R_c [m]
    """
    mu_arr = _array('mu', mu, lo=0.0)
    return _result(mu_arr * _length('clutch_radius', clutch_radius), mu)


def gamma2(alpha_deg, pinion_radius):
    """
    Return the self-energizing torque gain gamma_2 = 2 r_p tan(alpha), eq. (15) [m].

    ``gamma_2 F_n = 2 r_p F_p sin(alpha)`` with ``F_p = F_n / cos(alpha)``, eq. (12):
    the torque the wedge reaction puts back on the actuation plate.

    :param alpha_deg: inclined surface angle alpha [deg], scalar or array, in [0, 90)
    :param pinion_radius: pinion position radius r_p [m]
    """
    alpha = _array('alpha_deg', alpha_deg, lo=0.0, hi=90.0, hi_open=True)
    return _result(2.0 * _length('pinion_radius', pinion_radius) * np.tan(np.radians(alpha)),
                   alpha_deg)


def _amplification(g1, g2):
    """Return gamma_1/(gamma_2 - gamma_1) where gamma_2 > gamma_1, else inf (arrays)."""
    g1, g2 = np.broadcast_arrays(np.asarray(g1, dtype=float), np.asarray(g2, dtype=float))
    out = np.full(g1.shape, np.inf)
    ok = g2 > g1
    out[ok] = g1[ok] / (g2[ok] - g1[ok])
    return out


def torque_amplification(mu, alpha_deg, clutch_radius, pinion_radius):
    """
    Return the torque amplification ratio Upsilon = T_c / T_a of eq. (16), exact form.

    Upsilon = mu R_c / (2 r_p tan(alpha) - mu R_c) = gamma_1 / (gamma_2 - gamma_1) [-],
    from the static balance of (15) with friction neglected, forward (self-energizing)
    slip: T_a = (gamma_2 - gamma_1) F_n and T_c = gamma_1 F_n.

    Deviation from the printed (16), which is only valid for gamma_2 > gamma_1
    (model-notes errata): for gamma_2 <= gamma_1 the wedge holds the clutch closed
    with no (or negative) actuator torque, the design self-locks, and this function
    returns ``math.inf`` instead of the printed formula's negative or infinite value.
    Never returns nan. The paper's "for alpha = 0 the ratio becomes one" describes a
    mechanism without the wedge (see :func:`actuation_torques`), not (16); alpha = 0
    gives gamma_2 = 0 here, i.e. ``inf``.

    :param mu: dry friction coefficient mu [-], scalar or array, >= 0
    :param alpha_deg: inclined surface angle alpha [deg], scalar or array, in [0, 90)
    :param clutch_radius: clutch mean friction radius R_c [m]
    :param pinion_radius: pinion position radius r_p [m]
    :return: Upsilon [-] (float for scalar inputs, else an array broadcast over
        ``mu`` and ``alpha_deg``); ``inf`` where self-locking
    """
    out = _amplification(gamma1(mu, clutch_radius), gamma2(alpha_deg, pinion_radius))
    return _result(out, mu, alpha_deg)


def torque_amplification_approx(mu, alpha_deg):
    """
    Return the approximate torque amplification Upsilon ~= mu / (2 tan(alpha) - mu), eq. (16).

    The right-hand form of (16), for R_c = r_p (Remark 2). Same self-locking rule as
    :func:`torque_amplification`: ``math.inf`` where mu >= 2 tan(alpha).

    :param mu: dry friction coefficient mu [-], scalar or array, >= 0
    :param alpha_deg: inclined surface angle alpha [deg], scalar or array, in [0, 90)
    :return: Upsilon [-]; ``inf`` where self-locking
    """
    return torque_amplification(mu, alpha_deg, 1.0, 1.0)


def passivity_margin(mu_max, alpha_deg, clutch_radius, pinion_radius):
    """
    Return the margin 1 - gamma_1max / gamma_2 of the releasable-locking condition (22) [-].

    gamma_1max = mu_max R_c (17), gamma_2 = 2 r_p tan(alpha) (15). Lemma 2: the
    engaged actuator is passive with supply rate omega_a T_a when the margin is > 0;
    with R_c = r_p this is mu_max < 2 tan(alpha), eq. (27). The margin is the
    fraction of the wedge reaction left over at the worst (largest) friction.

    Caveat (model-notes): the proof's last step, omega_a F_n (gamma_1 - gamma_1max)
    <= 0, holds for omega_a >= 0 (engaging); during release (omega_a < 0) that term
    is >= 0 and the argument needs more care. The condition is still the one that
    keeps T_a = (gamma_2 - gamma_1) F_n positive, i.e. the clutch opens when the
    actuator lets go.

    :param mu_max: largest friction coefficient mu_max [-], scalar or array, >= 0
    :param alpha_deg: inclined surface angle alpha [deg], scalar or array, in (0, 90)
    :param clutch_radius: clutch mean friction radius R_c [m]
    :param pinion_radius: pinion position radius r_p [m]
    :return: margin [-], > 0 releasable, <= 0 self-locking (float for scalar inputs)
    """
    _array('alpha_deg', alpha_deg, lo=0.0, hi=90.0, lo_open=True, hi_open=True)
    g1max = gamma1(mu_max, clutch_radius)
    g2 = gamma2(alpha_deg, pinion_radius)
    return _result(1.0 - np.asarray(g1max) / np.asarray(g2), mu_max, alpha_deg)


def releasable(mu_max, alpha_deg, clutch_radius, pinion_radius):
    """
    Return whether the releasable-locking condition (22) holds: 1 - gamma_1max/gamma_2 > 0.

    Equivalent to mu_max < 2 tan(alpha) for R_c = r_p, eq. (27). See
    :func:`passivity_margin` for the caveat on the release direction.

    :param mu_max: largest friction coefficient mu_max [-], scalar or array
    :param alpha_deg: inclined surface angle alpha [deg], scalar or array, in (0, 90)
    :param clutch_radius: clutch mean friction radius R_c [m]
    :param pinion_radius: pinion position radius r_p [m]
    :return: bool for scalar inputs, else a boolean array
    """
    margin = passivity_margin(mu_max, alpha_deg, clutch_radius, pinion_radius)
    if isinstance(margin, float):
        return bool(margin > 0.0)
    return np.asarray(margin) > 0.0


def admissible_alpha_deg(mu_max, clutch_radius=1.0, pinion_radius=1.0):
    """
    Return the smallest inclined angle alpha_min [deg] that satisfies (22) / (27).

    (22) holds for 2 r_p tan(alpha) > mu_max R_c, i.e. alpha > alpha_min =
    atan(mu_max R_c / (2 r_p)); with R_c = r_p (the defaults here, Remark 2)
    alpha_min = atan(mu_max / 2), eq. (27). alpha_min itself is the boundary
    (margin 0, not releasable): an admissible design needs alpha > alpha_min.

    :param mu_max: largest friction coefficient mu_max [-], scalar or array, >= 0
    :param clutch_radius: clutch mean friction radius R_c [m] (only the ratio matters)
    :param pinion_radius: pinion position radius r_p [m]
    :return: alpha_min [deg]
    """
    ratio = _length('clutch_radius', clutch_radius) / _length('pinion_radius', pinion_radius)
    mu_arr = _array('mu_max', mu_max, lo=0.0)
    return _result(np.degrees(np.arctan(mu_arr * ratio / 2.0)), mu_max)


def gain_characteristics(alpha_deg, mu_min, mu_max, clutch_radius, pinion_radius):
    """
    Return the gain characteristics of Fig. 10 (left) over the inclined angle.

    gamma_1min = mu_min R_c and gamma_1max = mu_max R_c (17) do not depend on alpha;
    gamma_2 = 2 r_p tan(alpha) (15) rises with it. The design is releasable (22)
    where the gamma_2 curve lies above gamma_1max, i.e. right of alpha_min (27).

    :param alpha_deg: inclined surface angles alpha [deg], array, in [0, 90)
    :param mu_min: smallest friction coefficient mu_min [-]
    :param mu_max: largest friction coefficient mu_max [-]
    :param clutch_radius: clutch mean friction radius R_c [m]
    :param pinion_radius: pinion position radius r_p [m]
    :return: dict of float arrays the shape of ``alpha_deg``: ``alpha_deg`` [deg],
        ``gamma1_min``, ``gamma1_max``, ``gamma2`` [m]; and ``alpha_min_deg`` [deg]
    """
    alpha = _array('alpha_deg', alpha_deg, lo=0.0, hi=90.0, hi_open=True)
    ones = np.ones_like(alpha)
    return {
        'alpha_deg': alpha,
        'gamma1_min': ones * gamma1(float(mu_min), clutch_radius),
        'gamma1_max': ones * gamma1(float(mu_max), clutch_radius),
        'gamma2': np.asarray(gamma2(alpha, pinion_radius), dtype=float) * ones,
        'alpha_min_deg': admissible_alpha_deg(float(mu_max), clutch_radius, pinion_radius),
    }


def amplification_curves(mu, alphas_deg, clutch_radius, pinion_radius):
    """
    Return the torque amplification curves Upsilon(mu) of Fig. 10 (right), eq. (16).

    One curve per inclined angle; each rises monotonically with mu and is ``inf``
    from mu >= 2 r_p tan(alpha) / R_c on (self-locking, see
    :func:`torque_amplification`).

    :param mu: friction coefficients mu [-], array, >= 0
    :param alphas_deg: inclined surface angles alpha [deg], iterable
    :param clutch_radius: clutch mean friction radius R_c [m]
    :param pinion_radius: pinion position radius r_p [m]
    :return: dict alpha_deg (float) -> Upsilon array [-] the shape of ``mu``
    """
    mu_arr = _array('mu', mu, lo=0.0)
    return {float(a): np.asarray(torque_amplification(mu_arr, float(a), clutch_radius,
                                                      pinion_radius), dtype=float)
            for a in alphas_deg}


def actuation_torques(clutch_torque, mu, alpha_deg, clutch_radius, pinion_radius,
                      conversion_ratio):
    """
    Return the actuator and motor torques that hold a target clutch torque, statically.

    Static balance of the plate, eq. (15) with omega_a' = 0 and the friction T_fa
    neglected, slipping clutch T_c = gamma_1 F_n (11):

    * normal force F_n = T_c / gamma_1 [N];
    * with the wedge, forward slip (self-energizing, the paper's positive-slip
      phase): T_a = (gamma_2 - gamma_1) F_n = T_c (gamma_2 - gamma_1) / gamma_1,
      i.e. T_c / Upsilon (16). A value <= 0 means self-locking: the actuator has
      to pull back to hold the target (the clutch would close further by itself);
    * with the wedge, reverse slip (de-energizing, model-notes "sign conventions"):
      the clutch torque on the plate changes sign, T_a = (gamma_1 + gamma_2) F_n
      = T_c (gamma_1 + gamma_2) / gamma_1;
    * without the wedge: T_a = T_c, the paper's reading of Sec. IV-A ("the ratio
      becomes one ... T_c is equal to the driving torque T_a"): a conventional
      push whose overall ratio from plate torque to clutch torque is one. It does
      not follow from (16) (which gives -1 at alpha = 0, model-notes errata); it
      is the reference the paper compares against.

    Motor torques are T_a / N_g, the load torque T_L of eq. (3) at the gear-head
    output (gear and link losses neglected).

    :param clutch_torque: target clutch torque T_c [N*m], >= 0
    :param mu: dry friction coefficient mu [-], > 0
    :param alpha_deg: inclined surface angle alpha [deg], in (0, 90)
    :param clutch_radius: clutch mean friction radius R_c [m]
    :param pinion_radius: pinion position radius r_p [m]
    :param conversion_ratio: motor-to-plate conversion ratio N_g [-], eq. (40)
    :return: dict with ``normal_force`` [N], ``actuator_torque_forward``,
        ``actuator_torque_reverse``, ``actuator_torque_without_wedge``,
        ``motor_torque_forward``, ``motor_torque_reverse``,
        ``motor_torque_without_wedge`` [N*m]
    """
    t_c = float(_array('clutch_torque', clutch_torque, lo=0.0))
    mu = float(_array('mu', mu, lo=0.0, lo_open=True))
    _array('alpha_deg', alpha_deg, lo=0.0, hi=90.0, lo_open=True, hi_open=True)
    n_g = float(_array('conversion_ratio', conversion_ratio, lo=0.0, lo_open=True))
    g1 = gamma1(mu, clutch_radius)
    g2 = gamma2(float(alpha_deg), pinion_radius)
    normal_force = t_c / g1
    forward = t_c * (g2 - g1) / g1
    reverse = t_c * (g1 + g2) / g1
    without = t_c
    return {
        'normal_force': normal_force,
        'actuator_torque_forward': forward,
        'actuator_torque_reverse': reverse,
        'actuator_torque_without_wedge': without,
        'motor_torque_forward': forward / n_g,
        'motor_torque_reverse': reverse / n_g,
        'motor_torque_without_wedge': without / n_g,
    }


def almen_laszlo_k1(outer_diameter, inner_diameter):
    """
    Return the Almen-Laszlo shape factor K1 of a Belleville spring [-].

    K1 = (1/pi) ((D/d - 1)/(D/d))^2 / ((D/d + 1)/(D/d - 1) - 2/ln(D/d)), with
    D the outer and d the inner diameter. The paper's C in (1) is 1/K1 (see
    :func:`belleville_force`). Example: D/d = 2 gives K1 = 0.6943.

    :param outer_diameter: external diameter D [m]
    :param inner_diameter: internal diameter d [m], 0 < d < D
    """
    big = _length('outer_diameter', outer_diameter)
    small = _length('inner_diameter', inner_diameter)
    if not small < big:
        raise ParameterError('inner_diameter', inner_diameter,
                             f'less than the outer diameter {big} m')
    ratio = big / small
    return (((ratio - 1.0) / ratio) ** 2 / math.pi /
            ((ratio + 1.0) / (ratio - 1.0) - 2.0 / math.log(ratio)))


def belleville_force(deflection, outer_diameter, inner_diameter, thickness, height,
                     youngs_modulus=206e9, poisson_ratio=0.3):
    """
    Return the force of a Belleville (diaphragm) spring, eq. (1), Almen-Laszlo [N].

    F_n = 4 E C / (1 - nu^2) * e delta / D^2 * ((h - delta)(h - delta/2) + e^2),
    C = 1/K1 = pi (D/(D - d))^2 ((D + d)/(D - d) - 2/ln(D/d)),

    with delta the axial deflection, e the thickness, h the free cone height, D
    and d the outer and inner diameters, E the elastic modulus and nu the Poisson
    ratio (all SI). This is the standard Almen-Laszlo formula
    4E/(1 - nu^2) * delta/(K1 D^2) * [(h - delta)(h - delta/2) e + e^3].

    How the printed (1) is read: it prints the bracket as
    ``(h - delta)(h - delta/2 + e^2)``, adding e^2 [m^2] to h - delta/2 [m], which is
    dimensionally inconsistent; the e^2 belongs outside the product, as above. The
    printed ``C = pi (D/(D-d))^2 ((D+d)/(D-d) - 2)/(ln(D/d))`` is read as
    ``... ((D+d)/(D-d) - 2/ln(D/d))``, which makes C exactly 1/K1 of Almen-Laszlo
    (the literal reading is about 360 times larger at D/d = 4/3 and is not the
    Almen-Laszlo constant of the paper's ref. [19]).

    Properties: F = 0 at delta = 0; F(h) = 4 E C e^3 h / ((1 - nu^2) D^2) (flat
    position); for h/e > sqrt(2) the curve has a local maximum and minimum with a
    negative slope between them (Fig. 2), see :func:`belleville_extrema`.

    :param deflection: axial deflection delta [m], scalar or array, >= 0
    :param outer_diameter: external diameter D [m]
    :param inner_diameter: internal diameter d [m], 0 < d < D
    :param thickness: material thickness e [m]
    :param height: free cone height h [m] (inner edge over outer edge, unloaded)
    :param youngs_modulus: elastic modulus E [Pa] (default: spring steel, 206 GPa)
    :param poisson_ratio: Poisson ratio nu [-] (default 0.3), in [0, 0.5)
    :return: F_n [N] (float for a scalar deflection, else an array)
    """
    delta = _array('deflection', deflection, lo=0.0)
    c = 1.0 / almen_laszlo_k1(outer_diameter, inner_diameter)
    e = _length('thickness', thickness)
    h = _length('height', height)
    modulus = _length('youngs_modulus', youngs_modulus)
    nu = float(_array('poisson_ratio', poisson_ratio, lo=0.0, hi=0.5, hi_open=True))
    big = float(outer_diameter)
    force = (4.0 * modulus * c / (1.0 - nu ** 2) * e * delta / big ** 2 *
             ((h - delta) * (h - delta / 2.0) + e ** 2))
    return _result(force, deflection)


def belleville_extrema(thickness, height):
    """
    Return the deflections of the local force maximum and minimum of eq. (1), or None.

    dF/d delta is proportional to (h^2 + e^2) - 3 h delta + (3/2) delta^2, which has
    real roots delta = h -/+ sqrt((h^2 - 2 e^2)/3) only for h/e > sqrt(2): the
    degressive spring of Fig. 2 whose force falls between the two (what makes
    a conventional clutch pedal light). The diameters only scale the force.

    :param thickness: material thickness e [m]
    :param height: free cone height h [m]
    :return: (delta_max, delta_min) [m], or None for h/e <= sqrt(2) (monotone curve)
    """
    e = _length('thickness', thickness)
    h = _length('height', height)
    disc = h ** 2 - 2.0 * e ** 2
    if disc <= 1e-12 * h ** 2:  # h/e = sqrt(2) up to rounding counts as the boundary
        return None
    half_width = math.sqrt(disc / 3.0)
    return h - half_width, h + half_width


@dataclass(frozen=True)
class DiaphragmSpring:
    """
    Geometry of a conventional clutch diaphragm spring (Sec. II-A, Figs. 2 and 3).

    Defaults: the Belleville ring of a 200 mm clutch (D = 200 mm outer diameter,
    d = 150 mm at the finger roots), spring steel (E = 206 GPa, nu = 0.3),
    e = 1.5 mm thick, h = 2.4 mm free cone height (h/e = 1.6 > sqrt(2):
    degressive, as clutch springs are), installed flat (delta = h). The force
    there is 4 E C e^3 h / ((1 - nu^2) D^2) = 441 N, the paper's "around 400 N
    for a 200 mm clutch" (Sec. II-A, ref. [18]), and stays within 419-464 N over
    the 1.3 mm between the force maximum and minimum (wear travel).

    Choice documented: production diaphragm springs of 200 mm clutches clamp with
    several kN (they are about 2-2.5 mm thick); the 400 N of the paper is matched
    here by a thinner ring, since the force scales with e^4 at fixed h/e. Only the
    shape of the characteristic (Fig. 2) is used by the design tool.
    """

    outer_diameter: float = 0.2
    inner_diameter: float = 0.15
    thickness: float = 1.5e-3
    height: float = 2.4e-3
    youngs_modulus: float = 206e9
    poisson_ratio: float = 0.3
    installed_deflection: float = 2.4e-3

    def force(self, deflection):
        """
        Return the spring force F_n [N] at an axial deflection, eq. (1).

        :param deflection: axial deflection delta [m], scalar or array
        """
        return belleville_force(deflection, self.outer_diameter, self.inner_diameter,
                                self.thickness, self.height, self.youngs_modulus,
                                self.poisson_ratio)

    @property
    def preload(self):
        """Spring force at the installed deflection [N] (the clamp load of the clutch)."""
        return self.force(self.installed_deflection)


DEFAULT_DIAPHRAGM_SPRING = DiaphragmSpring()


def design_table(params, target_torque=DEFAULT_TARGET_TORQUE):
    """
    Return the static design quantities of a parameter set as a flat dict.

    Everything from the equations above, evaluated for ``params`` (a
    :class:`~clutch_actuator.core.params.ModelParams`); values are plain Python
    floats and bools. Keys and units:

    * ``alpha_deg`` [deg], ``alpha_min_deg`` [deg] (27), ``mu_min``, ``mu_max``,
      ``mu`` (nominal, simulated) [-], ``clutch_radius``, ``pinion_radius`` [m];
    * ``gamma1_min``, ``gamma1_max``, ``gamma1`` (nominal), ``gamma2`` [m] (15), (17);
    * ``passivity_margin`` [-] and ``releasable`` (22);
    * ``upsilon_min``, ``upsilon_max``, ``upsilon_nominal`` [-] (16) at mu_min,
      mu_max and mu (``inf`` where self-locking); ``upsilon_reverse_nominal`` [-]
      = gamma_1 / (gamma_1 + gamma_2), the de-energizing counterpart;
    * ``conversion_ratio`` N_g [-] (40);
    * ``target_torque`` T_c [N*m] and the keys of :func:`actuation_torques` at the
      nominal mu (``normal_force`` [N], ``actuator_torque_*``, ``motor_torque_*``
      [N*m] for ``forward``, ``reverse``, ``without_wedge``);
    * ``diaphragm_spring_preload`` [N]: the conventional spring the design removes
      (:data:`DEFAULT_DIAPHRAGM_SPRING`, eq. (1)).

    :param params: the model parameters (only clutch, plate and kinematics are used)
    :param target_torque: target clutch torque T_c [N*m] (default 80 N*m)
    :return: dict of str -> float or bool
    """
    clutch, plate = params.clutch, params.plate
    r_c, r_p, alpha = clutch.radius, plate.pinion_radius, plate.inclined_angle_deg
    mu_min, mu_max, mu = (clutch.friction_coefficient_min, clutch.friction_coefficient_max,
                          clutch.friction_coefficient)
    g1, g2 = gamma1(mu, r_c), gamma2(alpha, r_p)
    margin = passivity_margin(mu_max, alpha, r_c, r_p)
    table = {
        'alpha_deg': float(alpha),
        'alpha_min_deg': admissible_alpha_deg(mu_max, r_c, r_p),
        'mu_min': float(mu_min),
        'mu_max': float(mu_max),
        'mu': float(mu),
        'clutch_radius': float(r_c),
        'pinion_radius': float(r_p),
        'gamma1_min': gamma1(mu_min, r_c),
        'gamma1_max': gamma1(mu_max, r_c),
        'gamma1': g1,
        'gamma2': g2,
        'passivity_margin': margin,
        'releasable': bool(margin > 0.0),
        'upsilon_min': torque_amplification(mu_min, alpha, r_c, r_p),
        'upsilon_max': torque_amplification(mu_max, alpha, r_c, r_p),
        'upsilon_nominal': torque_amplification(mu, alpha, r_c, r_p),
        'upsilon_reverse_nominal': g1 / (g1 + g2),
        'conversion_ratio': float(params.kinematics.conversion_ratio),
        'target_torque': float(_array('target_torque', target_torque, lo=0.0)),
        'diaphragm_spring_preload': DEFAULT_DIAPHRAGM_SPRING.preload,
    }
    table.update(actuation_torques(target_torque, mu, alpha, r_c, r_p,
                                   params.kinematics.conversion_ratio))
    return table


__all__ = ['DEFAULT_DIAPHRAGM_SPRING', 'DEFAULT_TARGET_TORQUE', 'DiaphragmSpring',
           'actuation_torques', 'admissible_alpha_deg', 'almen_laszlo_k1',
           'amplification_curves', 'belleville_extrema', 'belleville_force', 'design_table',
           'gain_characteristics', 'gamma1', 'gamma2', 'passivity_margin', 'releasable',
           'torque_amplification', 'torque_amplification_approx']

# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Time-stamp arithmetic without ROS: float seconds, integer nanoseconds, (sec, nanosec) pairs.

A ``builtin_interfaces/Time`` holds ``sec`` (int32) and ``nanosec`` (uint32,
so up to 2^32 - 1 although a canonical stamp keeps it below 1e9). A time in
a received message is data, so every conversion a node applies to a
received value is *total*: it returns a value in range for every input a
message can hold or a float can take, and never raises.

* :func:`pair_to_ns`, :func:`pair_to_sec`: exact for every pair a message can
  hold (``sec`` in int32, ``nanosec`` in uint32), the total nanoseconds
  ``sec * 1e9 + nanosec`` as rclpy's ``Time.from_msg`` computes them.
* :func:`sec_to_ns`: float seconds to nanoseconds, rounded to the nearest one
  on the exact binary value, then **saturated** to the canonical stamp range
  [:data:`STAMP_MIN_NS`, :data:`STAMP_MAX_NS`]: +inf and times beyond give the
  largest stamp (sec 2^31 - 1, nanosec 999999999), -inf and times before
  give the smallest (sec -2^31, nanosec 0), and NaN gives 0 (the zero stamp,
  which ROS reads as "unset"). Inside the range it is exact.
* :func:`ns_to_pair`: nanoseconds to a canonical (sec, nanosec) pair, saturated
  the same way, so writing it into a message never fails.
* :func:`sec_to_ns_checked`: the *checked* conversion for a node's own
  configuration (a sample period, a timeout): a value that is not finite or
  outside the stamp range is an error naming it, not a silently clamped time.

The saturation keeps a node alive and its output well formed; deciding
whether a far-off stamp is plausible (bounding it against the node's clock)
is the node's job, not this module's.
"""

import math
import numbers

NS_PER_SEC = 10 ** 9
SEC_MIN = -2 ** 31                       # int32 range of Time.sec
SEC_MAX = 2 ** 31 - 1
NANOSEC_MAX = 2 ** 32 - 1                # uint32 range of Time.nanosec
STAMP_MIN_NS = SEC_MIN * NS_PER_SEC      # sec -2^31, nanosec 0
STAMP_MAX_NS = SEC_MAX * NS_PER_SEC + NS_PER_SEC - 1   # sec 2^31 - 1, nanosec 999999999
# The largest total a message can carry (nanosec above 1e9 is legal in a message).
MESSAGE_MAX_NS = SEC_MAX * NS_PER_SEC + NANOSEC_MAX
# Stands for +-inf: beyond every finite float times 1e9, so inf - inf gives 0 like NaN.
_INFINITE_NS = 10 ** 400


def _clamp(ns, low, high):
    return low if ns < low else (high if ns > high else ns)


def _scaled_int(x, scale, what):
    """
    Return ``x * scale`` rounded half up to an int, exactly; NaN gives 0, +-inf +-big.

    :param x: an int or float (any ``numbers.Real``)
    :param scale: a positive int
    :param what: the quantity's name for the error message
    """
    if type(x) is float and math.isfinite(x):       # the common case, without the ABCs
        num, den = x.as_integer_ratio()
        return (2 * num * scale + den) // (2 * den)
    if isinstance(x, int):
        return x * scale
    if isinstance(x, numbers.Integral):
        return int(x) * scale
    if not isinstance(x, numbers.Real):
        raise TypeError(f'{what} {x!r}: expected a number, got {type(x).__name__}')
    x = float(x)
    if math.isnan(x):
        return 0
    if math.isinf(x):
        return _INFINITE_NS if x > 0 else -_INFINITE_NS
    num, den = x.as_integer_ratio()
    return (2 * num * scale + den) // (2 * den)   # round half up, in integers


def pair_to_ns(sec, nanosec):
    """
    Return a (sec, nanosec) pair as integer nanoseconds, ``sec * 1e9 + nanosec``.

    Exact for every pair a ``builtin_interfaces/Time`` can hold; any other
    numbers are rounded to the nanosecond and saturated to the range a message
    can carry, [:data:`STAMP_MIN_NS`, :data:`MESSAGE_MAX_NS`] (NaN counts as 0).

    :param sec: seconds (int32 in a message)
    :param nanosec: nanoseconds (uint32 in a message)
    """
    if type(sec) is int and type(nanosec) is int:       # the message case, fast
        ns = sec * NS_PER_SEC + nanosec
    else:
        ns = _scaled_int(sec, NS_PER_SEC, 'sec') + _scaled_int(nanosec, 1, 'nanosec')
    return _clamp(ns, STAMP_MIN_NS, MESSAGE_MAX_NS)


def pair_to_sec(sec, nanosec):
    """
    Return a (sec, nanosec) pair as float seconds, the float nearest the exact time.

    Total like :func:`pair_to_ns`; the result is always finite.

    :param sec: seconds (int32 in a message)
    :param nanosec: nanoseconds (uint32 in a message)
    """
    return pair_to_ns(sec, nanosec) / NS_PER_SEC


def sec_to_ns(t):
    """
    Return float seconds as integer nanoseconds, saturated to the canonical stamp range.

    Rounded to the nearest nanosecond on the exact binary value of ``t`` (no
    float product). Beyond the range the nearest end is returned, NaN gives 0;
    see the module docstring.

    :param t: time [s], any int or float
    :raises TypeError: ``t`` is not a number at all
    """
    return _clamp(_scaled_int(t, NS_PER_SEC, 'time'), STAMP_MIN_NS, STAMP_MAX_NS)


def ns_to_pair(ns):
    """
    Return integer nanoseconds as a canonical (sec, nanosec) pair, saturated.

    ``sec`` lies in the int32 range and ``nanosec`` in [0, 1e9); negative times
    give a negative ``sec`` and a positive ``nanosec``.

    :param ns: time [ns], an int (a float is rounded to the nanosecond, NaN gives 0)
    """
    if type(ns) is not int:
        ns = _scaled_int(ns, 1, 'nanoseconds')
    return divmod(_clamp(ns, STAMP_MIN_NS, STAMP_MAX_NS), NS_PER_SEC)


def sec_to_ns_checked(t, what='time'):
    """
    Return float seconds as integer nanoseconds, or raise for a value out of range.

    For a node's own configuration, where a bad value is the user's mistake:
    rounded like :func:`sec_to_ns`, but never saturated.

    :param t: time [s], finite
    :param what: the name of the value, for the error message
    :raises ValueError: ``t`` is not a finite number or lies outside the int32
        seconds range of a stamp
    """
    if isinstance(t, bool) or not isinstance(t, (int, float)) or \
            (isinstance(t, float) and not math.isfinite(t)):
        raise ValueError(f'{what} {t!r}: expected a finite number of seconds')
    ns = _scaled_int(t, NS_PER_SEC, what)
    if not STAMP_MIN_NS <= ns <= STAMP_MAX_NS:
        raise ValueError(f'{what} {t!r}: expected seconds within the int32 range of a stamp')
    return ns


__all__ = ['MESSAGE_MAX_NS', 'NANOSEC_MAX', 'NS_PER_SEC', 'SEC_MAX', 'SEC_MIN', 'STAMP_MAX_NS',
           'STAMP_MIN_NS', 'ns_to_pair', 'pair_to_ns', 'pair_to_sec', 'sec_to_ns',
           'sec_to_ns_checked']

# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Identification of the plant parameters from recordings (Sec. V-B of the paper).

* :mod:`.excitation` (no ROS): the open-loop voltage programs, the paper's
  sines and a PRBS, kept inside the actuator's clearance; the motor-alone
  set-up.
* :mod:`.fit` (no ROS): nonlinear least squares of J_m, b_m, the motor's and
  the worm shaft's friction and b_a from free-motion records, linear least
  squares of the clutch characteristic from engagement data; confidence
  intervals; the params file.
* :mod:`.scenario`: the programs played through ``plant_sim`` in lockstep time.

The command line is ``identify`` (:mod:`clutch_actuator.tools.identify`).
"""

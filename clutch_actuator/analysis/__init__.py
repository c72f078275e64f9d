# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Analysis of recorded bags: KPIs per engagement, the paper's figures and a Markdown report.

* :mod:`.bagdata` reads rosbag2 bags (sqlite3 or MCAP storage) into numpy
  arrays per topic and field with ``rosbags.highlevel.AnyReader``.
* :mod:`.description` describes each bag once: closed loop or not, ground truth
  present, engagements, which quantities move, the time origin.
* :mod:`.engagement` splits a recording into engagements and computes their
  KPIs with :mod:`clutch_actuator.core.kpi` (null where a KPI does not apply).
* :mod:`.rig` derives what the paper draws from its rig from what a rig measures:
  the stroke from the encoder, the worm-shaft friction from the motor side.
* :mod:`.report` draws Figs. 13-17 and Table II, each when the description meets
  its needs (else it says why), and writes ``metrics.json`` and ``report.md``.

The executable is ``analyze`` (:mod:`clutch_actuator.tools.analyze`).
"""

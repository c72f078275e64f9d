# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Analysis of recorded bags: KPIs per engagement, the paper's figures and a Markdown report.

* :mod:`.bagdata` reads rosbag2 bags (sqlite3 or MCAP storage) into numpy
  arrays per topic and field with ``rosbags.highlevel.AnyReader``.
* :mod:`.engagement` splits a recording into engagements and computes their
  KPIs with :mod:`clutch_actuator.core.kpi`.
* :mod:`.report` draws Figs. 13-17 and Table II and writes ``metrics.json``
  and ``report.md``.

The executable is ``analyze`` (:mod:`clutch_actuator.tools.analyze`).
"""

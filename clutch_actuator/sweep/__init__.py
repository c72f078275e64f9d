# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Design studies and robustness sweeps over the ROS-free closed loop.

:mod:`.design` turns ``--set``/``--samples`` into points, :mod:`.case` runs one
case into a result row, :mod:`.engine` maps the cases over a
``concurrent.futures.Executor`` (a local process pool or a Dask cluster),
:mod:`.results` writes the table (Parquet and CSV) and resumes, :mod:`.cli` is
the ``sweep`` executable. Nothing here imports rclpy.
"""

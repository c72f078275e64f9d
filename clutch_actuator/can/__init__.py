# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The CAN side of the actuator: frame layout, encoding, validation (no ROS needed).

:mod:`clutch_actuator.can.protocol` reads the DBC file
(``config/clutch_actuator.dbc``) and a mapping of logical names to its messages
and signals; :class:`~clutch_actuator.can.protocol.Protocol` encodes and
decodes frames, :class:`~clutch_actuator.can.protocol.Sender` adds alive
counters and checksums, :class:`~clutch_actuator.can.protocol.Receiver` checks
them and counts what it drops, and
:class:`~clutch_actuator.can.protocol.EncoderTracker` unwraps the encoder
counter into a continuous angle.
"""

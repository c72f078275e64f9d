# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Recording the graph's topics into rosbag2 bags with MCAP storage.

:mod:`clutch_actuator.recording.bag` is ROS-free: it writes bags from
serialized (CDR) messages with ``rosbags`` and recovers the bag of a killed
recorder with the ``mcap`` reader. The rclpy node that feeds it is
:mod:`clutch_actuator.nodes.recorder`.
"""

from clutch_actuator.recording.bag import (BagWriter, make_typestore, RecordingError, recover,
                                           RecoveryReport, SequenceTracker)

__all__ = ['BagWriter', 'RecordingError', 'RecoveryReport', 'SequenceTracker', 'make_typestore',
           'recover']

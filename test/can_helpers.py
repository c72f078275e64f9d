# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""Reading what a bridge put on a python-can bus, for the CAN tests."""

from clutch_actuator.can.protocol import COMMAND, FrameError


def commands(protocol, frames):
    """Decode the valid amplifier_command frames among ``frames`` (others are skipped)."""
    out = []
    for msg in frames:
        if msg.arbitration_id == protocol.frame_id(COMMAND) and not msg.is_error_frame:
            try:
                out.append(protocol.decode(msg, expect=COMMAND))
            except FrameError:
                continue
    return out


def drain(bus):
    """Return every frame waiting on ``bus``."""
    out = []
    while True:
        msg = bus.recv(timeout=0.0)
        if msg is None:
            return out
        out.append(msg)

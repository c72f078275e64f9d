# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
How a parameter override is named, for the closed loop and the sweep alike (ROS-free).

``model.x`` sets the parameter for every node that reads it (as the params file's
``/**`` block); ``plant_sim:model.x`` for that node alone (ROS's
``-p node:name:=value``); ``model.x*`` scales the value the node would take (a
number, or each element of a list) instead of setting it.
"""

NODES = ('plant_sim', 'controller', 'supervisor')
"""The graph's nodes a qualified name may address, and whose parameters the closed loop reads."""

FACTOR = '*'
"""Suffix of an override key that scales the value instead of setting it: ``name*``."""


def split_name(key):
    """
    Return ``(node or None, name, factor)`` of an override key.

    ``node`` is whatever stands before the last ``:`` (not checked here); ``factor`` is
    True for a key ending in :data:`FACTOR`, whose ``name`` is given without it.
    """
    node, colon, name = key.rpartition(':')
    factor = name.endswith(FACTOR)
    return (node if colon else None), name[:-len(FACTOR)] if factor else name, factor

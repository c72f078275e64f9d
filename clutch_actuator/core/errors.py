# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
One exception hierarchy for the project, rooted at :class:`ClutchActuatorError`.

Messages name what was wrong: the parameter, its value and what was expected.
"""


class ClutchActuatorError(Exception):
    """Base of every error the project raises on purpose."""


class ParameterError(ClutchActuatorError, ValueError):
    """A parameter is missing, non-finite, of the wrong type or out of range."""

    def __init__(self, name, value, expected):
        self.name = name
        self.value = value
        self.expected = expected
        super().__init__(f'parameter {name!r} = {value!r}: expected {expected}')


class DesignError(ClutchActuatorError, ValueError):
    """A parameter set describes a mechanism that violates a design condition."""


class ConfigError(ClutchActuatorError, ValueError):
    """A configuration file cannot be read or has the wrong structure."""

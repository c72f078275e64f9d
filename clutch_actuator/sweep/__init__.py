# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""Design studies and robustness sweeps: the closed loop mapped over parameter spaces."""

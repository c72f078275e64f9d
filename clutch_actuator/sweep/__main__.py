# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""``python -m clutch_actuator.sweep``: the ``sweep`` executable."""

import sys

from clutch_actuator.sweep.cli import main

if __name__ == '__main__':
    sys.exit(main())

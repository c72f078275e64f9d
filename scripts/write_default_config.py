# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Rewrite the ``model`` block of ``config/clutch_actuator.yaml`` from the dataclass defaults.

Run after changing a default in ``clutch_actuator/core/params.py``:
``.venv/bin/python scripts/write_default_config.py``. Everything in the file
outside the model block (node blocks) is kept.
"""

from pathlib import Path
import sys

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from clutch_actuator.core.config import to_yaml  # noqa: E402

BEGIN = '    model:\n'
END = '    # end of model\n'


def main():
    path = ROOT / 'config' / 'clutch_actuator.yaml'
    text = path.read_text()
    start = text.index(BEGIN) + len(BEGIN)
    stop = text.index(END, start)
    path.write_text(text[:start] + to_yaml() + text[stop:])
    print(f'wrote the model block of {path}')


if __name__ == '__main__':
    main()

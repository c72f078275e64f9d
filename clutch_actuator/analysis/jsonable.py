# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""One conversion of results (numpy scalars and arrays, NaN) into what ``json`` writes."""

import math

import numpy as np


def jsonable(obj):
    """
    Return ``obj`` with numpy values as Python ones and non-finite floats as None.

    Dicts (keys as strings), lists, tuples and arrays are converted element by element;
    anything else is returned as it is.
    """
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, np.ndarray)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    return obj

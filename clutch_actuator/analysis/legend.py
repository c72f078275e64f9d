# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""One legend per figure: the labelled artists of all its axes, each label once."""


def legend_entries(axes):
    """Return (handles, labels) of the labelled artists of ``axes``, the first of each label."""
    handles, labels = [], []
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            if label not in labels:
                handles.append(handle)
                labels.append(label)
    return handles, labels

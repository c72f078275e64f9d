# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""package.xml declares what clutch_actuator imports; requirements/ros-pip.txt pins the rest."""

import ast
from importlib.metadata import distribution, PackageNotFoundError
from pathlib import Path
import re
import sys
import xml.etree.ElementTree as ET

from packaging.requirements import Requirement
import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / 'clutch_actuator'

# Every third-party top-level import of clutch_actuator/ -> (the key package.xml
# declares, the PyPI distribution the development venv pins, or None for a ROS
# package). Keys as in ros/rosdistro rosdep/python.yaml (looked up at 8468e88):
# the apt-backed python3-* keys and the pip-backed ones (*-pip, mcap-ros2-support).
# A new import needs its line here and its key in package.xml.
IMPORTS = {
    'rclpy': ('rclpy', None),
    'ament_index_python': ('ament_index_python', None),
    'builtin_interfaces': ('builtin_interfaces', None),
    'action_msgs': ('action_msgs', None),
    'diagnostic_msgs': ('diagnostic_msgs', None),
    'lifecycle_msgs': ('lifecycle_msgs', None),
    'rcl_interfaces': ('rcl_interfaces', None),
    'rosgraph_msgs': ('rosgraph_msgs', None),
    'sensor_msgs': ('sensor_msgs', None),
    'std_msgs': ('std_msgs', None),
    'clutch_actuator_interfaces': ('clutch_actuator_interfaces', None),
    'numpy': ('python3-numpy', 'numpy'),
    'scipy': ('python3-scipy', 'scipy'),
    'numba': ('python3-numba', 'numba'),
    'yaml': ('python3-yaml', 'PyYAML'),
    'matplotlib': ('python3-matplotlib', 'matplotlib'),
    'tqdm': ('python3-tqdm', 'tqdm'),
    'can': ('python3-can', 'python-can'),
    'cantools': ('python3-cantools-pip', 'cantools'),
    'crccheck': ('python-crccheck-pip', 'crccheck'),
    'rosbags': ('python3-rosbags-pip', 'rosbags'),
    # No key installs mcap alone; the mcap-ros2-support distribution requires it.
    'mcap': ('mcap-ros2-support', 'mcap'),
}

# Imports that no rosdep key installs (none in ros/rosdistro rosdep/python.yaml at
# 8468e88), with their PyPI distribution: package.xml cannot declare them;
# requirements/ros-pip.txt pins them with the pip keys' packages (README).
# pyarrow, dask and distributed: the sweep executable (results table, Dask engine).
NO_KEY = {'foxglove': 'foxglove-sdk', 'pyarrow': 'pyarrow', 'dask': 'dask',
          'distributed': 'distributed'}

# Keys whose rosdep rule installs from PyPI, with the distribution each names.
PIP_KEYS = {'python3-cantools-pip': 'cantools', 'python-crccheck-pip': 'crccheck',
            'python3-rosbags-pip': 'rosbags', 'mcap-ros2-support': 'mcap-ros2-support'}

# Declared runtime dependencies that no import names, and what needs them.
INDIRECT = {
    'ros2launch': 'launch/*.launch.xml (ros2 launch)',
    'launch_xml': 'launch/*.launch.xml (the XML front end)',
    'launch_ros': 'launch/*.launch.xml (<node>)',
}


def canonical(name):
    """Return a distribution name as PyPI compares them (PEP 503)."""
    return re.sub(r'[-_.]+', '-', name).lower()


def runtime_dependencies():
    root = ET.parse(ROOT / 'package.xml').getroot()
    return {e.text.strip() for e in root if e.tag in ('depend', 'exec_depend')}


def imports():
    """Yield (top-level module, 'file:line', full module) of every absolute import."""
    for path in sorted(PACKAGE.rglob('*.py')):
        tree = ast.parse(path.read_text(), filename=str(path))
        where = path.relative_to(ROOT)
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                for alias in node.names:
                    yield alias.name.split('.')[0], f'{where}:{node.lineno}', alias.name
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                yield node.module.split('.')[0], f'{where}:{node.lineno}', node.module


def third_party_imports():
    return [(top, where, full) for top, where, full in imports()
            if top not in sys.stdlib_module_names and top not in ('clutch_actuator', *NO_KEY)]


def pins(path):
    out = {}
    for line in path.read_text().splitlines():
        line = line.split('#')[0].strip()
        if line:
            name, _, version = line.partition('==')
            out[canonical(name)] = version
    return out


def test_package_xml_is_format_3_for_this_package():
    root = ET.parse(ROOT / 'package.xml').getroot()
    assert root.tag == 'package' and root.get('format') == '3'
    assert root.findtext('name') == 'clutch_actuator'
    assert root.find('export/build_type').text == 'ament_python'


def test_every_third_party_import_has_a_declared_dependency():
    found = third_party_imports()
    assert {top for top, _, _ in found} >= {'rclpy', 'numpy', 'can'}   # the walk sees them
    unmapped = sorted({f'{top} ({where})' for top, where, _ in found if top not in IMPORTS})
    assert not unmapped, ('imports without an entry in IMPORTS of test_package_xml.py (add its '
                          'rosdep key to package.xml and the mapping here): ' +
                          ', '.join(unmapped))
    declared = runtime_dependencies()
    missing = sorted({f'{IMPORTS[top][0]} (for import {top}, {where})'
                      for top, where, _ in found if IMPORTS[top][0] not in declared})
    assert not missing, 'package.xml lacks: ' + ', '.join(missing)


def test_every_declared_runtime_dependency_is_needed():
    used = {IMPORTS[top][0] for top, _, _ in third_party_imports()}
    unused = sorted(runtime_dependencies() - used - set(INDIRECT))
    assert not unused, f'package.xml declares dependencies nothing needs: {unused}'
    modules = {full for _, _, full in imports()}
    assert 'rclpy.lifecycle' in modules     # lifecycle_msgs
    assert list((ROOT / 'launch').glob('*.launch.xml'))     # the launch packages
    assert set(INDIRECT) <= runtime_dependencies()


def test_message_types_named_in_strings_are_declared():
    declared = runtime_dependencies()
    named = set()
    for path in PACKAGE.rglob('*.py'):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Constant) and isinstance(node.value, str):
                match = re.fullmatch(r'([a-z][a-z0-9_]*)/(msg|srv|action)/[A-Z]\w*', node.value)
                if match:
                    named.add(match.group(1))
    assert {'sensor_msgs', 'diagnostic_msgs'} <= named
    assert named <= declared, sorted(named - declared)


def test_pip_keys_are_pinned_in_ros_pip_txt_as_in_constraints():
    ros_pip = pins(ROOT / 'requirements' / 'ros-pip.txt')
    constraints = pins(ROOT / 'requirements' / 'constraints.txt')
    assert {canonical(d) for d in list(PIP_KEYS.values()) + list(NO_KEY.values())} <= \
        set(ros_pip)
    differing = {name: (version, constraints.get(name)) for name, version in ros_pip.items()
                 if constraints.get(name) != version}
    assert not differing, f'ros-pip.txt and constraints.txt disagree: {differing}'
    declared_pip = {key for key in runtime_dependencies() if key in PIP_KEYS}
    assert declared_pip == set(PIP_KEYS)


def test_ros_pip_txt_holds_exactly_what_the_pip_keys_need_beyond_apt():
    """Installed with --no-deps, ros-pip.txt must be closed over its own requirements."""
    apt = {canonical(dist) for key, dist in IMPORTS.values()
           if dist is not None and key not in PIP_KEYS}
    closure = set()
    todo = [canonical(d) for d in list(PIP_KEYS.values()) + list(NO_KEY.values())]
    while todo:
        name = todo.pop()
        if name in closure or name in apt:
            continue
        try:
            dist = distribution(name)
        except PackageNotFoundError:
            pytest.fail(f'{name} is not installed in the development venv (make setup)')
        closure.add(name)
        for text in dist.requires or []:
            requirement = Requirement(text)
            if requirement.marker is None or requirement.marker.evaluate({'extra': ''}):
                todo.append(canonical(requirement.name))
    assert set(pins(ROOT / 'requirements' / 'ros-pip.txt')) == closure


def test_every_python_dependency_is_in_the_development_requirements():
    listed = {canonical(line.split('==')[0].strip())
              for line in (ROOT / 'requirements' / 'requirements.in').read_text().splitlines()
              if line.strip() and not line.startswith('#')}
    constraints = pins(ROOT / 'requirements' / 'constraints.txt')
    for key, dist in list(IMPORTS.values()) + [(None, d) for d in NO_KEY.values()]:
        if dist is None:
            continue
        assert canonical(dist) in listed or canonical(dist) in constraints, dist
        assert canonical(dist) in constraints, f'{dist} is not pinned in constraints.txt'

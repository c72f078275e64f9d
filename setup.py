# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""ament_python build of the clutch_actuator package."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'clutch_actuator'

# One console script per executable; `ros2 run clutch_actuator <name>` finds
# them in lib/clutch_actuator (see setup.cfg).
EXECUTABLES = {
    'plant_sim': 'clutch_actuator.nodes.plant_sim:main',
    'controller': 'clutch_actuator.nodes.controller:main',
    'supervisor': 'clutch_actuator.nodes.supervisor:main',
    'bringup': 'clutch_actuator.nodes.bringup:main',
    'demo': 'clutch_actuator.tools.demo:main',
    'design': 'clutch_actuator.tools.design:main',
    'engage': 'clutch_actuator.tools.engage:main',
    'lifecycle': 'clutch_actuator.tools.lifecycle:main',
    'analyze': 'clutch_actuator.tools.analyze:main',
    'recorder': 'clutch_actuator.nodes.recorder:main',
    'live_view': 'clutch_actuator.nodes.live_view:main',
    'identify': 'clutch_actuator.tools.identify:main',
    'identification': 'clutch_actuator.nodes.identification:main',
    'can_bridge': 'clutch_actuator.nodes.can_bridge:main',
    'amplifier_emulator': 'clutch_actuator.nodes.amplifier_emulator:main',
    'can_hub': 'clutch_actuator.can.hub:main',
    'sweep': 'clutch_actuator.sweep.cli:main',
    'sweep_report': 'clutch_actuator.sweep.report:main',
    'tcu_series': 'clutch_actuator.tcu_series:main',
}

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*', 'bench', 'tools']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.xml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='clutch_actuator maintainers',
    maintainer_email='clutch-actuator@example.com',
    description='HIL node graph for a self-energizing electromechanical clutch actuator.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [f'{name} = {target}' for name, target in EXECUTABLES.items()],
    },
)

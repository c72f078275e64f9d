# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""scripts/env.sh keeps the user's ROS domain, so every shell of one user meets the others."""

import os
from pathlib import Path
import subprocess

import pytest

ROOT = Path(__file__).resolve().parent.parent


def sourced(env, interactive=False):
    script = f'source {ROOT / "scripts" / "env.sh"} && echo "domain=${{ROS_DOMAIN_ID-unset}}"'
    args = ['bash', '-i', '-c', script] if interactive else ['bash', '-c', script]
    return subprocess.run(args, env=env, capture_output=True, text=True, timeout=60)


@pytest.mark.parametrize('domain', ['7', '0'])
def test_the_users_domain_is_kept(domain):
    env = {k: v for k, v in os.environ.items() if k != 'ROS_DOMAIN_ID'}
    env['ROS_DOMAIN_ID'] = domain
    result = sourced(env, interactive=True)
    assert result.returncode == 0, result.stderr
    assert f'domain={domain}' in result.stdout
    assert f'ROS domain {domain} (from ROS_DOMAIN_ID)' in result.stderr


def test_unset_means_the_ros_default_and_says_so():
    env = {k: v for k, v in os.environ.items() if k != 'ROS_DOMAIN_ID'}
    result = sourced(env, interactive=True)
    assert 'domain=unset' in result.stdout
    assert 'ROS domain 0 (ROS default' in result.stderr
    quiet = sourced(env)                        # scripts and `make` stay silent
    assert 'ROS domain' not in quiet.stderr and 'domain=unset' in quiet.stdout

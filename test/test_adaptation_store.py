# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""The learnt clutch state's file: round trip, and every bad file giving the defaults."""

import json

from clutch_actuator.core import adaptation
from clutch_actuator.core.adaptation import LearntState
from clutch_actuator.core.params import ModelParams
from clutch_actuator.core.supervisor import SupervisorConfig
from hypothesis import given, HealthCheck, settings, strategies as st
import pytest

PARAMS = ModelParams()
CONFIG = SupervisorConfig()
DEFAULTS = adaptation.defaults(PARAMS, CONFIG)


def test_the_defaults_are_the_calibration():
    assert DEFAULTS == LearntState(CONFIG.kiss_position_nominal,
                                   PARAMS.clutch.friction_coefficient, 0)


def test_a_saved_state_loads_back_as_it_was(tmp_path):
    path = tmp_path / 'clutch.json'
    state = LearntState(0.137, 0.3512, 12)
    adaptation.save(path, state)
    assert adaptation.load(path, PARAMS, CONFIG) == (state, '')
    assert not (tmp_path / 'clutch.json.tmp').exists()
    data = json.loads(path.read_text())
    assert data['format'] == adaptation.FORMAT and data['version'] == adaptation.VERSION


def test_a_missing_file_gives_the_defaults_and_says_so(tmp_path):
    state, warning = adaptation.load(tmp_path / 'none.json', PARAMS, CONFIG)
    assert state == DEFAULTS
    assert warning == f'{tmp_path / "none.json"}: no learnt clutch state yet: starting from ' \
        'the calibration'


@pytest.mark.parametrize('content, problem', [
    (b'\x00\xff\xfe garbage', 'not JSON'),
    (b'{"format": "clutch_actuator learnt clutch state", "version": 1, "kiss_p', 'not JSON'),
    (b'[1, 2, 3]', 'expected an object, got list'),
    (b'{"format": "something else", "version": 1}', "format 'something else'"),
    (b'{"format": "clutch_actuator learnt clutch state", "version": 2}', 'version 2'),
    (b'{"format": "clutch_actuator learnt clutch state", "version": 1, '
     b'"kiss_position": "0.1", "friction_coefficient": 0.38, "engagements": 1}',
     "kiss_position: expected a finite float, got '0.1'"),
    (b'{"format": "clutch_actuator learnt clutch state", "version": 1, '
     b'"kiss_position": NaN, "friction_coefficient": 0.38, "engagements": 1}',
     'kiss_position: expected a finite float, got nan'),
    (b'{"format": "clutch_actuator learnt clutch state", "version": 1, '
     b'"kiss_position": 0.1, "friction_coefficient": 0.38, "engagements": 1.5}',
     'engagements: expected a finite int, got 1.5'),
    (b'{"format": "clutch_actuator learnt clutch state", "version": 1, '
     b'"kiss_position": 0.1, "friction_coefficient": true, "engagements": 1}',
     'friction_coefficient: expected a finite float, got True'),
])
def test_a_corrupt_file_gives_the_defaults_and_a_warning_naming_it(tmp_path, content, problem):
    path = tmp_path / 'clutch.json'
    path.write_bytes(content)
    state, warning = adaptation.load(path, PARAMS, CONFIG)
    assert state == DEFAULTS
    assert warning.startswith(f'{path}: learnt clutch state ignored, ')
    assert problem in warning and warning.endswith('starting from the calibration')


@pytest.mark.parametrize('state, problem', [
    (LearntState(0.0, 0.9, 3), 'friction_coefficient 0.9 outside [0.27, 0.45] -'),
    (LearntState(0.0, 0.2, 3), 'friction_coefficient 0.2 outside [0.27, 0.45] -'),
    (LearntState(5.0, 0.38, 3), 'kiss_position 5.0 outside [-1, 1] rad'),
    (LearntState(0.0, 0.38, -1), 'engagements -1 outside'),
])
def test_a_state_outside_the_parameter_ranges_is_refused(tmp_path, state, problem):
    path = tmp_path / 'clutch.json'
    adaptation.save(path, state)
    loaded, warning = adaptation.load(path, PARAMS, CONFIG)
    assert loaded == DEFAULTS
    assert warning.startswith(f'{path}: learnt clutch state refused, {problem}')


def test_an_unreadable_path_gives_the_defaults(tmp_path):
    state, warning = adaptation.load(tmp_path, PARAMS, CONFIG)     # a directory
    assert state == DEFAULTS
    assert warning.startswith(f'{tmp_path}: cannot read the learnt clutch state')


def test_reset_writes_the_calibration(tmp_path):
    path = tmp_path / 'clutch.json'
    adaptation.save(path, LearntState(0.2, 0.3, 40))
    assert adaptation.reset(path, PARAMS, CONFIG) == DEFAULTS
    assert adaptation.load(path, PARAMS, CONFIG) == (DEFAULTS, '')


def test_a_save_that_fails_leaves_the_old_state(tmp_path, monkeypatch):
    path = tmp_path / 'clutch.json'
    adaptation.save(path, LearntState(0.2, 0.3, 40))

    def no_space(*args):
        raise OSError(28, 'No space left on device')
    monkeypatch.setattr(adaptation.os, 'replace', no_space)
    with pytest.raises(OSError, match='No space left'):
        adaptation.save(path, LearntState(0.1, 0.4, 41))
    assert adaptation.load(path, PARAMS, CONFIG) == (LearntState(0.2, 0.3, 40), '')


@settings(max_examples=300, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(content=st.one_of(
    st.binary(max_size=200),
    st.dictionaries(st.sampled_from(['format', 'version', 'kiss_position',
                                     'friction_coefficient', 'engagements']),
                    st.one_of(st.none(), st.booleans(), st.integers(), st.floats(),
                              st.text(max_size=5)), max_size=5).map(
        lambda d: json.dumps({'format': adaptation.FORMAT, 'version': 1, **d}).encode())))
def test_whatever_the_file_holds_load_gives_a_state_within_the_limits(tmp_path, content):
    path = tmp_path / 'fuzz.json'
    path.write_bytes(content)
    state, warning = adaptation.load(path, PARAMS, CONFIG)
    assert adaptation.check(state, PARAMS, CONFIG) == ''
    assert (state == DEFAULTS) or warning == ''

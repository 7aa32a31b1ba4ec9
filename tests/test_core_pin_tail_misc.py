"""
Core (no ROS): what the mutation run's expensive end found unpinned outside identification.

The scenario reader's messages for a folder and an unreadable path (docs/errors.md: the
message names the file and what is wrong), written out in full.
"""
import re

import pytest
from sea_adrc_ros.core.errors import InputError
from sea_adrc_ros.core.scenario import read_scenario_yaml


def test_reading_a_folder_as_a_scenario_names_it(tmp_path):
    expected = f'{tmp_path}: is a folder, not a scenario file'
    with pytest.raises(InputError, match=f'^{re.escape(expected)}$'):
        read_scenario_yaml(tmp_path)


def test_reading_below_a_file_names_the_path_and_the_reason(tmp_path):
    # a path through a regular file: NotADirectoryError, an OSError other than "not found"
    plain = tmp_path / 'plain.yaml'
    plain.write_text('a: 1\n')
    expected = f'{plain / "x.yaml"}: cannot read: Not a directory'
    with pytest.raises(InputError, match=f'^{re.escape(expected)}$'):
        read_scenario_yaml(plain / 'x.yaml')


@pytest.mark.parametrize('text, where', [
    ('a: 1\n  b: 2\n', 'at line 2, column 4: mapping values are not allowed here'),
    ('a: 1\nb: [1, 2\n', "at line 3, column 1: expected ',' or ']', but got '<stream end>'"),
    ('a:\n\tb: 1\n', "at line 2, column 1: found character '\\t' that cannot start any token"
                     ' (YAML does not allow tabs for indentation)'),
])
def test_invalid_yaml_is_named_with_its_line_column_and_problem(tmp_path, text, where):
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    with pytest.raises(InputError) as caught:
        read_scenario_yaml(path)
    assert str(caught.value) == f'{path}: not valid YAML {where}'

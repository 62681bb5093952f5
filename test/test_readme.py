"""The README's parameter tables are the declared tables: names, types and defaults."""

import os
import re

import pytest

from shaped_cmd_ros.config import PLANT_PARAMS, SHAPER_PARAMS, XY_SHAPER_PARAMS

README = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                      'README.md')


def table(heading: str) -> dict:
    """Return {name: (type, default)} of the first table after ``heading``."""
    text = open(README, encoding='utf-8').read()
    after = text[text.index(heading):]
    rows = {}
    for line in after.splitlines()[1:]:
        m = re.match(r'\| `([a-z_]+)` \| ([a-z\[\]]+) \| ([^|]+) \|', line)
        if m:
            rows[m.group(1)] = (m.group(2), m.group(3).strip())
        elif rows and not line.startswith('|'):
            break
    return rows


def shown(default) -> str:
    """Return a default as the README writes it."""
    if default is None:
        return 'required'
    if isinstance(default, bool):
        return str(default).lower()
    if isinstance(default, str):
        return f'`{default}`'
    if isinstance(default, list):
        return f'`{default}`'
    return repr(default)


@pytest.mark.parametrize('heading, params', [
    ('### `shaper` (and `design`)', SHAPER_PARAMS),
    ('### `shaper_xy` (and `design --goal-xy`)', XY_SHAPER_PARAMS),
    ('### `plant`', PLANT_PARAMS)])
def test_the_parameter_tables_are_the_declared_ones(heading, params):
    rows = table(heading)
    assert set(rows) == {p.name for p in params}
    for p in params:
        assert rows[p.name] == (p.kind, shown(p.default)), p.name

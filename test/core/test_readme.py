"""The README's Python examples run as written and print what the README says they print.

Each ```python block runs on its own; trailing ``# `` comment lines after the code are the
output the block must print (a block without them must only run)."""

import contextlib
import io
import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[2] / 'README.md'


def python_blocks(text):
    return re.findall(r'^```python\n(.*?)^```$', text, flags=re.M | re.S)


def expected_output(block):
    lines = block.rstrip('\n').split('\n')
    tail = []
    while lines and lines[-1].startswith('# '):
        tail.insert(0, lines.pop()[2:])
    return '\n'.join(tail) + '\n' if tail else None


BLOCKS = python_blocks(README.read_text(encoding='utf-8'))


def test_the_readme_has_python_examples():
    assert BLOCKS, 'no ```python block found in README.md'


def test_expected_output_is_the_trailing_comments():
    assert expected_output('x = 1  # not output\nprint(x)\n# 1\n# 2\n') == '1\n2\n'
    assert expected_output('print(1)\n') is None


@pytest.mark.parametrize('block', BLOCKS, ids=[f'block{i}' for i in range(len(BLOCKS))])
def test_readme_python_example(block):
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(block, str(README), 'exec'), {'__name__': '__readme__'})  # noqa: S102
    expected = expected_output(block)
    if expected is not None:
        assert out.getvalue() == expected

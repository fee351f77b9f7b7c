"""The README's Python examples run as written."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_readme_has_examples():
    assert len(BLOCKS) >= 4


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_readme_example_runs(index, capsys):
    exec(compile(BLOCKS[index], f"README.md[python block {index}]", "exec"), {})


DOCS_BLOCKS = re.findall(r"```python\n(.*?)```", (README.parent / "docs" / "aggregators.md").read_text(), flags=re.S)


@pytest.mark.parametrize("index", range(len(DOCS_BLOCKS)))
def test_docs_aggregator_examples_run(index):
    exec(compile(DOCS_BLOCKS[index], f"docs/aggregators.md[python block {index}]", "exec"), {})

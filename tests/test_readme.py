"""The README's Python examples run as written, and its results table is current."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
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


def test_the_results_table_is_generated_from_the_committed_results():
    """The README's results table equals what `soc-bench table --update README.md` builds now."""
    from baselines.bench.report import results_table, table_region

    text = README.read_text()
    start, end, folders = table_region(text)
    assert folders, "the table marker names no results folder"
    expected = results_table([ROOT / f for f in folders], link_root=ROOT)
    assert text[start:end].strip() == expected.strip(), "stale: run `soc-bench table --update README.md`"


def test_table_command_refuses_a_folder_that_is_not_a_results_folder(tmp_path, capsys):
    from baselines.bench.cli import main

    assert main(["table", str(tmp_path)]) == 2
    assert "not a soc-bench results folder" in capsys.readouterr().err
    (tmp_path / "config.json").write_text("{not json")
    assert main(["table", str(tmp_path)]) == 2
    assert main(["table", "--update", str(tmp_path / "missing.md")]) == 2

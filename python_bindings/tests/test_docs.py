"""Documentation that runs: every ``sh``/``bash``/``python`` block of README.md,
python_bindings/README.md, docs/*.md and CONTRIBUTING.md, one test per block, in order within
each file, in a scratch copy of the working tree (``docblocks.py`` explains the annotations), and
tests that the harness fails when a block breaks.
"""

from __future__ import annotations

import pathlib
from typing import Dict, Iterator, List

import pytest

import docblocks
from docblocks import REPO, Block, DocError, Session, parse, run_document, summary


def _blocks() -> List[Block]:
    out = []
    for path in docblocks.documents():
        for block in parse((REPO / path).read_text(encoding="utf-8"), path):
            if block.kind is not None or block.skip is not None:
                out.append(block)
    return out


BLOCKS = _blocks()


@pytest.fixture(scope="module")
def sessions() -> Iterator[Dict[str, Session]]:
    """One scratch copy per document, made when its first block runs."""
    made: Dict[str, Session] = {}
    yield made
    for s in made.values():
        s.close()


@pytest.mark.parametrize("block", BLOCKS, ids=[f"{b.name}-{b.lang or 'text'}" for b in BLOCKS])
def test_block(block: Block, sessions: Dict[str, Session]) -> None:
    """The block runs (or writes its file) and gives its stated output."""
    if block.skip is not None:
        outcome = docblocks.Outcome(block, "skipped", block.skip)
    else:
        if block.path not in sessions:
            sessions[block.path] = Session(block.path)
        outcome = sessions[block.path].run(block)
    docblocks.RESULTS.append(outcome)
    if outcome.status == "skipped":
        pytest.skip(f"{block.name}: {outcome.detail}")
    if outcome.status == "failed":
        pytest.fail(f"{block.name} ({block.lang}) failed: {outcome.detail}", pytrace=False)


def test_every_document_has_runnable_blocks() -> None:
    """The collection sees the documents (a glob or fence regression would silently test less)."""
    paths = {b.path for b in BLOCKS if b.kind in ("sh", "python")}
    for doc in ("README.md", "python_bindings/README.md", "docs/STUDIES.md", "docs/PLUGINS.md",
                "docs/EXPORT.md", "docs/REPRODUCTION.md", "docs/PERFORMANCE.md",
                "CONTRIBUTING.md"):
        assert doc in paths, doc
    assert all(b.skip.strip() for b in BLOCKS if b.skip is not None)


# --- the harness itself ----------------------------------------------------------------------

DOC = """\
Intro.

```sh
export FOO=bar
mkdir -p sub && cd sub
echo made > made.txt
```

<!-- test: env ONLY_HERE=1 -->
```bash
test "$FOO" = bar
test "$(basename "$PWD")" = sub
test "$ONLY_HERE" = 1
printf 'a 1\\nb 2\\n'
```

<!-- test: output -->
```text
a 1
b ...
```

<!-- test: file notes/x.py -->
```python
VALUE = 41
```

```python
import os, sys
sys.path.insert(0, "notes")
from x import VALUE
assert os.environ.get("ONLY_HERE") is None and open("made.txt").read() == "made\\n"
print(VALUE + 1)
```

<!-- test: output -->
```
42
```

```python
>>> 6 * 7
42
```

<!-- test: skip needs a robot -->
```sh
false
```

```toml
not = "run"
```
"""


@pytest.fixture()
def fake_root(tmp_path: pathlib.Path) -> pathlib.Path:
    root = tmp_path / "repo"
    root.mkdir()
    (root / "hello.txt").write_text("hi\n")
    return root


def _run(text: str, root: pathlib.Path) -> List[docblocks.Outcome]:
    return list(run_document("doc.md", root=root, text=text))


def test_harness_runs_a_good_document(fake_root: pathlib.Path) -> None:
    """State carries between blocks, `env` does not, outputs compare, files are written."""
    outs = _run(DOC, fake_root)
    assert [o.status for o in outs] == [
        "passed", "passed", "not run", "written", "passed", "not run", "passed", "skipped",
        "not run",
    ], [(o.block.name, o.status, o.detail) for o in outs]
    text = summary(outs)
    assert "doc.md: 4 run (4 passed, 0 failed), 1 skipped, 1 files written" in text
    skip = next(b for b in parse(DOC, "doc.md") if b.skip)
    assert f"skipped {skip.name}: needs a robot" in text


@pytest.mark.parametrize(
    "old, new, failing, why",
    [
        ('test "$FOO" = bar', 'test "$FOO" = baz', 'test "$ONLY_HERE"', "exit status 1"),
        ("b ...", "c ...", "printf", "output differs from the stated output"),
        ("print(VALUE + 1)", "print(VALUE + 2)", "print(VALUE", "output differs"),
        ("from x import VALUE", "from x import VALUES", "print(VALUE", "ImportError"),
        (">>> 6 * 7\n42", ">>> 6 * 7\n43", ">>> 6 * 7", "Expected:"),
    ],
)
def test_harness_fails_a_broken_document(
    fake_root: pathlib.Path, old: str, new: str, failing: str, why: str
) -> None:
    """A broken command, a wrong stated output or a failing script fails its block (`failing`:
    a snippet of it), and the blocks after it are not run."""
    assert old in DOC
    broken = DOC.replace(old, new)
    failing = next(b.name for b in parse(broken, "doc.md") if failing in b.code and b.kind)
    outs = _run(broken, fake_root)
    failed = [o for o in outs if o.status == "failed"]
    assert [o.block.name for o in failed] == [failing]
    assert why in failed[0].detail, failed[0].detail
    after = [o for o in outs if o.block.line > failed[0].block.line and o.block.kind]
    assert after and all(o.status == "skipped" for o in after)
    assert "1 failed" in summary(outs)


def test_a_broken_copy_of_a_real_document_fails() -> None:
    """The low-gain check of docs/REPRODUCTION.md, run for real with the release CLI: as written
    it passes; with a wrong stated number, or a bracketed optional argument, it fails."""
    text = (REPO / "docs/REPRODUCTION.md").read_text(encoding="utf-8")
    start = text.index("```sh\nprintf '[controller]")
    end = text.index("```\n", text.index("<!-- test: output -->", start) + 30) + 4
    excerpt = text[start:end]
    assert "64.076" in excerpt
    for doc, ok in [
        (excerpt, True),
        (excerpt.replace("64.076", "64.077"), False),
        (excerpt.replace("--scenario test", "--scenario test [--json]"), False),
    ]:
        outs = list(run_document("docs/REPRODUCTION.md", text=doc))
        assert [o.status for o in outs] == (["passed", "not run"] if ok else ["failed", "not run"])


def test_the_zero_shot_table_of_reproduction_is_the_committed_boards() -> None:
    """docs/REPRODUCTION.md's zero-shot table is what ``scripts/zero_shot.py`` makes of the
    committed board, row for row (a regenerated board without the section rewritten fails)."""
    import subprocess
    import sys

    out = subprocess.run(
        [sys.executable, "scripts/zero_shot.py", "leaderboard/leaderboard.json",
         "leaderboard/runs.jsonl"],
        cwd=REPO, capture_output=True, text=True, check=True,
    ).stdout
    rows = [line for line in out.splitlines() if line.startswith("| ")]
    assert len(rows) >= 6, out
    text = (REPO / "docs/REPRODUCTION.md").read_text(encoding="utf-8")
    for line in rows:
        assert line in text, f"docs/REPRODUCTION.md lacks the board's row {line!r}"


@pytest.mark.parametrize(
    "text, message",
    [
        ("<!-- test: skip -->\n```sh\ntrue\n```\n", "needs a reason"),
        ("<!-- test: frobnicate -->\n```sh\ntrue\n```\n", "unknown test directive"),
        ("<!-- test: skip x -->\nprose\n```sh\ntrue\n```\n", "right before a fence"),
        ("<!-- test: output -->\n```\nx\n```\n", "no runnable block before it"),
        ("```sh\ntrue\n", "unclosed code fence"),
        ("<!-- test: env NOEQUALS -->\n```sh\ntrue\n```\n", "NAME=VALUE"),
    ],
)
def test_bad_annotations_are_errors(text: str, message: str) -> None:
    with pytest.raises(DocError, match=message):
        parse(text, "bad.md")

"""Documentation that runs: extract the fenced code blocks of the project's Markdown and run them.

Used by ``test_docs.py`` (one pytest item per block) and runnable by hand::

    .venv/bin/python python_bindings/tests/docblocks.py               # every documented file
    .venv/bin/python python_bindings/tests/docblocks.py docs/EXPORT.md

Every fenced ``sh``/``bash``/``python`` block of :data:`DOCUMENTS` (README.md,
python_bindings/README.md, docs/*.md, CONTRIBUTING.md) runs, in order within its
file, in a scratch copy of the working tree (one per file), the way a reader pastes them:

- a shell block runs with ``bash -euo pipefail``; exported variables and the working directory
  carry over to the next shell or Python block of the same file, as in one terminal;
- a Python block runs as a script of its own (``python block.py`` in the current directory), so
  it must import what it uses and guard worker-spawning code with ``if __name__ == "__main__":``;
  a block made of ``>>>`` examples runs through :mod:`doctest` instead.

An HTML comment on the line(s) just before a fence annotates the block (several directives may
share one comment, separated by ``;``; a ``skip`` takes the rest of the comment as its reason):

- ``<!-- test: skip REASON -->``: not run; the reason is reported with the skip count;
- ``<!-- test: env NAME=VALUE ... -->``: extra environment variables for this block only;
- ``<!-- test: file PATH -->`` / ``<!-- test: append PATH -->``: the block (any language) is a
  file the reader writes or extends (relative to the current directory); nothing runs;
- ``<!-- test: output -->``: the block is the stated output of the previous runnable block,
  compared with its stdout by doctest's checker (``...`` matches anything, whitespace runs are
  equal);
- ``<!-- test: timeout SECONDS -->``: instead of the default 600 s.

Tools: pytest collects (``test_docs.py``: one parametrized item per block, so ``-k`` selects,
``-rs`` lists the skip reasons), :mod:`doctest` checks stated outputs (its ``OutputChecker``) and
runs ``>>>`` blocks, bash and python run the rest as subprocesses. Markdown plugins exist
(pytest-codeblocks, pytest-markdown-docs, phmdoctest, mktestdocs) but run Python blocks inside
the test process (so a missing ``__main__`` guard or a leaked import goes unnoticed) and shell
blocks, if at all, one by one in the repository itself, with no shared terminal state, no
per-block environment and no blocks that are files; these few hundred lines do what they lack.

The scratch copy keeps the files' modification times and shares ``target/release``,
``target/debug`` and ``.venv`` with the working tree through symlinks, so cargo finds every
build fresh and ``target/release`` holds the release CLI the test command built (a ``git clone``
would rebuild the workspace). Every other path is the scratch copy's own. The blocks start with
``.venv/bin`` on ``PATH`` (as after ``source .venv/bin/activate``) and, except in README.md,
whose install step must do it, ``target/release`` too.
"""

from __future__ import annotations

import dataclasses
import doctest
import os
import pathlib
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from typing import Dict, Iterator, List, Optional, Sequence, Tuple

REPO = pathlib.Path(__file__).resolve().parents[2]

#: The documents whose blocks run (relative to the repository root), in this order.
DOCUMENTS: Tuple[str, ...] = (
    "README.md", "python_bindings/README.md", "docs/*.md", "CONTRIBUTING.md"
)

#: Languages whose blocks run.
RUNNABLE = {"sh": "sh", "bash": "sh", "python": "python"}

DEFAULT_TIMEOUT_S = 600.0

_FENCE = re.compile(r"^(\s*)(`{3,}|~{3,})\s*([\w+-]*)\s*$")
_ANNOTATION = re.compile(r"^\s*<!--\s*test:\s*(.*?)\s*-->\s*$")


class DocError(Exception):
    """A malformed document or annotation (naming the file and line)."""


@dataclasses.dataclass
class Block:
    """One fenced code block and its annotations."""

    path: str  #: the document, relative to the repository root
    line: int  #: line number of the opening fence (1-based)
    lang: str  #: the fence's info string ("" when none)
    code: str
    skip: Optional[str] = None
    env: Dict[str, str] = dataclasses.field(default_factory=dict)
    file: Optional[Tuple[str, str]] = None  #: ("write" | "append", path)
    output: bool = False  #: the stated output of the previous runnable block
    timeout: float = DEFAULT_TIMEOUT_S
    expected: Optional["Block"] = None  #: its stated output block, if any

    @property
    def kind(self) -> Optional[str]:
        """``"sh"``, ``"python"``, ``"file"``, or None (not run)."""
        if self.file:
            return "file"
        if self.output:
            return None
        return RUNNABLE.get(self.lang)

    @property
    def name(self) -> str:
        """``README.md:14`` (the opening fence)."""
        return f"{self.path}:{self.line}"


def _directives(text: str) -> List[str]:
    """``a; b; skip REASON``: a skip takes the rest of the comment, semicolons included."""
    out: List[str] = []
    rest = text
    while rest:
        head, sep, tail = rest.partition(";")
        if head.strip().split(" ", 1)[0] == "skip":
            out.append(rest.strip())
            break
        out.append(head.strip())
        rest = tail if sep else ""
    return [d for d in out if d]


def _parse_annotation(block: Block, text: str, where: str) -> None:
    for directive in _directives(text):
        word, _, rest = directive.partition(" ")
        rest = rest.strip()
        if word == "skip":
            if not rest:
                raise DocError(f"{where}: `test: skip` needs a reason")
            block.skip = rest
        elif word == "env":
            for item in shlex.split(rest):
                name, eq, value = item.partition("=")
                if not eq or not name:
                    raise DocError(f"{where}: `test: env` expects NAME=VALUE, got {item!r}")
                block.env[name] = value
        elif word in ("file", "append"):
            if not rest:
                raise DocError(f"{where}: `test: {word}` needs a path")
            block.file = ("write" if word == "file" else "append", rest)
        elif word == "output":
            block.output = True
        elif word == "timeout":
            try:
                block.timeout = float(rest)
            except ValueError:
                raise DocError(f"{where}: `test: timeout` expects seconds, got {rest!r}") from None
        else:
            raise DocError(
                f"{where}: unknown test directive {word!r}: expected skip, env, file, append, "
                "output or timeout"
            )


def parse(text: str, path: str) -> List[Block]:
    """Every fenced block of a Markdown text, annotated; output blocks attached to their block."""
    lines = text.splitlines()
    blocks: List[Block] = []
    pending: List[Tuple[int, str]] = []  # annotations waiting for their fence
    i = 0
    while i < len(lines):
        line = lines[i]
        ann = _ANNOTATION.match(line)
        if ann:
            pending.append((i + 1, ann.group(1)))
            i += 1
            continue
        fence = _FENCE.match(line)
        if not fence:
            if line.strip() and pending:
                where = f"{path}:{pending[0][0]}"
                raise DocError(f"{where}: a `test:` annotation must come right before a fence")
            i += 1
            continue
        indent, marker, lang = fence.groups()
        start = i
        body: List[str] = []
        i += 1
        while i < len(lines) and not (
            lines[i].strip().startswith(marker) and lines[i].strip().strip(marker[0]) == ""
        ):
            body.append(lines[i][len(indent):] if lines[i].startswith(indent) else lines[i])
            i += 1
        if i == len(lines):
            raise DocError(f"{path}:{start + 1}: unclosed code fence")
        i += 1
        block = Block(path=path, line=start + 1, lang=lang.lower(), code="\n".join(body) + "\n")
        for n, ann_text in pending:
            _parse_annotation(block, ann_text, f"{path}:{n}")
        pending = []
        if block.output:
            runnable = [b for b in blocks if b.kind in ("sh", "python")]
            if not runnable:
                raise DocError(f"{block.name}: `test: output` with no runnable block before it")
            if runnable[-1].expected is not None:
                raise DocError(f"{block.name}: {runnable[-1].name} already has a stated output")
            runnable[-1].expected = block
        blocks.append(block)
    if pending:
        raise DocError(f"{path}:{pending[0][0]}: a `test:` annotation with no fence after it")
    return blocks


def documents(root: pathlib.Path = REPO) -> List[str]:
    """The documented files, relative to ``root``, in :data:`DOCUMENTS` order."""
    out: List[str] = []
    for pattern in DOCUMENTS:
        for p in sorted(root.glob(pattern)):
            rel = p.relative_to(root).as_posix()
            if rel not in out:
                out.append(rel)
    return out


def _tracked_files(root: pathlib.Path) -> List[str]:
    try:
        listed = subprocess.run(
            ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
            cwd=root, check=True, capture_output=True,
        ).stdout.decode()
        return [f for f in listed.split("\0") if f]
    except (OSError, subprocess.CalledProcessError):  # not a git checkout: everything but builds
        skip = {".git", "target", ".venv"}
        return [
            p.relative_to(root).as_posix() for p in root.rglob("*")
            if p.is_file() and not skip & set(p.relative_to(root).parts)
        ]


def scratch_copy(root: pathlib.Path, dest: pathlib.Path) -> pathlib.Path:
    """A copy of the working tree at ``dest`` (mtimes kept; builds and venv shared by symlink)."""
    dest.mkdir(parents=True, exist_ok=True)
    for rel in _tracked_files(root):
        src = root / rel
        if not src.is_file():  # deleted but still in the index
            continue
        out = dest / rel
        out.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, out, follow_symlinks=False)
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", root / "target"))
    (dest / "target").mkdir(exist_ok=True)
    for profile in ("release", "debug"):
        (target / profile).mkdir(parents=True, exist_ok=True)
        (dest / "target" / profile).symlink_to(target / profile)
    if (root / ".venv").exists():
        (dest / ".venv").symlink_to(root / ".venv")
    return dest


@dataclasses.dataclass
class Outcome:
    """What running one block gave."""

    block: Block
    status: str  #: "passed", "failed", "skipped", "written" or "not run"
    detail: str = ""
    seconds: float = 0.0


class Session:
    """The scratch copy of one document, with the environment its blocks build up."""

    def __init__(self, path: str, root: pathlib.Path = REPO, workdir: Optional[pathlib.Path] = None):
        self.path = path
        self.root = root
        self._tmp = None if workdir else tempfile.TemporaryDirectory(prefix="gfsclik-docs-")
        base = workdir or pathlib.Path(self._tmp.name)  # type: ignore[union-attr]
        self.scratch = scratch_copy(root, base / "clone")
        self.state = base / "state"
        self.state.mkdir(exist_ok=True)
        self.cwd = self.scratch
        env = {k: v for k, v in os.environ.items()
               if k not in ("PYTHONPATH", "GFSCLIK_PLUGIN_PATH", "CARGO_TARGET_DIR", "PWD",
                            "OLDPWD") and not k.startswith("PYTEST_")}
        venv = self.scratch / ".venv"
        front = [str(venv / "bin")] if venv.exists() else []
        if path != "README.md":  # README.md's own install step puts the CLI on PATH
            front.append(str(self.scratch / "target" / "release"))
        env["PATH"] = os.pathsep.join(front + [env.get("PATH", "")])
        if venv.exists():
            env["VIRTUAL_ENV"] = str(venv)
        self.env = env
        self.failed: Optional[str] = None  # the first failed block: later ones are not run

    def close(self) -> None:
        """Removes the scratch copy."""
        if self._tmp is not None:
            self._tmp.cleanup()

    def run(self, block: Block) -> Outcome:
        """Runs (or writes, or skips) one block."""
        started = time.monotonic()
        kind = block.kind
        if block.skip is not None:
            return Outcome(block, "skipped", block.skip)
        if kind is None:
            return Outcome(block, "not run", f"language {block.lang or 'none'}")
        if self.failed is not None:
            return Outcome(block, "skipped", f"an earlier block of this file failed ({self.failed})")
        try:
            if kind == "file":
                mode, rel = block.file  # type: ignore[misc]
                target = self.cwd / rel
                target.parent.mkdir(parents=True, exist_ok=True)
                with open(target, "a" if mode == "append" else "w", encoding="utf-8") as f:
                    f.write(block.code)
                return Outcome(block, "written", rel)
            ok, detail = self._execute(block)
        except subprocess.TimeoutExpired as e:
            ok, detail = False, f"timed out after {e.timeout:g} s"
        seconds = time.monotonic() - started
        if not ok:
            self.failed = block.name
            return Outcome(block, "failed", detail, seconds)
        return Outcome(block, "passed", detail, seconds)

    def _execute(self, block: Block) -> Tuple[bool, str]:
        env = dict(self.env, **block.env)
        if block.lang == "python" and block.code.lstrip().startswith(">>>"):
            script = self.state / "block.txt"
            script.write_text(block.code, encoding="utf-8")
            argv = [sys.executable, "-m", "doctest", "-o", "ELLIPSIS",
                    "-o", "NORMALIZE_WHITESPACE", str(script)]
        elif block.kind == "python":
            script = self.cwd / "_doc_block.py"
            script.write_text(block.code, encoding="utf-8")
            argv = ["python", script.name]
        else:
            script = self.state / "block.sh"
            envf, cwdf = self.state / "env", self.state / "cwd"
            script.write_text(
                f"trap 'env -0 > {shlex.quote(str(envf))}; pwd > {shlex.quote(str(cwdf))}' EXIT\n"
                "set -euo pipefail\n" + block.code,
                encoding="utf-8",
            )
            argv = ["bash", str(script)]
        try:
            proc = subprocess.run(
                argv, cwd=self.cwd, env=env, capture_output=True, text=True,
                timeout=block.timeout, stdin=subprocess.DEVNULL,
            )
        finally:
            if block.kind == "python" and script.parent == self.cwd:
                script.unlink(missing_ok=True)
        if block.kind == "sh" and proc.returncode == 0:
            self._carry_state(block)
        log = _tail(f"--- stdout\n{proc.stdout}--- stderr\n{proc.stderr}")
        if proc.returncode != 0:
            return False, f"exit status {proc.returncode}\n{log}"
        if block.expected is not None:
            checker = doctest.OutputChecker()
            flags = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
            if not checker.check_output(block.expected.code, proc.stdout, flags):
                return False, (
                    f"output differs from the stated output at {block.expected.name}\n"
                    f"--- stated\n{block.expected.code}--- got\n{proc.stdout}"
                )
        return True, ""

    def _carry_state(self, block: Block) -> None:
        envf, cwdf = self.state / "env", self.state / "cwd"
        if envf.exists():
            new = dict(
                item.split("=", 1) for item in envf.read_text().split("\0") if "=" in item
            )
            for k in ("PWD", "OLDPWD", "SHLVL", "_"):
                new.pop(k, None)
            for k, v in block.env.items():  # a block's `test: env` does not carry over
                if new.get(k) == v:
                    if k in self.env:
                        new[k] = self.env[k]
                    else:
                        new.pop(k)
            self.env = new
        if cwdf.exists():
            self.cwd = pathlib.Path(cwdf.read_text().strip())


def _tail(text: str, limit: int = 6000) -> str:
    return text if len(text) <= limit else "[...]\n" + text[-limit:]


#: Every outcome of this process (test_docs.py appends; conftest.py prints the summary).
RESULTS: List[Outcome] = []


def run_document(
    path: str, root: pathlib.Path = REPO, text: Optional[str] = None
) -> Iterator[Outcome]:
    """Runs every block of one document in order (``text``: instead of the file's content)."""
    blocks = parse(text if text is not None else (root / path).read_text(encoding="utf-8"), path)
    session = Session(path, root)
    try:
        for block in blocks:
            yield session.run(block)
    finally:
        session.close()


def summary(outcomes: Sequence[Outcome]) -> str:
    """Per file: blocks run, passed, failed, skipped (with reasons), files written."""
    lines = []
    by_file: Dict[str, List[Outcome]] = {}
    for o in outcomes:
        by_file.setdefault(o.block.path, []).append(o)
    total = {"passed": 0, "failed": 0, "skipped": 0, "written": 0}
    for path, outs in by_file.items():
        count = {k: sum(o.status == k for o in outs) for k in total}
        for k in total:
            total[k] += count[k]
        secs = sum(o.seconds for o in outs)
        lines.append(
            f"{path}: {count['passed'] + count['failed']} run ({count['passed']} passed, "
            f"{count['failed']} failed), {count['skipped']} skipped, {count['written']} files "
            f"written, {secs:.0f} s"
        )
        for o in outs:
            if o.status == "skipped":
                lines.append(f"    skipped {o.block.name}: {o.detail}")
            elif o.status == "failed":
                lines.append(f"    FAILED  {o.block.name}: {o.detail.splitlines()[0]}")
    lines.append(
        f"docs blocks: {total['passed'] + total['failed']} run, {total['failed']} failed, "
        f"{total['skipped']} skipped, {total['written']} files written"
    )
    return "\n".join(lines) + "\n"


def main(argv: Optional[List[str]] = None) -> int:
    """Runs the given documents (default: all) and prints each failure and the summary."""
    paths = (argv if argv is not None else sys.argv[1:]) or documents()
    outcomes: List[Outcome] = []
    for path in paths:
        for o in run_document(path):
            outcomes.append(o)
            print(f"{o.status:>8} {o.block.name} ({o.block.lang}) {o.seconds:.1f} s", flush=True)
            if o.status == "failed":
                print(o.detail, flush=True)
    print(summary(outcomes), end="")
    return 1 if any(o.status == "failed" for o in outcomes) else 0


if __name__ == "__main__":
    sys.exit(main())

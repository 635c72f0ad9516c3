"""The files a published package carries: the license files match the declared license
expression, and CHANGELOG.md names the current env, fitness, record, leaderboard and study
versions of the code (so a version changed without an entry fails here)."""

from __future__ import annotations

import pathlib
import re
from typing import Dict, List

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]

#: SPDX identifier -> (license file, a phrase of its standard text).
LICENSE_FILES = {
    "MIT": ("LICENSE-MIT", "Permission is hereby granted, free of charge, to any person"),
    "Apache-2.0": ("LICENSE-APACHE", "Apache License\n                        Version 2.0, January 2004"),
}


def _declared(path: pathlib.Path, pattern: str) -> str:
    found = re.findall(pattern, path.read_text(encoding="utf-8"), flags=re.M)
    assert len(found) == 1, f"{path}: expected one license declaration, found {found}"
    return str(found[0])


def declared_expressions() -> Dict[str, str]:
    """The license expression of the workspace (Cargo.toml) and of the Python package."""
    return {
        "Cargo.toml": _declared(REPO / "Cargo.toml", r'^license\s*=\s*"([^"]+)"'),
        "python_bindings/pyproject.toml": _declared(
            REPO / "python_bindings/pyproject.toml", r'^license\s*=\s*\{\s*text\s*=\s*"([^"]+)"'
        ),
    }


def spdx_ids(expression: str) -> List[str]:
    """`A OR B` -> [A, B]; anything else (AND, WITH, parentheses) is not what this package uses."""
    ids = [part.strip() for part in expression.split(" OR ")]
    for i in ids:
        assert re.fullmatch(r"[A-Za-z0-9.\-]+", i), f"unexpected license expression {expression!r}"
    return ids


def test_license_files_match_the_declared_expression() -> None:
    exprs = declared_expressions()
    assert len(set(exprs.values())) == 1, f"the packages declare different licenses: {exprs}"
    ids = spdx_ids(next(iter(exprs.values())))
    wanted = set()
    for i in ids:
        assert i in LICENSE_FILES, f"no license file known for {i!r}"
        name, phrase = LICENSE_FILES[i]
        text = (REPO / name).read_text(encoding="utf-8")
        assert phrase in text, f"{name} is not the standard {i} text"
        wanted.add(name)
    present = {p.name for p in REPO.glob("LICEN[CS]E*")}
    assert present == wanted, f"license files {sorted(present)}, declared {sorted(wanted)}"
    assert "Copyright (c) 2026 the gfsclik developers" in (REPO / "LICENSE-MIT").read_text()
    # the whole Apache text, appendix included (a truncated copy would still hold the phrase)
    apache = (REPO / "LICENSE-APACHE").read_text(encoding="utf-8")
    assert "END OF TERMS AND CONDITIONS" in apache and "APPENDIX" in apache


def test_every_crate_inherits_the_workspace_license() -> None:
    for manifest in REPO.glob("**/Cargo.toml"):
        rel = manifest.relative_to(REPO)
        if rel.parts[0] in ("target", ".venv") or rel == pathlib.Path("Cargo.toml"):
            continue
        text = manifest.read_text(encoding="utf-8")
        if "[package]" in text:
            assert "license.workspace = true" in text, f"{rel} does not inherit the license"


# --- CHANGELOG.md ---------------------------------------------------------------------------

#: (what, file, Rust constant, how the changelog names the value)
VERSIONS = [
    ("env_version", "env/src/lib.rs", "ENV_VERSION", "**`env_version` {v}**"),
    ("fitness_version", "env/src/lib.rs", "FITNESS_VERSION", "**`fitness_version` {v}**"),
    ("record schema", "study/src/record.rs", "RECORD_SCHEMA", "**Record schema `{v}`**"),
    ("leaderboard schema", "study/src/leaderboard.rs", "LEADERBOARD_SCHEMA",
     "**Leaderboard schema `{v}`**"),
    ("study version", "study/src/spec.rs", "STUDY_VERSION", "**Study version {v}**"),
]


def code_versions() -> Dict[str, str]:
    """The current value of each version constant, read from the Rust source."""
    out = {}
    for what, path, const, _ in VERSIONS:
        text = (REPO / path).read_text(encoding="utf-8")
        found = re.findall(rf'^pub const {const}: &str = "([^"]+)";', text, flags=re.M)
        assert len(found) == 1, f"{path}: expected one `pub const {const}`, found {found}"
        out[what] = found[0]
    return out


def missing_entries(changelog: str, versions: Dict[str, str]) -> List[str]:
    """The versions the changelog has no entry for (its bold `name value` mention,
    case-insensitive in the first letter)."""
    missing = []
    low = changelog.lower()
    for what, _, _, form in VERSIONS:
        mention = form.format(v=versions[what])
        if mention.lower() not in low:
            missing.append(f"{what} {versions[what]!r} (write it as {mention})")
    return missing


def test_changelog_names_the_current_versions() -> None:
    text = (REPO / "CHANGELOG.md").read_text(encoding="utf-8")
    assert "keepachangelog.com" in text and re.search(r"^## \[Unreleased\]$", text, flags=re.M)
    missing = missing_entries(text, code_versions())
    assert not missing, "CHANGELOG.md has no entry for " + "; ".join(missing)


@pytest.mark.parametrize("what", [v[0] for v in VERSIONS])
def test_a_version_change_without_an_entry_fails(what: str) -> None:
    """The check above is not vacuous: bump one version in the code's values, keep the
    changelog, and that version is reported missing (and only it)."""
    text = (REPO / "CHANGELOG.md").read_text(encoding="utf-8")
    versions = code_versions()
    current = versions[what]
    m = re.search(r"(\d+)$", current)
    assert m, current
    versions[what] = current[: m.start()] + str(int(m.group(1)) + 1)
    missing = missing_entries(text, versions)
    assert len(missing) == 1 and missing[0].startswith(what), missing


# --- CITATION.cff ---------------------------------------------------------------------------


def test_citation_matches_the_package() -> None:
    """CITATION.cff cites this version (Cargo.toml's) under the declared licenses, and the paper
    it reproduces (cffconvert --validate, in .ci/run, checks the schema)."""
    cff = (REPO / "CITATION.cff").read_text(encoding="utf-8")
    cargo = (REPO / "Cargo.toml").read_text(encoding="utf-8")
    version = re.search(r'^\[workspace\.package\][^\[]*?^version\s*=\s*"([^"]+)"', cargo, re.M | re.S)
    assert version, "Cargo.toml: no [workspace.package] version"
    assert re.search(rf"^version: {re.escape(version.group(1))}$", cff, re.M), (
        f"CITATION.cff does not cite version {version.group(1)} (Cargo.toml)"
    )
    block = re.search(r"^license:\n((?:  - .+\n)+)", cff, re.M)
    assert block, "CITATION.cff: no license list"
    listed = [line.strip()[2:] for line in block.group(1).splitlines()]
    assert listed == spdx_ids(declared_expressions()["Cargo.toml"])
    assert 'title: "Improving Redundant Manipulator Control with Genetic Fuzzy Systems"' in cff

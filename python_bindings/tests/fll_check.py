#!/usr/bin/env python3
"""Check a controller exported by `gfsclik export` against fuzzylite, an independent FIS.

    gfsclik export --genome G.json --fll G.fll --samples 41     # also writes G.samples.json
    python3 python_bindings/tests/fll_check.py G.fll G.samples.json [--tol T] [--fuzzylite BIN]

Loads the FLL document with pyfuzzylite (8.x, `pip install pyfuzzylite numpy`), evaluates it
at every (e, edot) of the samples file and compares fuzzylite's numeric centroid with our exact
one (u1 = kp_scale, u2 = kd_scale). With --fuzzylite BIN it also evaluates the same rows with
the C++ fuzzylite command-line tool (6.x, e.g. Debian's `fuzzylite` package) and compares those.

fuzzylite integrates the centroid with the midpoint rule over `resolution` samples; the default
tolerance is one sample width, (max - min) / resolution, of each output. Rows where an input
sits exactly on coincident vertices of a partition (a zero-width triangle: fuzzylite gives both
touching triangles membership 1 there, gfsclik only one) are skipped and counted.

Exit status 0 when every compared row is within tolerance, 1 otherwise, 2 on bad input.
The test suite runs it too (tests/test_references.py, on exports by the CLI and `Genome.to_fll`).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from collections import defaultdict

import numpy as np

try:
    import fuzzylite as fl
except ImportError:  # pragma: no cover - depends on the environment
    sys.exit("fll_check.py needs pyfuzzylite: pip install pyfuzzylite numpy")

INPUTS = ("e", "edot")
OUTPUTS = ("kp_scale", "kd_scale")


def load_engine(path: str) -> "fl.Engine":
    """The engine in `path`, checked to have the layout `gfsclik export` writes."""
    engine = fl.FllImporter().from_file(path)
    inputs = [v.name for v in engine.input_variables]
    outputs = [v.name for v in engine.output_variables]
    if inputs != list(INPUTS) or outputs != list(OUTPUTS):
        raise ValueError(f"{path}: expected inputs {INPUTS} and outputs {OUTPUTS}, "
                         f"got {inputs} and {outputs}")
    n_rules = sum(len(block.rules) for block in engine.rule_blocks)
    if len(engine.rule_blocks) != 2 or n_rules != 50:
        raise ValueError(f"{path}: expected 2 rule blocks with 50 rules, "
                         f"got {len(engine.rule_blocks)} blocks with {n_rules} rules")
    errors: list[str] = []
    if not engine.is_ready(errors):
        raise ValueError(f"{path}: fuzzylite says the engine is not ready: {errors}")
    return engine


def coincident_vertices(variable: "fl.InputVariable") -> set[float]:
    """Points where two triangles of the same FIS (same `kp_`/`kd_` prefix) peak together."""
    tops: dict[str, list[float]] = defaultdict(list)
    for term in variable.terms:
        prefix = term.name.split("_", 1)[0]
        tops[prefix].append(float(term.top))
    points: set[float] = set()
    for values in tops.values():
        seen: set[float] = set()
        for v in values:
            if v in seen:
                points.add(v)
            seen.add(v)
    return points


def tolerance(engine: "fl.Engine") -> float:
    """One sample width of the coarsest output centroid."""
    widths = []
    for v in engine.output_variables:
        resolution = getattr(v.defuzzifier, "resolution", None)
        if not resolution:
            raise ValueError(f"output {v.name} has no integral defuzzifier")
        widths.append((v.maximum - v.minimum) / resolution)
    return max(widths)


def load_samples(path: str) -> np.ndarray:
    with open(path, encoding="utf-8") as f:
        doc = json.load(f)
    if doc.get("format") != "gfsclik-fis-samples" or doc.get("version") != 1:
        raise ValueError(f"{path}: not a gfsclik-fis-samples version 1 file")
    if doc.get("columns") != ["e", "edot", "u1", "u2"]:
        raise ValueError(f"{path}: expected columns e, edot, u1, u2")
    rows = np.asarray(doc["rows"], dtype=float)
    if rows.ndim != 2 or rows.shape[1] != 4 or len(rows) == 0:
        raise ValueError(f"{path}: expected a non-empty list of [e, edot, u1, u2] rows")
    return rows


def evaluate_python(
    engine: "fl.Engine", e: np.ndarray, edot: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """pyfuzzylite evaluating all rows at once (it is vectorised).

    Returns [u1, u2] per row; a mask of the (row, output) pairs whose aggregated output has zero
    area although a rule fired (only zero-width output triangles fired); and, for those, the
    strength-weighted mean of the fired triangles' peaks, gfsclik's documented value there.
    """
    n = len(e)
    engine.input_variable("e").value = e
    engine.input_variable("edot").value = edot
    engine.process()
    values = np.column_stack([np.atleast_1d(engine.output_variable(o).value) for o in OUTPUTS])
    zero_area = np.zeros((n, len(OUTPUTS)), dtype=bool)
    peaks_mean = np.full((n, len(OUTPUTS)), np.nan)
    for j, name in enumerate(OUTPUTS):
        strengths: dict[str, np.ndarray] = {}
        tops: dict[str, float] = {}
        widths: dict[str, float] = {}
        for activated in engine.output_variable(name).fuzzy.terms:
            term = activated.term
            degree = np.broadcast_to(np.asarray(activated.degree, dtype=float), (n,))
            strengths[term.name] = np.maximum(strengths.get(term.name, np.zeros(n)), degree)
            tops[term.name] = float(term.top)
            widths[term.name] = float(term.right) - float(term.left)
        fired_wide = np.zeros(n, dtype=bool)
        fired_any = np.zeros(n, dtype=bool)
        weighted = np.zeros(n)
        total = np.zeros(n)
        for term_name, w in strengths.items():
            fired = w > 0
            fired_any |= fired
            if widths[term_name] > 0:
                fired_wide |= fired
            else:
                weighted += w * tops[term_name]
                total += w
        zero_area[:, j] = fired_any & ~fired_wide
        with np.errstate(invalid="ignore", divide="ignore"):
            peaks_mean[:, j] = np.where(zero_area[:, j], weighted / total, np.nan)
    return values, zero_area, peaks_mean


def evaluate_cpp(binary: str, fll_path: str, e: np.ndarray, edot: np.ndarray) -> np.ndarray:
    """[u1, u2] per row from the C++ fuzzylite tool (`-of fld -d inputs`)."""
    with tempfile.TemporaryDirectory() as tmp:
        inputs = os.path.join(tmp, "inputs.fld")
        out = os.path.join(tmp, "outputs.fld")
        with open(inputs, "w", encoding="ascii") as f:
            f.write("e edot\n")
            for a, b in zip(e, edot):
                f.write(f"{a!r} {b!r}\n")
        subprocess.run(
            [binary, "-i", fll_path, "-if", "fll", "-o", out, "-of", "fld", "-d", inputs,
             "-decimals", "17", "-dheader", "false", "-dinputs", "true"],
            check=True, capture_output=True, text=True,
        )
        values = np.loadtxt(out, ndmin=2)
    if values.shape != (len(e), 4):
        raise ValueError(f"fuzzylite wrote {values.shape} values, expected ({len(e)}, 4)")
    if not (np.allclose(values[:, 0], e, atol=1e-12) and np.allclose(values[:, 1], edot, atol=1e-12)):
        raise ValueError("fuzzylite's rows are not the inputs in order")
    return values[:, 2:4]


def compare(name: str, theirs: np.ndarray, ours: np.ndarray, keep: np.ndarray, tol: float) -> bool:
    """Whether every kept (row, output) pair agrees within `tol`; prints the largest gaps."""
    diff = np.abs(theirs - ours)
    diff[~keep] = 0.0
    bad = ~np.isfinite(theirs) & keep
    worst = diff.max(axis=0)
    ok = bool((worst <= tol).all() and not bad.any())
    print(f"{name}: max |fuzzylite - gfsclik| = {worst[0]:.3e} (u1 = kp_scale), "
          f"{worst[1]:.3e} (u2 = kd_scale); tolerance {tol:.1e}: {'OK' if ok else 'FAIL'}")
    if not ok:
        rows = np.flatnonzero(((diff > tol) | bad).any(axis=1))
        for i in rows[:10]:
            print(f"  row {i}: fuzzylite {theirs[i]}, gfsclik {ours[i]}", file=sys.stderr)
    return ok


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n", 1)[0])
    parser.add_argument("fll", help="FLL file written by `gfsclik export --fll`")
    parser.add_argument("samples", help="samples JSON written by `gfsclik export --samples N`")
    parser.add_argument("--tol", type=float, default=None,
                        help="absolute tolerance (default: one centroid sample width)")
    parser.add_argument("--fuzzylite", metavar="BIN", default=None,
                        help="also check with the C++ fuzzylite command-line tool")
    args = parser.parse_args(argv)
    try:
        engine = load_engine(args.fll)
        rows = load_samples(args.samples)
    except (OSError, ValueError, KeyError, SyntaxError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    tol = args.tol if args.tol is not None else tolerance(engine)
    e, edot, ours = rows[:, 0], rows[:, 1], rows[:, 2:4]
    skip = np.zeros(len(rows), dtype=bool)
    for x, name in ((e, "e"), (edot, "edot")):
        for p in coincident_vertices(engine.input_variable(name)):
            skip |= x == p
    values, zero_area, peaks_mean = evaluate_python(engine, e, edot)
    # Where only zero-width output triangles fire, fuzzylite has no centroid (pyfuzzylite
    # falls back to `default`, fuzzylite 6 gives nan) and gfsclik returns the mean of their
    # peaks: check that value instead of comparing.
    zero = zero_area & ~skip[:, None]
    zero_ok = bool(np.all(np.abs(ours[zero] - peaks_mean[zero]) <= 1e-12))
    keep = ~skip[:, None] & ~zero_area
    print(f"{args.fll}: engine {engine.name!r}, {len(rows)} rows, {int(skip.sum())} skipped "
          f"at coincident vertices; pyfuzzylite {fl.__version__}")
    if zero.any():
        print(f"zero-area outputs (only zero-width output triangles fired): {int(zero.sum())}, "
              f"gfsclik = mean of their peaks: {'OK' if zero_ok else 'FAIL'}")
    ok = compare("pyfuzzylite", values, ours, keep, tol) and zero_ok
    if args.fuzzylite:
        ok &= compare("fuzzylite (C++)", evaluate_cpp(args.fuzzylite, args.fll, e, edot),
                      ours, keep, tol)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

"""Named mutants of the control law, the bounds, the certificates and the plant equations.

Each mutant is one realistic misreading of an equation: a list of (file, anchor regex,
replacement) edits applied to a fresh copy of the repository (package, tests,
pyproject.toml) in a temporary folder, then the mutant's tests are run there with pytest
(cwd and PYTHONPATH at the copy, so that the copy's ``vsc_force`` is imported; checked).
A mutant is *killed* when at least one of its tests fails. Every anchor must match exactly
once: a moved or rewritten line stops the script with "mutant X: anchor not found"
instead of a mutant that silently tests nothing.

Usage (from the repository root, with the venv active)::

    python tools/mutants.py                  # every mutant
    python tools/mutants.py --list           # names only
    python tools/mutants.py eps-no-gamma-T1 c9-no-norm-C    # a selection
    python tools/mutants.py --check          # only check that every anchor matches

Mutants marked ``numpy`` run with VSC_FORCE_NO_JIT=1 (the numpy paths); ``compiled`` ones
with numba (the first run after an edit recompiles the kernels: about a minute). Numba's
cache lives in one folder for the whole run (NUMBA_CACHE_DIR), so unchanged kernels are
compiled once. Exit status 1 when a mutant survives.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

LAW_REF = "tests/control/test_law_reference.py"
CERT_REF = "tests/control/test_certificates_reference.py"
BOUNDS_REF = "tests/control/test_bounds_reference.py"
PLANT_REF = "tests/plant/test_plant_reference.py"
PAPER_EP = "tests/scenarios/test_paper.py::test_position_tracking"
PAPER_EF = "tests/scenarios/test_paper.py::test_force_tracking_outside_transients"
LAW = "vsc_force/control/law.py"
CONTROLLER_TESTS = "tests/control/test_controller.py"
COMPILED_TESTS = "tests/control/test_compiled.py"
KERNEL = "vsc_force/kernels/step_kernels.py"
CERTS = "vsc_force/control/certificates.py"
BOUNDS = "vsc_force/control/bounds.py"
PARAMETERS = "vsc_force/plant/parameters.py"
CONTACTS = "vsc_force/plant/contacts.py"


@dataclass(frozen=True)
class Mutant:
    """A named misreading: edits (file, anchor regex, replacement), tests, path."""

    name: str
    what: str
    edits: tuple[tuple[str, str, str], ...]
    tests: tuple[str, ...]
    path: str = "numpy"          # "numpy" (VSC_FORCE_NO_JIT=1) or "compiled"


MUTANTS = (
    # ------------------------------------------------------------------ the law (Eq. 25)
    Mutant("eps-no-gamma-T1", "ε of Eq. (25) without γ‖T1‖ in the numpy law",
           ((LAW, r"\n(\s*)\+ b\.gamma \* np\.linalg\.norm\(T1\)", r"\n\1"),),
           (LAW_REF, CONTROLLER_TESTS, PAPER_EP)),
    Mutant("eps-no-gamma-T1-compiled", "the compiled ε without γ‖T1‖",
           ((KERNEL, r"\+ gamma \* _norm\(T1, nv\)", ""),),
           (LAW_REF, COMPILED_TESTS, PAPER_EP), "compiled"),
    Mutant("eps-delta-M-rdot", "δ_M multiplying ‖ṙ_eq‖ (the scan's Eq. 51) in the law",
           ((LAW, r"b\.delta_M \* np\.linalg\.norm\(rddot_eq\)",
             "b.delta_M * np.linalg.norm(rdot_eq)"),),
           (LAW_REF, CONTROLLER_TESTS)),
    Mutant("eps-delta-M-rdot-compiled", "the compiled ε with δ_M multiplying ‖ṙ_eq‖",
           ((KERNEL, r"fpar\[bo\] \* _norm\(rddeq, nv\)", "fpar[bo] * _norm(rdeq, nv)"),),
           (LAW_REF, COMPILED_TESTS), "compiled"),
    Mutant("Bf-dropped", "B̂ f dropped from T1 (Eq. 23) in the numpy law",
           ((LAW, r"\+ td\.B @ f\n", "\n"),),
           (LAW_REF, CONTROLLER_TESTS, PAPER_EF)),
    Mutant("Bf-dropped-compiled", "the compiled T1 without B̂ f",
           ((KERNEL, r"acc \+= Jl\[0, i\] \* fh\[0\] \+ Jl\[1, i\] \* fh\[1\] \+ Jl\[2, i\] "
             r"\* fh\[2\]", "acc += 0.0"),),
           (LAW_REF, COMPILED_TESTS, PAPER_EF), "compiled"),
    Mutant("rddot-eq-sign", "r̈_eq = r̈_pd + K_p ė_p (sign of Eq. 24) in the law",
           ((LAW, r"ddr_pd - Kp \* de_p", "ddr_pd + Kp * de_p"),),
           (LAW_REF, CONTROLLER_TESTS)),
    Mutant("rddot-eq-sign-compiled", "the compiled r̈_eq = r̈_pd + K_p ė_p",
           ((KERNEL, r"ddr_pd\[i\] - kp \* de_p\[i\]", "ddr_pd[i] + kp * de_p[i]"),),
           (LAW_REF, COMPILED_TESTS), "compiled"),
    Mutant("no-boundary-layer", "s/‖s‖ everywhere (Remark 6 ignored) in the law",
           ((LAW, r"return s / norm if norm > boundary_layer else s / boundary_layer",
             "return s / norm"),),
           (LAW_REF, CONTROLLER_TESTS)),
    Mutant("no-boundary-layer-compiled", "the compiled s/‖s‖ everywhere (Remark 6 ignored)",
           ((KERNEL, r"scale = eps / ns if ns > delta else eps / delta", "scale = eps / ns"),),
           (LAW_REF, COMPILED_TESTS), "compiled"),
    Mutant("integral-rectangle", "∫e_f by the rectangle rule (Eq. 21)",
           ((LAW, r"0\.5 \* dt \* \(e_f \+ e_f_last\)", "dt * e_f"),),
           (LAW_REF, CONTROLLER_TESTS)),
    Mutant("integral-rectangle-compiled", "the compiled ∫e_f by the rectangle rule",
           ((KERNEL, r"half_dt \* \(e_f\[i\] \+ last_e_f\[i\]\)", "2.0 * half_dt * e_f[i]"),),
           (LAW_REF, COMPILED_TESTS), "compiled"),
    # ------------------------------------------------------------------ certificates
    Mutant("c9-no-norm-C", "c9 of Eq. (36) without ‖C‖",
           ((CERTS, r"\+ report\.norm_C \+ k_s", "+ k_s"),),
           (CERT_REF, "tests/control/test_certificates.py")),
    Mutant("c7-no-A_M-rddot", "c7 of Eq. (36) without A_M ‖r̈_pd‖",
           ((CERTS, r"A_M \* np\.linalg\.norm\(ddr_pd\) \+ ", ""),),
           (CERT_REF, "tests/control/test_certificates.py")),
    Mutant("c7-rdot-twice", "c7 with ‖ṙ_pd‖ for ‖r̈_pd‖ (the scan's Eq. 36)",
           ((CERTS, r"A_M \* np\.linalg\.norm\(ddr_pd\)", "A_M * np.linalg.norm(dr_pd)"),),
           (CERT_REF, "tests/control/test_certificates.py")),
    Mutant("c6-sign", "c6 = (k_r' - K A_M) k_f + K A_B",
           ((CERTS, r"\* k_f - K \* A_B", "* k_f + K * A_B"),),
           (CERT_REF, "tests/control/test_certificates.py")),
    Mutant("c8-kp-linear", "c8 with A_M k_p for A_M k_p²",
           ((CERTS, r"A_M \* k_p\*\*2", "A_M * k_p"),),
           (CERT_REF, "tests/control/test_certificates.py")),
    Mutant("eq55-decay-kf", "Eq. (55) decaying with k_f (the scan's Eq. 38)",
           ((CERTS, r"kp = float\(np\.min\(gains\.Kp\)\)", "kp = float(np.min(gains.Kf))"),),
           (CERT_REF, "tests/control/test_certificates.py")),
    Mutant("c4-no-sqrt", "c4 = ε1/λ_min(K_s) k_r''/k_r' (no square root, Eq. 27)",
           ((CERTS, r"np\.sqrt\(k2 / k1\)", "(k2 / k1)"),),
           (CERT_REF, "tests/control/test_certificates.py")),
    # ------------------------------------------------------------------ bounds
    Mutant("delta-C-zero", "δ_C ≡ 0 (Eq. 14)",
           ((BOUNDS, r'"delta_C": np\.abs\(true\.C - hat\.C\)', '"delta_C": 0.0 * true.C'),),
           (BOUNDS_REF, "tests/control/test_bounds.py")),
    Mutant("delta-C-no-Jdot", "ΔC without the -M dJ_q/dt J_q⁻¹ term of Eq. (17)",
           (("vsc_force/model/transformed.py", r" - M_r @ state\.dJq @ Jq_inv", ""),),
           (BOUNDS_REF, "tests/control/test_bounds.py", "tests/model/test_transformed.py")),
    Mutant("delta-g-true-only", "δ_g from ‖g(r)‖ instead of ‖g(r) - ĝ(r)‖",
           ((BOUNDS, r'np\.abs\(true\.g - hat\.g\)', "np.abs(true.g)"),),
           (BOUNDS_REF, "tests/control/test_bounds.py")),
    # ------------------------------------------------------------------ plant
    Mutant("baumgarte-omega", "Baumgarte ω for ω² (both plant paths)",
           ((PARAMETERS, r"return self\.baumgarte_frequency \*\* 2",
             "return self.baumgarte_frequency"),),
           (PLANT_REF, "tests/plant/test_plant.py"), "compiled"),
    Mutant("baumgarte-no-2zeta", "Baumgarte damping ζω for 2ζω",
           ((PARAMETERS, r"return 2\.0 \* self\.baumgarte_damping \* self\.baumgarte_frequency",
             "return self.baumgarte_damping * self.baumgarte_frequency"),),
           (PLANT_REF, "tests/plant/test_plant.py"), "compiled"),
    Mutant("impulse-identity-metric", "touch-down velocity projected in the identity metric",
           ((CONTACTS, r"Y = inverse_inertia\(world, q\) @ A\.T(\s+mult = np\.linalg\.solve)",
             r"Y = A.T\1"),),
           (PLANT_REF, "tests/plant/test_plant.py")),
    Mutant("touchdown-position-identity",
           "touch-down position correction in the identity metric",
           ((CONTACTS, r"Y = inverse_inertia\(world, q\) @ A\.T(\s+q = pin\.integrate)",
             r"Y = A.T\1"),),
           (PLANT_REF, "tests/plant/test_plant.py")),
)


class AnchorError(SystemExit):
    """A mutant's anchor is missing or ambiguous (stops the run with its message)."""


def apply(mutant: Mutant, root: Path) -> None:
    """Apply the mutant's edits to the copy at root; every anchor must match once."""
    for rel, pattern, replacement in mutant.edits:
        path = root / rel
        if not path.is_file():
            raise AnchorError(f"mutant {mutant.name}: file {rel} not found")
        text = path.read_text()
        hits = len(re.findall(pattern, text))
        if hits == 0:
            raise AnchorError(f"mutant {mutant.name}: anchor not found in {rel}: {pattern!r}")
        if hits > 1:
            raise AnchorError(f"mutant {mutant.name}: anchor matches {hits} times in {rel}: "
                              f"{pattern!r}")
        new = re.sub(pattern, replacement, text, count=1)
        if new == text:
            raise AnchorError(f"mutant {mutant.name}: the edit of {rel} changes nothing")
        path.write_text(new)


def fresh_copy(work: Path) -> Path:
    """A clean copy of the package, tests, robots and pyproject.toml under work/repo."""
    root = work / "repo"
    if root.exists():
        shutil.rmtree(root)
    root.mkdir(parents=True)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", ".pytest_cache")
    for name in ("vsc_force", "tests", "robots"):
        if (ROOT / name).exists():
            shutil.copytree(ROOT / name, root / name, ignore=ignore)
    shutil.copy2(ROOT / "pyproject.toml", root / "pyproject.toml")
    return root


def environment(root: Path, work: Path, path: str) -> dict[str, str]:
    """The environment of a mutant's pytest run: the copy first, numba's cache shared."""
    env = dict(os.environ, PYTHONPATH=str(root), NUMBA_CACHE_DIR=str(work / "numba"),
               PYTHONDONTWRITEBYTECODE="1")
    env.pop("VSC_FORCE_NO_JIT", None)
    if path == "numpy":
        env["VSC_FORCE_NO_JIT"] = "1"
    return env


def run(mutant: Mutant, work: Path, verbose: bool) -> tuple[bool, list[str], float]:
    """(killed, failing test ids, seconds)."""
    root = fresh_copy(work)
    apply(mutant, root)
    env = environment(root, work, mutant.path)
    where = subprocess.run([sys.executable, "-c", "import vsc_force; print(vsc_force.__file__)"],
                           cwd=root, env=env, capture_output=True, text=True, check=True)
    if not where.stdout.strip().startswith(str(root)):
        raise SystemExit(f"mutant {mutant.name}: the copy is not the package imported "
                         f"({where.stdout.strip()})")
    start = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "pytest", "-q", "-rf", "-p", "no:cacheprovider",
                          "-o", "addopts=", "-m", "not slow", *mutant.tests],
                         cwd=root, env=env, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    failed = sorted({line.split()[1] for line in out.stdout.splitlines()
                     if line.startswith("FAILED ")})
    if verbose or out.returncode not in (0, 1):
        print(out.stdout[-3000:], out.stderr[-2000:], sep="\n")
    if out.returncode not in (0, 1):
        raise SystemExit(f"mutant {mutant.name}: pytest could not run (exit "
                         f"{out.returncode})")
    return out.returncode == 1, failed, seconds


def main(argv=None) -> int:
    """Run the selected mutants (default all); 0 when every one is killed."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("names", nargs="*", help="mutants to run (default all)")
    parser.add_argument("--list", action="store_true", help="list the mutants and exit")
    parser.add_argument("--check", action="store_true",
                        help="only check that every anchor matches exactly once")
    parser.add_argument("--verbose", action="store_true", help="show pytest's output")
    args = parser.parse_args(argv)
    by_name = {m.name: m for m in MUTANTS}
    unknown = [n for n in args.names if n not in by_name]
    if unknown:
        parser.error(f"unknown mutant {unknown[0]!r}; choose from {sorted(by_name)}")
    selected = [by_name[n] for n in args.names] or list(MUTANTS)
    if args.list:
        for m in selected:
            print(f"{m.name:30s} {m.path:9s} {m.what}")
        return 0
    with tempfile.TemporaryDirectory(prefix="vsc_mutants_") as tmp:
        work = Path(tmp)
        if args.check:
            for m in selected:
                apply(m, fresh_copy(work))
            print(f"{len(selected)} mutants: every anchor matches once")
            return 0
        killed = 0
        for m in selected:
            dead, failed, seconds = run(m, work, args.verbose)
            killed += dead
            verdict = "killed" if dead else "SURVIVED"
            per_file: dict[str, int] = {}
            for test in failed:
                name = test.split("::")[0].rsplit("/", 1)[-1]
                per_file[name] = per_file.get(name, 0) + 1
            print(f"{m.name:30s} {verdict:8s} {len(failed):3d} failing tests "
                  f"({seconds:.0f} s): " + ", ".join(f"{k} {v}" for k, v in per_file.items()),
                  flush=True)
            if args.verbose:
                print("  " + "\n  ".join(failed))
    print(f"score: {killed}/{len(selected)} killed")
    return 0 if killed == len(selected) else 1


if __name__ == "__main__":
    sys.exit(main())

"""Mutation check: apply each deliberate bug of `mutants.MUTANTS` to a scratch copy of the
repo, run the fast tests there and report which test caught it. Every mutant must be caught.

    python tests/mutants/run.py                  # all mutants (each recompiles the numba kernels: ~3-5 min)
    python tests/mutants/run.py --check          # only check that every patch applies exactly once
    python tests/mutants/run.py --only v-sign-flipped,tilt-sign
    python tests/mutants/run.py --baseline       # also run the fast tests on the unmutated copy first
    python tests/mutants/run.py --only kernel-u1-u2-swapped --tests tests/e2e/test_contract_rich.py

Exit status 0 only when every mutant run was caught. Not part of the default test run (too slow).

Each run is a copy of the tree at one fixed path (`$TMPDIR/woodbake-mutants/run/repo`) with its own numba
cache base. A mutant marked `python_only` changes no compiled code (only Python that runs before the
kernels: placement, pipeline); its run starts from the compiled cache of the unmutated baseline copy
(same path, so numba's per-file index finds it; the edited file's own kernels still recompile, as its
stamp changed), which saves the ~3 min cold compile. Every other mutant compiles from scratch.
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
from pathlib import Path

from mutants import MUTANTS   # the sibling module: a script's own folder is first on sys.path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent

# The fast subset, cheapest catchers first (-x stops at the first failure).
FAST = ["tests/texture/test_kernel.py", "tests/e2e/test_contract_rich.py", "tests/e2e/test_continuity.py", "tests/e2e/test_bake.py"]
COPY = ["bake", "tests", "examples", "benchmarks", "specimens", "pyproject.toml"]


def _copy_repo(dst: Path, root: Path = ROOT) -> Path:
    """Copy the files the fast tests need from `root` to dst/repo (with the shared data folder linked beside it)."""
    repo = dst / "repo"
    repo.mkdir(parents=True)
    ignore = shutil.ignore_patterns("__pycache__", "node_modules", "js", "mutants", "*.pyc")
    for name in COPY:
        src = root / name
        if src.is_dir():
            shutil.copytree(src, repo / name, ignore=ignore)
        elif src.exists():
            shutil.copy2(src, repo / name)
    shared = ROOT.parent / "shared"
    if shared.exists():   # tests find shared/data beside the repo (helpers.shared_path)
        (dst / "shared").symlink_to(shared)
    return repo


def _apply(repo: Path, patches) -> None:
    for rel, old, new in patches:
        path = repo / rel
        text = path.read_text()
        count = text.count(old)
        assert count == 1, f"{rel}: patch text found {count} times, not once: {old!r}"
        path.write_text(text.replace(old, new))


def _source_hash(repo: Path) -> str:
    """The numba cache folder name bake/__init__.py derives from the package source."""
    import hashlib

    digest = hashlib.sha256()
    for src in sorted((repo / "bake").glob("*.py")):
        digest.update(src.name.encode())
        digest.update(src.read_bytes())
    return digest.hexdigest()[:16]


def _run_tests(repo: Path, tests, cache: Path, timeout: float, select: str | None = None) -> tuple[str | None, float, str]:
    env = dict(os.environ, PYTHONPATH=str(repo), WOODBAKE_NUMBA_BASE=str(cache))
    env.pop("NUMBA_CACHE_DIR", None)
    t0 = time.perf_counter()
    try:
        proc = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-n", "0", "-p", "no:cacheprovider",
                               "-rf", *(["-k", select] if select else []), *tests], cwd=repo, env=env, capture_output=True, text=True, timeout=timeout)
        out = proc.stdout + proc.stderr
        rc = proc.returncode
    except subprocess.TimeoutExpired as exc:
        out = (exc.stdout or b"").decode() if isinstance(exc.stdout, bytes) else (exc.stdout or "")
        return "TIMEOUT", time.perf_counter() - t0, out
    seconds = time.perf_counter() - t0
    failed = re.findall(r"^(?:FAILED|ERROR) (\S+)", out, re.M)
    if rc == 0:
        return None, seconds, out
    if rc != 1 or not failed:   # collection error, usage error, crash: the copy is broken, nothing was caught
        return f"BROKEN (pytest exit {rc})", seconds, out
    return failed[0], seconds, out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", help="comma-separated mutant names")
    ap.add_argument("--check", action="store_true", help="only check that the patches apply")
    ap.add_argument("--baseline", action="store_true", help="first run the fast tests unmutated (must pass)")
    ap.add_argument("--timeout", type=float, default=1800.0, help="seconds per mutant run")
    ap.add_argument("--log", type=Path, help="folder for each run's pytest output")
    ap.add_argument("--tests", help="comma-separated test paths to run instead of each mutant's subset")
    args = ap.parse_args(argv)
    chosen = MUTANTS
    if args.only:
        names = args.only.split(",")
        unknown = set(names) - {m["name"] for m in MUTANTS}
        if unknown:
            ap.error(f"unknown mutants: {', '.join(sorted(unknown))}")
        chosen = [m for m in MUTANTS if m["name"] in names]
    rows, ok = [], True
    runs = ([dict(name="baseline", why="no mutation (must pass)", patches=[])] if args.baseline else []) + list(chosen)
    # One snapshot of the tree at the start, so every mutant runs the same tests even if files change meanwhile.
    work = Path(tempfile.gettempdir()) / "woodbake-mutants"
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir()
    snapshot = _copy_repo(work / "snap")
    cache = work / "numba"
    base_hash = _source_hash(snapshot)
    if not args.check and any(m.get("python_only") for m in chosen) and not args.baseline:
        runs.insert(0, dict(name="baseline", why="no mutation: compiles the cache python_only mutants start from",
                            patches=[], select="not test_lookups_match_contract"))
    for m in runs:
        run = work / "run"
        shutil.rmtree(run, ignore_errors=True)
        run.mkdir()
        repo = _copy_repo(run, snapshot)
        _apply(repo, m["patches"])
        if args.check:
            print(f"{m['name']}: {len(m['patches'])} patch(es) apply")
            continue
        folder = cache / _source_hash(repo)
        if m.get("python_only") and (cache / base_hash).is_dir() and not folder.exists():
            shutil.copytree(cache / base_hash, folder)
        tests = args.tests.split(",") if args.tests else m.get("tests", FAST)
        caught, seconds, out = _run_tests(repo, tests, cache, args.timeout,
                                          m.get("select"))
        if folder.exists() and m["name"] != "baseline":
            shutil.rmtree(folder, ignore_errors=True)
        if args.log:
            args.log.mkdir(parents=True, exist_ok=True)
            (args.log / f"{m['name']}.txt").write_text(out)
        if m["name"] == "baseline":
            good = caught is None
            verdict = "passes" if good else f"FAILS: {caught}"
        else:
            good = caught is not None and caught != "TIMEOUT" and not caught.startswith("BROKEN")
            verdict = caught if good else ("NOT CAUGHT" if caught is None else caught)
        ok &= good
        rows.append((m["name"], m["why"], verdict, seconds))
        print(f"{m['name']}: {verdict} ({seconds:.0f} s)", flush=True)
    shutil.rmtree(work, ignore_errors=True)
    if args.check:
        return 0
    print("\n| mutant | bug | caught by | s |\n|---|---|---|---|")
    for name, why, verdict, seconds in rows:
        print(f"| {name} | {why} | `{verdict}` | {seconds:.0f} |")
    print(f"\n{'all caught' if ok else 'SOME NOT CAUGHT'}: {len(rows)} runs")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

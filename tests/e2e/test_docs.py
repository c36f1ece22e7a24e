"""The README and docs/ say what the program does: their commands run, their tables are the program's.

- Every fenced code block of README.md has a language: `sh` and `python` blocks run as written, in
  order, in a temporary folder holding a copy of examples/ (`woodbake` is this checkout's
  `python -m bake`); `toml` blocks load through `woodbake config show`; `console` blocks are the
  ones that cannot run inside pytest (clone and install, CI, the test suite itself): their woodbake
  commands use only options the program has, the install block's bake is one of the blocks that
  run, and `.ci/run` runs the test command they give.
- The options table is `woodbake bake --help`, option for option, both ways; every verb is named.
- The `--json` summary table names the fields a real summary has, and every field a summary has.
- Links and figures of README.md and docs/ point at files that exist; the README stays short.
- No file of the project carries development-diary words: issue numbers, session words, commit
  hashes (and no private `../shared` paths in the Markdown).
"""

from __future__ import annotations

import ast
import functools
import importlib.util
import json
import os
import re
import shlex
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
DOCS = ROOT / "docs"
LANGS_RUN = {"sh", "python"}
LANGS_ALL = LANGS_RUN | {"console", "toml", "text"}
BLOCK_TIMEOUT = 900        # a cold numba cache compiles the kernels on the first bake (30 s - 3 min)


# ----------------------------------------------------------------------------- helpers

def code_blocks(text: str) -> list[tuple[str, str, int]]:
    """(language, code, line number of the opening fence) of every fenced block."""
    out, lines, i = [], text.splitlines(), 0
    while i < len(lines):
        m = re.match(r"^```(\S*)\s*$", lines[i])
        if m:
            start, body = i + 1, []
            i += 1
            while i < len(lines) and not lines[i].startswith("```"):
                body.append(lines[i])
                i += 1
            assert i < len(lines), f"README.md:{start}: a code fence is never closed"
            out.append((m.group(1), "\n".join(body) + "\n", start))
        i += 1
    return out


def env_for(tmp: Path) -> dict:
    """This checkout's package first, a private user library and data folder."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [env.get("PYTHONPATH")])])
    env["WOODBAKE_SPECIMENS"] = str(tmp / "user-specimens")
    env["XDG_DATA_HOME"] = str(tmp / "xdg-data")
    env.pop("WOODBAKE_COMPILE_AHEAD", None)
    return env


@functools.lru_cache(maxsize=None)
def woodbake_help(*verb: str) -> str:
    r = subprocess.run([sys.executable, "-m", "bake", *verb, "--help"], capture_output=True, text=True,
                       env=env_for(Path("/nonexistent")), timeout=120, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    return r.stdout


def help_entries(help_text: str) -> list[list[str]]:
    """The option names of each entry of a click --help (an entry's line starts with two spaces and -)."""
    out = []
    for line in help_text.splitlines():
        if re.match(r"^  -", line):
            decl = re.split(r"\s{2,}", line.strip())[0]
            out.append(re.findall(r"(?<![\w-])(--?[a-zA-Z][\w-]*)", decl))
    return out


def help_commands(help_text: str) -> list[str]:
    """The commands a click group's --help lists."""
    part = help_text.split("Commands:", 1)
    return re.findall(r"^  (\w[\w-]*)", part[1], re.M) if len(part) == 2 else []


def commands_in(code: str) -> list[list[str]]:
    """The simple commands of a shell snippet (split at newlines, ; && || |; comments and redirections dropped)."""
    out = []
    for line in code.replace("\\\n", " ").splitlines():
        lex = shlex.shlex(line, posix=True, punctuation_chars=";&|<>()")
        lex.commenters = "#"
        lex.wordchars += "~-./*:=,[]{}$+@^%"
        cur, redirect = [], False
        for tok in lex:
            if set(tok) <= set(";&|()"):
                if cur:
                    out.append(cur)
                cur, redirect = [], False
            elif set(tok) <= set("<>"):
                redirect = True
            elif redirect:
                redirect = False          # the redirection's target
            else:
                cur.append(tok)
        if cur:
            out.append(cur)
    return out


def readme_section(start: str, stop: str) -> str:
    text = README.read_text()
    i = text.index(start)
    return text[i:text.index(stop, i + len(start))]


# ----------------------------------------------------------------------------- the code blocks

def test_every_code_block_is_fenced_with_a_known_language():
    text = README.read_text()
    blocks = code_blocks(text)
    assert blocks, "README.md has no code blocks"
    bad = [f"README.md:{ln}: ```{lang or '(none)'}" for lang, _, ln in blocks if lang not in LANGS_ALL]
    assert not bad, f"code blocks need one of {sorted(LANGS_ALL)}: {bad}"
    # no indented (unfenced) code: it would escape the run below
    inside, indented = False, []
    for n, line in enumerate(text.splitlines(), 1):
        if line.startswith("```"):
            inside = not inside
        elif not inside and line.startswith("    ") and line.strip() and not line.lstrip().startswith(("|", "-", "*")):
            indented.append(n)
    assert not indented, f"README.md lines {indented}: indented code blocks; fence them with a language"


@pytest.mark.slow
def test_readme_code_blocks_run(tmp_path):
    """Every sh and python block of the README, as written, in order, in one folder (as a reader would)."""
    work = tmp_path / "reader"
    work.mkdir()
    shutil.copytree(ROOT / "examples", work / "examples", ignore=shutil.ignore_patterns("__pycache__"))
    env = env_for(tmp_path)
    ran = 0
    for k, (lang, code, ln) in enumerate(code_blocks(README.read_text())):
        if lang == "sh":
            script = ('set -euo pipefail\nwoodbake() { "$WOODBAKE_PYTHON" -m bake "$@"; }\n' + code)
            cmd = ["bash", "-c", script]
            env["WOODBAKE_PYTHON"] = sys.executable
        elif lang == "python":
            path = work / f"readme_block_{k}.py"
            path.write_text(code)
            cmd = [sys.executable, path.name]
        else:
            continue
        r = subprocess.run(cmd, cwd=work, env=env, capture_output=True, text=True, timeout=BLOCK_TIMEOUT)
        assert r.returncode == 0, (f"README.md:{ln}: the {lang} block failed (exit {r.returncode}):\n{code}\n"
                                   f"stderr:\n{r.stderr[-3000:]}\nstdout:\n{r.stdout[-1500:]}")
        ran += 1
        for promised in re.findall(r"#\s*->\s*(\S+?):?\s", code):      # "# -> vase_wood.glb: ..."
            assert (work / promised).is_file(), f"README.md:{ln}: says it writes {promised}; it did not"
        for out in re.findall(r"--json\s*>\s*(\S+)", code):
            check_summary_fields(json.loads((work / out).read_text(), parse_constant=_no_constant))
    assert ran >= 3, f"only {ran} README blocks ran"


def _no_constant(name):
    raise ValueError(f"{name} in a --json summary: not JSON")


def summary_table_fields() -> set[str]:
    """The fields the README's summary table names: `a.{b,c}` as a.b, a.c; `a.b`; `name`; `"name"`."""
    section = readme_section("### The `--json` summary", "## Pipelines")
    fields = set()
    for line in section.splitlines():
        if not line.startswith("| `"):
            continue
        first = line.split(" | ")[0]
        for tok in re.findall(r"`([^`]+)`", first):
            tok = tok.strip('"')
            m = re.fullmatch(r"(\w+)\.\{([^}]*)\}", tok)
            if m:
                fields |= {f"{m.group(1)}.{f.strip()}" for f in m.group(2).split(",")}
            elif re.fullmatch(r"\w+(\.\w+)?", tok):
                fields.add(tok)
    return fields


# fields a summary holds only for some specimens (the README's table says when)
CONDITIONAL_FIELDS = {"specimen.disc_evidence", "specimen.pith", "specimen.ring_shape"}


def check_summary_fields(summary: dict) -> None:
    documented = summary_table_fields()
    assert {"outputs", "timings.total_s", "atlas.utilization"} <= documented, documented

    def has(path):
        v = summary
        for k in path.split("."):
            if not isinstance(v, dict) or k not in v:
                return False
            v = v[k]
        return True

    missing = sorted(f for f in documented - CONDITIONAL_FIELDS if not has(f))
    assert not missing, f"the README's summary table names fields a summary does not have: {missing}"
    # every top-level field is named (itself or through its fields); a section's fields are named
    # unless the table names the section as a whole (`repair`: its counts)
    undocumented = [k for k in summary if k not in documented and not any(f.startswith(k + ".") for f in documented)]
    undocumented += [f"{k}.{j}" for k, v in summary.items() if isinstance(v, dict) and k not in documented
                     for j in v if f"{k}.{j}" not in documented]
    undocumented = sorted(undocumented)
    assert not undocumented, f"summary fields the README's table does not name: {undocumented}"


def test_toml_blocks_are_settings_woodbake_reads(tmp_path):
    """Each toml block, saved as the pyproject.toml it says, gives these settings in `woodbake config show`."""
    blocks = [(code, ln) for lang, code, ln in code_blocks(README.read_text()) if lang == "toml"]
    assert blocks, "the README shows no TOML settings"
    for k, (code, ln) in enumerate(blocks):
        data = tomllib.loads(code)
        table = data["tool"]["woodbake"]
        folder = tmp_path / f"toml{k}"
        folder.mkdir()
        (folder / "pyproject.toml").write_text(code)
        presets = table.get("presets", {})
        for preset in [None, *presets]:
            args = [sys.executable, "-m", "bake", "config", "show", "--json"] + (["--preset", preset] if preset else [])
            r = subprocess.run(args, cwd=folder, env=env_for(tmp_path), capture_output=True, text=True, timeout=120)
            assert r.returncode == 0, f"README.md:{ln}: {r.stderr}"
            settings = json.loads(r.stdout)["settings"]
            want = {key: v for key, v in table.items() if not isinstance(v, dict)}
            want.update(presets.get(preset, {}))
            for key, value in want.items():
                assert settings[key.replace("-", "_")] == value, (ln, preset, key, settings[key.replace("-", "_")])


def test_console_blocks_are_honest():
    """The blocks pytest cannot run: the install block installs and bakes what a run block bakes, the
    tests' command is the one .ci/run runs, and their woodbake commands use options the program has."""
    blocks = code_blocks(README.read_text())
    console = [(code, ln) for lang, code, ln in blocks if lang == "console"]
    run_cmds = [c for lang, code, _ in blocks if lang == "sh" for c in commands_in(code)]
    assert console, "no console blocks: where are the install and test commands?"
    all_cmds = [c for code, _ in console for c in commands_in(code)]
    # install from a clone into a venv, then the main command, which a run block runs too
    flat = [" ".join(c) for c in all_cmds]
    assert any(c.startswith("git clone") for c in flat), flat
    assert any(re.fullmatch(r"python3? -m venv \S+", c) for c in flat), flat
    assert "pip install ." in flat, flat
    bakes = [c for c in all_cmds if c[0] == "woodbake"]
    assert bakes, "the install block runs no woodbake command"
    for c in bakes:
        assert c in run_cmds, f"{' '.join(c)}: the install block's bake is in no sh block, so no test runs it"
    # the Python version the README asks for is the package's
    requires = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["requires-python"]
    version = re.fullmatch(r">=\s*(\d+\.\d+)", requires).group(1)
    assert f"Python ≥ {version}" in README.read_text(), f"the README should say Python ≥ {version} ({requires})"
    # CI's command and the tests' command
    assert ["bash", ".ci/run"] in all_cmds
    ci = [ln.strip() for ln in (ROOT / ".ci" / "run").read_text().splitlines() if not ln.strip().startswith("#")]
    pytest_cmds = [" ".join(c) for c in all_cmds if c[:3] == ["python", "-m", "pytest"]]
    assert pytest_cmds, "the README gives no test command"
    for c in pytest_cmds:
        assert c in ci, f"the README's test command {c!r} is not what .ci/run runs"
        assert f"`{c}`" in README.read_text(), f"the README should name {c!r} as .ci/run's test command"
    check_woodbake_options([c for code, _ in console for c in commands_in(code)] + run_cmds)


def check_woodbake_options(cmds: list[list[str]]) -> None:
    """Every option a woodbake command of the pages gives is one its verb's --help lists."""
    helps: dict[tuple, set] = {}
    top = help_commands(woodbake_help())
    bad = []
    for c in cmds:
        if c[0] != "woodbake":
            continue
        args = c[1:]
        if len(args) == 1 and args[0] in ("--version", "-h", "--help"):     # the group's own options
            continue
        verb = ["bake"]
        if args and args[0] in top:
            verb, args = [args[0]], args[1:]
            if verb[0] in GROUPS and args and not args[0].startswith("-"):
                verb, args = verb + [args[0]], args[1:]
        key = tuple(verb)
        if key not in helps:
            helps[key] = {n for e in help_entries(woodbake_help(*verb)) for n in e}
        for a in args:
            if a.startswith("-") and not re.fullmatch(r"-\d.*", a) and a.split("=")[0] not in helps[key]:
                bad.append(f"woodbake {' '.join(verb)}: {a} ({' '.join(c)})")
    assert not bad, "commands with options the program does not have:\n" + "\n".join(bad)


GROUPS = ("specimens", "config")


def prose_commands(md: Path) -> list[list[str]]:
    """The commands of a page: its sh / console blocks and its inline code that starts like a command."""
    text = md.read_text()
    cmds = [c for lang, code, _ in code_blocks(text) if lang in ("sh", "console") for c in commands_in(code)]
    prose = re.sub(r"```.*?```", "", text, flags=re.S)
    for span in re.findall(r"`([^`\n]+)`", prose.replace("\n", " ")):
        if re.match(r"(?:\w+=\S*\s+)*(?:woodbake|python3?|bash|/usr/bin/time)\s", span):
            cmds += commands_in(span)
    out = []
    for c in cmds:
        while c and re.fullmatch(r"\w+=\S*", c[0]):                # VAR=value command
            c = c[1:]
        if c[:1] == ["env"]:
            c = [w for w in c[1:] if not w.startswith("-") and w != "PYTHONDONTWRITEBYTECODE"]
        if c[:1] == ["/usr/bin/time"]:
            c = [w for w in c[1:] if not w.startswith("-") and not w.startswith("%")]
        if c:
            out.append(c)
    return out


def test_commands_in_the_pages_are_real():
    """Every command README.md and docs/ show, run or not: woodbake options its verbs have, scripts and
    modules that exist."""
    cmds, missing = [], []
    for md in markdown_files():
        for c in prose_commands(md):
            cmds.append(c)
            if c[0] in ("python", "python3", "bash") and len(c) > 1:
                if c[1] == "-m" and len(c) > 2 and c[2] not in ("pytest", "venv", "pip", "build", "bake"):
                    if importlib.util.find_spec(c[2]) is None:
                        missing.append(f"{md.relative_to(ROOT)}: module {c[2]}")
                elif re.match(r"(?:benchmarks|examples|tests|\.ci|bake)/", c[1]) and not (ROOT / c[1]).exists():
                    missing.append(f"{md.relative_to(ROOT)}: {c[1]}")
    assert not missing, "pages name scripts or modules that do not exist:\n" + "\n".join(missing)
    # the options given to the project's argparse scripts are theirs
    helps, bad = {}, []
    for c in cmds:
        if c[0] not in ("python", "python3") or len(c) < 2 or not c[1].endswith(".py") or not (ROOT / c[1]).is_file():
            continue
        if "argparse" not in (ROOT / c[1]).read_text():
            continue
        if c[1] not in helps:
            r = subprocess.run([sys.executable, c[1], "--help"], cwd=ROOT, env=env_for(Path("/nonexistent")),
                               capture_output=True, text=True, timeout=120)
            assert r.returncode == 0, (c[1], r.stderr[-2000:])
            helps[c[1]] = set(re.findall(r"(?<![\w-])(--?[a-zA-Z][\w-]*)", r.stdout))
        bad += [f"{c[1]}: {a}" for a in c[2:] if a.startswith("-") and " " not in a
                and a.split("=")[0] not in helps[c[1]]]
    assert not bad, "pages give scripts options they do not have:\n" + "\n".join(sorted(set(bad)))
    assert sum(c[0] == "woodbake" for c in cmds) >= 30, "fewer woodbake commands than expected: parsing broke?"
    check_woodbake_options(cmds)


def package_names() -> dict[str, set[str]]:
    """Every module of bake/ (dotted) -> the names it defines or imports at its top level."""
    out = {}
    for f in sorted((ROOT / "bake").rglob("*.py")):
        parts = list(f.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        names = set()
        for node in ast.parse(f.read_text()).body:
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                names.add(node.name)
            elif isinstance(node, ast.Assign):
                names |= {t.id for t in node.targets if isinstance(t, ast.Name)}
                names |= {e.id for t in node.targets if isinstance(t, ast.Tuple) for e in t.elts
                          if isinstance(e, ast.Name)}
            elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
                names.add(node.target.id)
            elif isinstance(node, (ast.Import, ast.ImportFrom)):
                names |= {(a.asname or a.name).split(".")[0] for a in node.names}
        out[".".join(parts)] = names
    out["bake"] |= set(bake_api())
    return out


def bake_api() -> list[str]:
    """The lazily imported public names of `bake` (its `_API` table)."""
    tree = ast.parse((ROOT / "bake" / "__init__.py").read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "_API" for t in node.targets):
            return [k.value for k in node.value.keys]
    return []


# first words of dotted names in the pages that are summary sections or records, not modules
NOT_MODULES = {"specimen", "atlas", "texture", "placement", "repair", "timings", "mesh", "options", "summary"}
FILE_SUFFIXES = {"py", "json", "toml", "obj", "glb", "gltf", "png", "jpg", "mtl", "md", "sh", "npy", "webp"}


def test_code_names_in_the_pages_exist():
    """A page that names a module, a function or a file of the project names one that exists: paths
    (`bake/...py`, `tests/...py::test_x`, `benchmarks/...`), dotted names (`bake.wood.model.evaluate`)
    and short ones (`synthesis_rings.track_rings`: a module or subpackage of bake/ and a name it defines)."""
    mods = package_names()
    short: dict[str, list[str]] = {}
    for m in mods:
        for i, part in enumerate(m.split(".")[1:], 1):
            short.setdefault(part, []).append(m)      # bake.wood.model under "wood" and "model"
    bad = []
    for md in markdown_files():
        text = md.read_text()
        prose = re.sub(r"```.*?```", "", text, flags=re.S)
        where = md.relative_to(ROOT)
        for span in re.findall(r"`([^`]+)`", prose.replace("\n", " ")):
            for path in re.findall(r"(?<![\w./])((?:bake|tests|benchmarks|examples|\.ci|docs|specimens)/[\w./-]*\w"
                                   r"(?:::\w+)?)", span):
                file, _, test = path.partition("::")
                dest = ROOT / file if not file.startswith("docs/") else ROOT / file
                if not dest.exists() and not (md.parent / file).exists():
                    bad.append(f"{where}: {path}: no such file")
                elif test and not re.search(rf"^def {test}\(", dest.read_text(), re.M):
                    bad.append(f"{where}: {path}: no such test")
            m = re.match(r"([a-z_]\w*(?:\.\w+)+)", span)
            if not m:
                continue
            parts = m.group(1).split(".")
            if parts[-1] in FILE_SUFFIXES:
                continue
            if parts[0] == "bake":
                k = max(i for i in range(1, len(parts) + 1) if ".".join(parts[:i]) in mods or i == 1)
                module = ".".join(parts[:k])
                if module not in mods:
                    bad.append(f"{where}: `{m.group(1)}`: no module {module}")
                elif k < len(parts) and parts[k] not in mods[module]:
                    bad.append(f"{where}: `{m.group(1)}`: {module} has no {parts[k]}")
            elif parts[0] in short and parts[0] not in NOT_MODULES:
                cands = [c for c in mods if c.split(".")[-1] == parts[0] or f".{parts[0]}." in c + "."]
                if not any(parts[1] in mods[c] or f"{c}.{parts[1]}" in mods for c in cands):
                    bad.append(f"{where}: `{m.group(1)}`: no {parts[1]} in {', '.join(sorted(set(cands)))}")
    assert not bad, "pages name code that does not exist:\n" + "\n".join(sorted(set(bad)))


# ----------------------------------------------------------------------------- the options table

def test_options_table_is_bake_help():
    """Every option of `woodbake bake --help` is in the README's options table and the other way round:
    an entry's first long name in the first column, its other names (-x, --no-x) in the same row."""
    table = readme_section("Options (all of `woodbake bake --help`)", "Other verbs:")
    rows = [ln for ln in table.splitlines() if ln.startswith("| `")]
    first_cols = {}
    for row in rows:
        first = row.replace("\\|", "/").split("|")[1]
        for name in re.findall(r"(?<![\w-])(--?[a-z][a-z0-9-]*)", first):
            first_cols[name] = row
    entries = [e for e in help_entries(woodbake_help("bake")) if "--help" not in e]
    assert len(entries) >= 40, entries
    missing, elsewhere = [], []
    for names in entries:
        primary = next(n for n in names if n.startswith("--"))
        if primary not in first_cols:
            missing.append(primary)
            continue
        for n in names:
            if n != primary and not re.search(rf"(?<![\w-]){re.escape(n)}(?![\w-])", first_cols[primary]):
                elsewhere.append(f"{n} (of {primary})")
    assert not missing, f"options of `woodbake bake --help` missing from the README's table: {missing}"
    assert not elsewhere, f"option names not in their option's row of the README's table: {elsewhere}"
    known = {n for e in entries for n in e}
    unknown = sorted(set(first_cols) - known)
    assert not unknown, f"the README's table lists options `woodbake bake --help` does not have: {unknown}"


def test_every_verb_is_in_the_readme():
    text = README.read_text()
    verbs = help_commands(woodbake_help())
    assert {"bake", "specimens", "preview"} <= set(verbs), verbs
    missing = [v for v in verbs if v != "bake" and f"woodbake {v}" not in text]
    for group in ("specimens", "config"):
        if group in verbs:
            missing += [f"{group} {s}" for s in help_commands(woodbake_help(group)) if f"woodbake {group} {s}" not in text]
    assert not missing, f"verbs the README does not show: {missing}"


# ----------------------------------------------------------------------------- pages and links

def markdown_files() -> list[Path]:
    return [README, *sorted(DOCS.rglob("*.md"))]


def _slug(heading: str) -> str:
    """GitHub's anchor of a heading."""
    s = re.sub(r"[^\w\- ]", "", heading.strip().lower().replace("`", ""))
    return s.replace(" ", "-")


def test_links_and_figures_resolve():
    bad = []
    for md in markdown_files():
        text = md.read_text()
        anchors = {_slug(h) for h in re.findall(r"^#+ (.+)$", text, re.M)}
        prose = re.sub(r"```.*?```", "", text, flags=re.S)
        for target in re.findall(r"\]\(([^)\s]+)\)", prose):
            if re.match(r"[a-z]+://", target):
                continue
            path, _, anchor = target.partition("#")
            if not path:
                if anchor not in anchors:
                    bad.append(f"{md.relative_to(ROOT)}: #{anchor} is no heading")
                continue
            dest = (md.parent / path).resolve()
            if not dest.exists():
                bad.append(f"{md.relative_to(ROOT)}: {target} does not exist")
            elif anchor and dest.suffix == ".md":
                heads = {_slug(h) for h in re.findall(r"^#+ (.+)$", dest.read_text(), re.M)}
                if anchor not in heads:
                    bad.append(f"{md.relative_to(ROOT)}: {target}: no such heading")
    assert not bad, "\n".join(sorted(set(bad)))


def test_every_doc_page_is_linked_from_the_readme():
    text = README.read_text()
    pages = [p.relative_to(ROOT).as_posix() for p in sorted(DOCS.glob("*.md"))]
    assert len(pages) >= 5, pages
    assert not [p for p in pages if f"]({p})" not in text], "docs pages the README does not link"


def test_readme_is_short():
    n = len(README.read_text().splitlines())
    assert n <= 450, f"README.md has {n} lines; the user's page stays at most 450 (the rest goes to docs/)"


# ----------------------------------------------------------------------------- no development diary

# The project's prose and code speak to its readers: no issue numbers, no words of the development
# sessions, no commit hashes (data such as sha256 digests in JSON files is not prose: JSON is skipped).
AREAS = ["bake", "tests", "docs", "benchmarks", "examples", ".ci"]
TEXT_SUFFIXES = {".py", ".md", ".sh", ".js", ".mjs", ".toml", ".txt", ".cfg", ".in", ""}
SKIP_PARTS = {"node_modules", "__pycache__", ".pytest_cache"}

DIARY = [
    (re.compile(r"\bissues?\s*#?\s*\d+", re.I), "an issue number"),
    (re.compile(r"\bsessions?[\s-]*\d+", re.I), "a session number"),
    (re.compile(r"\b(?:this|that|last|previous|next|earlier|later|same|current|one|another|other) sessions?\b"
                r"|\b(?:earlier|later|before|after) in the session\b|\bsessions? ago\b", re.I), "a session word"),
    (re.compile(r"\b(?:before|after) the review\b", re.I), "a review of the development"),
    (re.compile(r"\b(?:this|last|previous|next) round\b|\bround (?:one|two|three|[1-9])\b", re.I), "a development round"),
]
HEX = re.compile(r"(?<![\w.])[0-9a-f]{7,40}(?![\w])")
SHARED = re.compile(r"\.\./shared\b")


def project_files(area: str) -> list[Path]:
    if area == "docs":
        files = [README, *sorted(DOCS.rglob("*"))]
    else:
        files = sorted((ROOT / area).rglob("*"))
    return [f for f in files if f.is_file() and f.suffix in TEXT_SUFFIXES and not SKIP_PARTS & set(f.parts)
            and f.name != "package-lock.json"]


def diary_findings(path: Path, root: Path = ROOT) -> list[str]:
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        return []
    rel = path.relative_to(root)
    found = []
    for n, line in enumerate(text.splitlines(), 1):
        for rx, what in DIARY:
            for m in rx.finditer(line):
                found.append(f"{rel}:{n}: {what}: {m.group(0)!r}")
        for m in HEX.finditer(line):
            tok = m.group(0)
            if re.search(r"[a-f]", tok) and re.search(r"\d", tok) and not re.fullmatch(r"\d+e\d*", tok):
                found.append(f"{rel}:{n}: a commit hash? {tok!r}")
        if path.suffix == ".md" and SHARED.search(line):
            found.append(f"{rel}:{n}: a private path: ../shared")
    return found


@pytest.mark.parametrize("area", AREAS)
def test_no_development_diary(area):
    """No issue numbers, session words or commit hashes in the project's files (README and docs/ also
    without `../shared` paths). Areas other helpers are cleaning up fail until their branches merge."""
    files = project_files(area)
    assert files or area == ".ci", f"{area}: no files found"
    found = [f for p in files for f in diary_findings(p)]
    assert not found, f"{len(found)} diary words in {area}/:\n" + "\n".join(found)


def test_the_diary_check_can_fail(tmp_path):
    """The patterns find what they must and leave data and prose alone."""
    bad = tmp_path / "bad.md"
    bad.write_text("As " + "iss" + "ue 12 measured in sess" + "ion 4 at commit 4c8" + "49fe, see ../sha" + "red.\n")
    got = diary_findings(bad, tmp_path)
    assert len(got) == 4, got
    good = tmp_path / "good.md"
    good.write_text("scope='session', a pytest session's temp folder; 1.5052108e-03; 0x9e3779b9; rounded up;\n"
                    "sha256 " + "ab" * 32 + "; two rounds of smoothing; the issue's bar\n")
    assert diary_findings(good, tmp_path) == []


"""Every code block of README.md and docs/*.md that is meant to run is run, and every
command shown is run with ``--help`` at least: docs that cannot rot.

Python (```python blocks)
    A page's blocks run in order in one namespace (later blocks build on earlier ones), in
    a temporary working directory that holds a link to ``examples/`` (the docs assume the
    repository root) and the files a page presumes the reader has (``GIVEN``). Each top-level
    statement runs as at an interactive prompt, so that the value of an expression line is
    seen. After each block: every file it names exists (written by it, or given); every
    ``SimulationResult`` it shows or binds completed; an expression line whose comment
    starts with a Python literal (``fn(point)["cz"]  # -0.416``) has that value, to the
    digits shown. ``PAGE_CHECKS`` adds a page's own claims (the trim values of docs/trim.md
    read from its comments). Statically, before anything runs: a ``rlvsim.<subpackage>``
    used through ``import rlvsim`` must be imported (``import rlvsim`` loads no subpackage).

    A block that is not run says why, on the line before its fence:
    ``<!-- not run: REASON -->``. Every python block is either run here or so marked; a
    file the reason names must exist; a marked block must still parse and its imports
    must resolve. Blocks another test runs (docs/reference.md) or checks
    (docs/controllers.md's excerpts, tests/test_examples.py) are marked, not run twice.

Shortening: the fixture ``short_scenarios`` wraps ``rlvsim.scenario.build.scenario_from_dict``
    as ``load_scenario`` calls it, so that every scenario loaded by name or path (by
    ``rlvsim.simulate``, ``compare``, ``prepare``, ``trim`` and ``scenario_at_trim``
    alike) is flown for ``SHORT_S`` s (``Scenario.with_duration``), or 1 s past its last
    reference step where that is later (case2_steps: the doublet's last jump at 7 s, from
    which its step metrics are measured), never longer than its own duration. The blocks
    are run as written, not rewritten; the fixture checks that the shortening reaches
    ``load_scenario``, so that a change there cannot make these tests fly full scenarios.

Commands (```bash blocks, ``$ `` lines of ```console blocks, inline `rlvsim ...` and
`python -m benchmarks ...` spans of the prose)
    Each shell command of a line (split at ``&&``, ``;``, ``|``; comments dropped):
    ``rlvsim ...`` (any path to it): its subcommand path is walked in the click tree (an
    unknown subcommand fails), ``rlvsim <path> --help`` exits 0 (typer's CliRunner), every
    option it uses (``--controllers``, ``-o``, ``--gamma=-5``) is in that help text (the
    group's for an option before the subcommand). ``python -m benchmarks ...``: the
    harness's argparse ``--help`` exits 0 and lists every option used; another
    ``python -m benchmarks.<module>`` must exist. Commands of other tools (``OTHER_TOOLS``:
    venv, pip, pytest, cd, dask, git, echo) are set-up and not checked; a command of any other program
    fails, so that a new kind of command is a decision. A line starting ``rlvsim `` or
    ``$ `` in a block of another language fails: commands go in ```bash blocks.

Checked to fail for the right reason, on a scratch copy of the docs (besides the self-tests
at the end): ``--controllers`` changed to ``--controler`` in README.md's compare line fails
that line's command test, naming ``--controler`` and ``rlvsim compare --help``; the old
docs/baselines.md block (``rlvsim.sim.run.simulate``, no ``import rlvsim``) fails the static
import test; a marker cut to ``<!-- not run -->`` fails the marker test at the block's line;
a marker removed makes the block run, and docs/controllers.md's page test fails on its
first statement (``NameError: pytree_dataclass``).
"""

from __future__ import annotations

import ast
import contextlib
import functools
import importlib.util
import io
import math
import re
import shlex
import sys
import textwrap
import tokenize
from dataclasses import dataclass
from pathlib import Path

import matplotlib
import pytest

matplotlib.use("Agg")

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # `python -m benchmarks` runs from the repository root
    sys.path.insert(0, str(ROOT))

PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]

#: how long a scenario is flown here (s): a multiple of every shipped scenario's step and
#: output interval, and past the metrics' default start (2 s); see short_duration
SHORT_S = 3.0

FENCE = re.compile(r"^(`{3,})\s*(\S*)")
MARKER = re.compile(r"^<!--\s*not run:\s*(?P<reason>.*?)\s*-->$")
#: the reason of a marker names a file of the repository this way
NAMED_FILE = re.compile(r"\b(?:examples|tests|src|docs|benchmarks)/[\w./-]+\.\w+")


# ------------------------------------------------------------------------------ the Markdown


@dataclass(frozen=True)
class Block:
    page: str  # relative to the repository root
    lang: str  # the fence's info string, first word ('' for a bare fence)
    line: int  # 1-based line of the opening fence
    text: str
    before: str  # the line before the fence, stripped

    @property
    def reason(self) -> str | None:
        m = MARKER.match(self.before)
        return m.group("reason") if m else None

    @property
    def id(self) -> str:
        return f"{self.page}:{self.line}"


def parse(text: str, page: str) -> tuple[list[Block], list[str]]:
    """The fenced blocks of a Markdown text, and its lines with every fenced line blanked
    (the prose, line numbers kept)."""
    lines = text.splitlines()
    blocks, prose = [], list(lines)
    i = 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        close = re.compile(rf"^`{{{len(m.group(1))},}}\s*$")
        j = i + 1
        while j < len(lines) and not close.match(lines[j]):
            j += 1
        before = lines[i - 1].strip() if i > 0 else ""
        blocks.append(Block(page, m.group(2), i + 1, "\n".join(lines[i + 1 : j]) + "\n", before))
        for k in range(i, min(j + 1, len(lines))):
            prose[k] = ""
        i = j + 1
    return blocks, prose


def rel(path: Path) -> str:
    return path.relative_to(ROOT).as_posix()


@functools.cache
def page_blocks(page: str) -> tuple[list[Block], list[str]]:
    return parse((ROOT / page).read_text(encoding="utf-8"), page)


PAGE_NAMES = [rel(p) for p in PAGES]


def python_blocks(page: str) -> list[Block]:
    return [b for b in page_blocks(page)[0] if b.lang == "python"]


def marker_problems(text: str, page: str) -> list[str]:
    """What is wrong with the not-run markers of a page: a python block preceded by an HTML
    comment that is not a marker with a reason, a marker not directly before a python
    fence, a reason naming a file that does not exist."""
    blocks, _ = parse(text, page)
    problems = []
    marked_lines = set()
    for b in blocks:
        if b.lang != "python" or not b.before.startswith("<!--"):
            continue
        marked_lines.add(b.line - 1)
        reason = b.reason
        if reason is None:
            problems.append(f"{b.id}: the comment before the block is not `<!-- not run: REASON -->`: {b.before}")
        elif len(reason) < 15:
            problems.append(f"{b.id}: say why the block is not run (a reason of a few words): {reason!r}")
        else:
            for name in NAMED_FILE.findall(reason):
                if not (ROOT / name).is_file():
                    problems.append(f"{b.id}: the reason names {name}, which does not exist")
    for n, line in enumerate(text.splitlines(), start=1):
        if "not run" in line and line.lstrip().startswith("<!--") and n not in marked_lines:
            problems.append(f"{page}:{n}: a not-run marker that is not on the line before a python fence")
    return problems


# ------------------------------------------------------------------------------ the commands


@dataclass(frozen=True)
class Command:
    page: str
    line: int
    source: str  # as the doc shows it
    words: tuple[str, ...]

    @property
    def id(self) -> str:
        return f"{self.page}:{self.line}:{' '.join(self.words[:3])}"


SEPARATORS = {"&&", "||", ";", "|", "&"}
REDIRECTS = {">", ">>", "<", "<<", "2>", "&>"}


def shell_commands(line: str) -> list[tuple[str, ...]]:
    """The commands of one shell line: words, split at ``&&``, ``;``, ``|``; a comment and
    redirections dropped."""
    lex = shlex.shlex(line, posix=True, punctuation_chars=";&|<>")
    lex.whitespace_split = True
    lex.commenters = "#"
    commands, current, skip = [], [], False
    for token in lex:
        if skip:
            skip = False
        elif token in SEPARATORS:
            commands.append(tuple(current))
            current = []
        elif token in REDIRECTS:
            skip = True
        else:
            current.append(token)
    commands.append(tuple(current))
    return [c for c in commands if c]


INLINE = re.compile(r"`((?:\.venv/bin/)?rlvsim [^`]+|python3? -m benchmarks[^`]*)`")


def commands_of(text: str, page: str) -> list[Command]:
    blocks, prose = parse(text, page)
    found = []
    for b in blocks:
        if b.lang not in ("bash", "console"):
            continue
        lines = b.text.splitlines()
        n = 0
        while n < len(lines):
            start, line = n, lines[n]
            while line.endswith("\\") and n + 1 < len(lines):  # a continued line
                n += 1
                line = line[:-1] + " " + lines[n]
            n += 1
            if b.lang == "console":
                if not line.startswith("$ "):
                    continue  # output
                line = line[2:]
            for words in shell_commands(line):
                found.append(Command(page, b.line + 1 + start, line.strip(), words))
    joined = "\n".join(prose)
    for m in INLINE.finditer(joined):
        line = joined.count("\n", 0, m.start()) + 1
        for words in shell_commands(m.group(1).replace("\n", " ")):
            found.append(Command(page, line, m.group(1), words))
    return found


def misplaced_commands(text: str, page: str) -> list[str]:
    """Command lines in a block that is neither bash nor console: they would not be checked."""
    blocks, _ = parse(text, page)
    return [
        f"{b.id}: {line.strip()!r}: commands go in a ```bash block"
        for b in blocks
        if b.lang not in ("bash", "console")
        for line in b.text.splitlines()
        if re.match(r"\s*(\$ |(\.venv/bin/)?rlvsim )", line)
    ]


#: programs of other tools, shown for set-up (or to run a Dask cluster): not checked here
OTHER_TOOLS = {"cd", "pip", "pip3", "dask", "git", "echo"}
#: ``python -m`` modules of other tools
OTHER_MODULES = {"venv", "pip", "pytest"}


def classify(words: tuple[str, ...]):
    """``("rlvsim", args)``, ``("benchmarks", module, args)``, ``None`` (another tool) or
    ``("unknown", reason)``."""
    words = list(words)
    while words and re.fullmatch(r"[A-Za-z_]\w*=.*", words[0]):  # VAR=value before a command
        words.pop(0)
    if not words:
        return None
    program = words[0].rsplit("/", 1)[-1]
    if program == "rlvsim":
        return ("rlvsim", words[1:])
    if re.fullmatch(r"python(3(\.\d+)?)?", program):
        if "-m" not in words[1:-1]:
            return ("unknown", f"{program} without -m: not a command this test knows")
        i = words.index("-m")
        module = words[i + 1]
        if module == "benchmarks" or module.startswith("benchmarks."):
            return ("benchmarks", module, words[i + 2 :])
        if module in OTHER_MODULES:
            return None
        return ("unknown", f"python -m {module}: not a module this test knows (OTHER_MODULES)")
    if program in OTHER_TOOLS:
        return None
    return ("unknown", f"{words[0]}: not a program this test knows (OTHER_TOOLS)")


def _clean(token: str) -> str:
    """A word without the brackets of an optional part (``[--json``, ``FILE]``)."""
    return token.lstrip("[").rstrip("]")


def _is_option(token: str) -> bool:
    return token.startswith("-") and token != "-" and not re.fullmatch(r"-\d.*", token)


def _in_help(option: str, text: str) -> bool:
    return re.search(rf"(?<![\w-]){re.escape(option)}(?![\w-])", text) is not None


@functools.cache
def rlvsim_help(path: tuple[str, ...]) -> str:
    from typer.testing import CliRunner

    from rlvsim.cli import app

    # no persistent compilation cache switched on by the callback; wide: no option wrapped
    env = {"RLVSIM_CACHE_DIR": "", "TERMINAL_WIDTH": "250", "COLUMNS": "250"}
    result = CliRunner().invoke(app, [*path, "--help"], env=env)
    shown = " ".join(["rlvsim", *path, "--help"])
    assert result.exit_code == 0, f"`{shown}` exited with {result.exit_code}:\n{result.output}"
    return result.output


def check_rlvsim(args: list[str], where: str) -> None:
    import typer

    from rlvsim.cli import app

    command = typer.main.get_command(app)
    path: list[str] = []
    used: dict[tuple[str, ...], list[str]] = {(): []}  # command path -> the options given to it
    for token in filter(None, map(_clean, args)):
        if _is_option(token):
            used[tuple(path)].append(token.partition("=")[0])
        elif isinstance(getattr(command, "commands", None), dict):  # a group: the next word names a subcommand
            if token == "...":
                break
            assert token in command.commands, (
                f"{where}: `rlvsim {' '.join([*path, token])}`: no command {token!r} in "
                f"`rlvsim {' '.join(path)}` (commands: {', '.join(command.commands)})"
            )
            command = command.commands[token]
            path.append(token)
            used[tuple(path)] = []
        # else: an argument or an option's value
    for level, options in used.items():
        text = rlvsim_help(level)
        for option in options:
            shown = " ".join(["rlvsim", *level, "--help"])
            assert _in_help(option, text), f"{where}: option {option} is not in `{shown}`:\n{text}"


@functools.cache
def benchmarks_help() -> str:
    from benchmarks.harness import cli

    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit) as exit_info:
        cli(["--help"])
    assert exit_info.value.code == 0, f"`python -m benchmarks --help` exited with {exit_info.value.code}"
    return out.getvalue()


def check_benchmarks(module: str, args: list[str], where: str) -> None:
    assert importlib.util.find_spec(module) is not None, f"{where}: no module {module}"
    if module != "benchmarks":
        return  # an internal entry point (a worker, a peer): that it exists is what is shown
    text = benchmarks_help()
    for token in map(_clean, args):
        if _is_option(token):
            option = token.partition("=")[0]
            assert _in_help(option, text), f"{where}: option {option} is not in `python -m benchmarks --help`:\n{text}"


def check_command(words: tuple[str, ...], where: str) -> None:
    kind = classify(words)
    assert kind is not None, f"{where}: {' '.join(words)}: another tool's command, not checked"
    assert kind[0] != "unknown", f"{where}: {kind[1]}"
    if kind[0] == "rlvsim":
        check_rlvsim(kind[1], where)
    else:
        check_benchmarks(kind[1], kind[2], where)


ALL_COMMANDS = [c for page in PAGE_NAMES for c in commands_of((ROOT / page).read_text(encoding="utf-8"), page)]
CHECKED_COMMANDS = [c for c in ALL_COMMANDS if classify(c.words) is not None]


# ------------------------------------------------------------------------------ running Python


def imported_modules(tree: ast.AST) -> set[str]:
    """Every module an import statement of ``tree`` loads (``import a.b``: a and a.b)."""
    found = set()
    for node in ast.walk(tree):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        for name in names:
            parts = name.split(".")
            found.update(".".join(parts[: k + 1]) for k in range(len(parts)))
    return found


def _dotted(node: ast.AST) -> list[str] | None:
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if isinstance(node, ast.Name):
        return [node.id, *reversed(parts)]
    return None


def _is_module(name: str) -> bool:
    try:
        return importlib.util.find_spec(name) is not None
    except (ImportError, ValueError):
        return False


def unimported_uses(sources: list[str]) -> list[str]:
    """``rlvsim.x.y`` used in blocks run in order where ``rlvsim.x`` (a subpackage) was not
    imported by them: ``import rlvsim`` imports none of its subpackages."""
    imported: set[str] = set()
    problems = []
    for source in sources:
        tree = ast.parse(textwrap.dedent(source))
        imported |= imported_modules(tree)
        inner = {id(n.value) for n in ast.walk(tree) if isinstance(n, ast.Attribute)}  # part of a longer chain
        for node in ast.walk(tree):
            chain = _dotted(node) if isinstance(node, ast.Attribute) and id(node) not in inner else None
            if not chain or chain[0] != "rlvsim":
                continue
            if "rlvsim" not in imported:
                problems.append(f"{'.'.join(chain)}: rlvsim is not imported")
                continue
            for k in range(2, len(chain) + 1):
                name = ".".join(chain[:k])
                if not _is_module(name):
                    break
                if name not in imported:
                    problems.append(f"{'.'.join(chain)}: {name} is used but not imported")
                    break
    return problems


def _literal_in_comment(comment: str):
    """The Python literal a comment starts with (``# -0.416``, ``# ('ft_s', 'rad_s'): ...``),
    as ``(value, text)``, or None."""
    text = comment.lstrip("#").strip()
    if not text:
        return None
    if text[0] in "([{'\"":
        for end in range(1, len(text) + 1):
            try:
                return ast.literal_eval(text[:end]), text[:end]
            except (ValueError, SyntaxError, MemoryError, RecursionError):
                continue
        return None
    m = re.match(r"[-+]?\d+(\.\d+)?([eE][-+]?\d+)?(?![\w.])", text)
    return (ast.literal_eval(m.group(0)), m.group(0)) if m else None


def _digits_tolerance(text: str) -> float:
    """One unit in the last digit shown."""
    mantissa, _, exponent = text.lower().partition("e")
    decimals = len(mantissa.partition(".")[2])
    return 10.0 ** (-decimals + (int(exponent) if exponent else 0))


def check_shown_value(value, literal, text: str, where: str) -> None:
    if isinstance(literal, bool) or not isinstance(literal, int | float):
        shown = tuple(value) if isinstance(literal, tuple) and not isinstance(value, str) else value
        assert shown == literal, f"{where}: the doc shows {text}, the code gives {value!r}"
        return
    number = float(value)
    assert abs(number - literal) <= _digits_tolerance(text) * (1 + 1e-9), (
        f"{where}: the doc shows {text}, the code gives {number!r}"
    )


def run_block(block: Block, namespace: dict) -> list:
    """Run a block statement by statement in ``namespace``, as at an interactive prompt;
    returns the values of its expression lines. Tracebacks point at the doc's lines."""
    filename = str(ROOT / block.page)
    tree = ast.parse(block.text, filename=filename)
    ast.increment_lineno(tree, block.line)
    comments = {
        tok.start[0] + block.line: tok.string
        for tok in tokenize.generate_tokens(io.StringIO(block.text).readline)
        if tok.type == tokenize.COMMENT
    }
    values = []
    for statement in tree.body:
        if isinstance(statement, ast.Expr):
            value = eval(compile(ast.Expression(statement.value), filename, "eval"), namespace)
            values.append(value)
            shown = _literal_in_comment(comments.get(statement.end_lineno, ""))
            if shown is not None:
                check_shown_value(value, *shown, f"{block.page}:{statement.end_lineno}")
        else:
            exec(compile(ast.Module([statement], type_ignores=[]), filename, "exec"), namespace)
    return values


#: a string of a block that names a file (``"case2_steps_cafhc.nc"``, ``"examples/...py:PD"``)
FILE_NAME = re.compile(r"[\w.-]+(/[\w.-]+)*\.(nc|csv|md|json|png|pdf|html|toml|py|zarr|dml|txt)")


def named_files(source: str) -> list[str]:
    names = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            path = node.value.split(":")[0]
            if FILE_NAME.fullmatch(path):
                names.append(path)
    return names


def _given_readme():
    """README.md passes a controller's parameters from my_pid.toml: the reader's file."""
    Path("my_pid.toml").write_text('natural_frequency = { value = [3.0, 3.0, 3.0], unit = "rad/s" }\n')


def _given_metrics():
    """docs/metrics.md reads back cmp/metrics.csv, which a compare run with --out cmp wrote."""
    import rlvsim

    rlvsim.compare(["case2"], ["pid"], out="cmp")


#: the files a page presumes (made in the working directory before its blocks run)
GIVEN = {"README.md": _given_readme, "docs/metrics.md": _given_metrics}


def _check_readme(ns, text):
    import pandas as pd
    import xarray as xr

    assert set(ns["result"].dataset["error"].dims) == {"time", "channel"}
    assert float(ns["result"].dataset["time"][-1]) == pytest.approx(8.0)  # shortened: 1 s past the last jump
    assert isinstance(ns["df"], pd.DataFrame) and ns["df"].attrs["units"]["iae"] == "deg s"
    assert set(ns["df"]["controller"]) == {"cafhc", "pid"}
    assert isinstance(ns["done"].runs["case2"]["pid"], xr.Dataset)


def _check_metrics(ns, text):
    from rlvsim.analysis.compare import COLUMNS

    table = ns["table"]
    assert list(table.columns) == list(COLUMNS)
    assert table.attrs["units"]["iae"] == "deg s"  # as the block's comment says


#: docs/trim.md's comments: (the claim, its number as a group; what the block computed)
TRIM_CLAIMS = [
    (r"# moments: elevator (\S+) deg", lambda ns: math.degrees(ns["point"].controls["elevator"])),
    (r"# alpha free: (\S+) deg", lambda ns: math.degrees(ns["level"].alpha)),
    (r"V_dot (\S+) m/s2", lambda ns: ns["level"].derivatives["V_dot"]),
    (r"# bank (\S+) deg", lambda ns: math.degrees(ns["turn"].bank)),
    (r"# gamma free: (\S+) deg", lambda ns: math.degrees(ns["glide"].gamma)),
]


def _check_trim(ns, text):
    (block,) = [b for b in python_blocks("docs/trim.md") if "rlvsim.trim(" in b.text]
    for claim, computed in TRIM_CLAIMS:
        m = re.search(claim, block.text)
        assert m, f"docs/trim.md's example no longer says {claim!r}: update TRIM_CLAIMS"
        check_shown_value(computed(ns), float(m.group(1)), m.group(1), f"docs/trim.md: {m.group(0)}")
    assert ns["run"].completed and float(ns["run"].dataset["time"][-1]) == pytest.approx(3.0)


PAGE_CHECKS = {"README.md": _check_readme, "docs/metrics.md": _check_metrics, "docs/trim.md": _check_trim}

RUN_PAGES = [p for p in PAGE_NAMES if any(b.reason is None for b in python_blocks(p))]
NOT_RUN = [b for p in PAGE_NAMES for b in python_blocks(p) if b.reason is not None]


def short_duration(scenario) -> float:
    """``SHORT_S``, or 1 s past the scenario's last reference step (a doublet's last jump:
    a step's metrics are measured from its time, and a window that starts after the run's
    end is refused), whole seconds; at most its own duration."""
    import numpy as np

    last = 0.0
    if scenario.spec.reference is not None:
        p = scenario.reference_params()
        steps = np.asarray(p.step_time)[np.asarray(p.step_amplitude) != 0]
        last = float(steps.max()) if steps.size else 0.0
    return min(scenario.spec.simulation.duration, max(SHORT_S, math.ceil(last) + 1.0))


@pytest.fixture
def short_scenarios(monkeypatch):
    """Every scenario ``load_scenario`` loads is flown for ``short_duration`` s."""
    from rlvsim.scenario import build, load_scenario

    original = build.scenario_from_dict

    def shortened(*args, **kwargs):
        scenario = original(*args, **kwargs)
        duration = short_duration(scenario)
        if duration < scenario.spec.simulation.duration:
            scenario = scenario.with_duration(duration)
        return scenario

    monkeypatch.setattr(build, "scenario_from_dict", shortened)
    assert load_scenario("case2").spec.simulation.duration == SHORT_S, "the shortening no longer reaches load_scenario"


# ------------------------------------------------------------------------------ the tests


def test_the_pages_have_the_blocks_this_test_reads():
    assert len(PAGES) > 10 and PAGES[0].name == "README.md"
    assert len(RUN_PAGES) >= 5 and len(NOT_RUN) >= 8
    assert len(CHECKED_COMMANDS) >= 60
    for page in PAGE_NAMES:  # every bash block shows at least one command that is checked
        for b in page_blocks(page)[0]:
            if b.lang in ("bash", "console"):
                assert any(
                    c.page == page and b.line < c.line <= b.line + b.text.count("\n") for c in CHECKED_COMMANDS
                ), f"{b.id}: no rlvsim or benchmarks command found in the block"


def test_every_python_block_is_run_or_says_why_not():
    problems = [p for page in PAGE_NAMES for p in marker_problems((ROOT / page).read_text(encoding="utf-8"), page)]
    assert not problems, "\n".join(problems)


def test_commands_are_shown_in_bash_blocks():
    problems = [p for page in PAGE_NAMES for p in misplaced_commands((ROOT / page).read_text(encoding="utf-8"), page)]
    assert not problems, "\n".join(problems)


@pytest.mark.parametrize("command", CHECKED_COMMANDS, ids=[c.id for c in CHECKED_COMMANDS])
def test_every_command_shown_has_its_help_and_options(command):
    check_command(command.words, f"{command.page}:{command.line}: `{command.source}`")


@pytest.mark.parametrize("block", NOT_RUN, ids=[b.id for b in NOT_RUN])
def test_a_block_not_run_parses_and_its_imports_resolve(block):
    tree = ast.parse(textwrap.dedent(block.text), filename=f"{block.page}:{block.line}")
    for node in tree.body:
        if isinstance(node, ast.Import | ast.ImportFrom):
            exec(compile(ast.Module([node], type_ignores=[]), f"{block.page}:{block.line}", "exec"), {})


@pytest.mark.parametrize("page", RUN_PAGES)
def test_the_python_blocks_import_the_subpackages_they_use(page):
    problems = unimported_uses([b.text for b in python_blocks(page) if b.reason is None])
    assert not problems, f"{page}: " + "; ".join(problems)


@pytest.mark.slow
@pytest.mark.parametrize("page", RUN_PAGES)
def test_the_python_blocks_of_the_page_run(page, short_scenarios, tmp_path, monkeypatch):
    import matplotlib.pyplot as plt

    from rlvsim.sim.result import SimulationResult

    monkeypatch.chdir(tmp_path)
    (tmp_path / "examples").symlink_to(ROOT / "examples", target_is_directory=True)
    if page in GIVEN:
        GIVEN[page]()
    namespace: dict = {"__name__": "__doc__"}
    try:
        for block in python_blocks(page):
            if block.reason is not None:
                continue
            before = dict(namespace)
            values = run_block(block, namespace)
            for name in named_files(block.text):
                assert Path(name).exists(), f"{block.id}: the block names {name}, which neither it nor GIVEN made"
            bound = [v for k, v in namespace.items() if before.get(k) is not v]
            for value in values + bound:
                if isinstance(value, SimulationResult):
                    assert value.completed, f"{block.id}: {value.scenario} with {value.controller}: {value.status}"
        if page in PAGE_CHECKS:
            PAGE_CHECKS[page](namespace, (ROOT / page).read_text(encoding="utf-8"))
    finally:
        plt.close("all")


# ------------------------------------------------------------------------------ the checks fail


@pytest.mark.parametrize(
    "words, message",
    [
        (("rlvsim", "compare", "case2", "--controler", "pid"), "option --controler is not in `rlvsim compare --help`"),
        (("rlvsim", "campain", "run", "x.toml"), "no command 'campain'"),
        (("rlvsim", "campaign", "replay", "s.zarr", "1", "--metrics-only"), "option --metrics-only is not in"),
        (("rlvsim", "--debg", "list"), "option --debg is not in `rlvsim --help`"),
        (("python", "-m", "benchmarks", "--quik"), "option --quik is not in `python -m benchmarks --help`"),
        (("python", "-m", "benchmarks.nothere"), "no module benchmarks.nothere"),
        (("rlvsm", "run", "case2"), "rlvsm: not a program this test knows"),
    ],
)
def test_the_command_check_catches_a_wrong_command(words, message):
    with pytest.raises(AssertionError, match=re.escape(message)):
        check_command(words, "x.md:1")


def test_the_command_reading_follows_the_shell():
    assert shell_commands('python3 -m venv .venv && .venv/bin/pip install -e ".[test]"  # c') == [
        ("python3", "-m", "venv", ".venv"),
        (".venv/bin/pip", "install", "-e", ".[test]"),
    ]
    text = "a `rlvsim run case1 --out TMP` b\n```\nrlvsim list\n```\n```console\n$ rlvsim list\nout\n```\n"
    assert [c.words for c in commands_of(text, "x.md")] == [
        ("rlvsim", "list"),
        ("rlvsim", "run", "case1", "--out", "TMP"),
    ]
    assert misplaced_commands(text, "x.md") == ["x.md:2: 'rlvsim list': commands go in a ```bash block"]


def test_the_marker_check_catches_a_missing_reason_and_a_stray_marker():
    text = (
        "<!-- not run -->\n```python\nx = 1\n```\n\n"
        "<!-- not run: excerpt of examples/controllers/nothere.py -->\n```python\nx = 1\n```\n\n"
        "<!-- not run: a marker that has lost its block -->\n\n```python\nx = 1\n```\n"
    )
    problems = marker_problems(text, "x.md")
    assert len(problems) == 3, problems
    assert "not `<!-- not run: REASON -->`" in problems[0]
    assert "nothere.py, which does not exist" in problems[1]
    assert problems[2].startswith("x.md:11: a not-run marker that is not on the line before")
    unmarked = "```python\nx = 1\n```\n"
    assert marker_problems(unmarked, "x.md") == [] and parse(unmarked, "x.md")[0][0].reason is None  # run


def test_the_static_check_catches_a_subpackage_used_without_its_import():
    assert unimported_uses(['rlvsim.simulate("case1")']) == ["rlvsim.simulate: rlvsim is not imported"]
    assert unimported_uses(['import rlvsim\nrlvsim.sim.run.simulate("case2")']) == [
        "rlvsim.sim.run.simulate: rlvsim.sim is used but not imported"
    ]
    assert (
        unimported_uses(["import rlvsim", "import rlvsim.sim.run\nrlvsim.sim.run.simulate('x')", "rlvsim.trim"]) == []
    )


def test_a_value_shown_in_a_comment_is_checked_to_its_digits():
    assert _literal_in_comment("# -0.416") == (-0.416, "-0.416")
    assert _literal_in_comment("# ('ft_s', 'rad_s'): the file's units") == (("ft_s", "rad_s"), "('ft_s', 'rad_s')")
    assert _literal_in_comment("# the file's own checkData") is None
    assert _literal_in_comment("# (see below)") is None
    check_shown_value(-0.4164, -0.416, "-0.416", "x")
    with pytest.raises(AssertionError, match="the doc shows -0.416"):
        check_shown_value(-0.4185, -0.416, "-0.416", "x")
    with pytest.raises(AssertionError, match="the doc shows"):
        check_shown_value(("a", "c"), ("a", "b"), "('a', 'b')", "x")

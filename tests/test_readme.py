"""Every code block of README.md run as it is written (issue 46, deliverable 4), so that a stale
snippet fails: the blocks are found in the README itself (a block added later is covered with no
edit here), each ```bash command and each ```python block in the order the README gives them, in
one copy of the repository (a temporary folder: they write runs/, tables and the like there, never
into the working tree), as a newcomer types them in a fresh clone.

What is stubbed, and only that (tests/_readme_python.py, the `python` and `pip` on their PATH):
the fast tier sets the run length ($MJX_MIPS_TEST_RUN_LENGTH=1: a run of the search goes one
iteration, a test session runs one test); the full tier runs every command in full but the
README's own test command, which runs its first test in both tiers (.ci/run runs that command
whole, right before the full tier: inside the full tier it would run the fast tier twice). `pip
install` is checked, not done, in both: every extra it names declared, every requirement
installed at an allowed version (an install would change the environment under test). A command
whose README comment says "(GPU)" is for a GPU machine: the suite runs on the CPU
(tests/conftest.py), so it is skipped, said so. A block in a language other than bash and
python fails the test that lists the blocks; text (the layout) is a block without a language.
"""
import os
import pathlib
import re
import shutil
import subprocess
import sys
from typing import NamedTuple

import pytest

from _cli import ENV

ROOT = pathlib.Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
RUNNERS = {"bash": "bash", "sh": "bash", "shell": "bash", "python": "python"}
SANDBOX = "MJX_MIPS_README_SANDBOX"  # set in the copy's commands: the README's own `pytest` skips this file
# Not copied into the sandbox: what is no part of a fresh clone (a user's runs, caches, builds).
NOT_COPIED = (".git", "runs", "outputs", "multirun", "__pycache__", ".pytest_cache", "*.egg-info", "build", "dist", ".jax_cache")


class Block(NamedTuple):
    line: int  # of the opening fence
    language: str
    code: str


class Command(NamedTuple):
    line: int  # in README.md
    runner: str  # "bash" (a command line) or "python" (a whole block)
    text: str


def blocks(text: str) -> list[Block]:
    """Every fenced code block of a Markdown text: its line, its language ("" for none) and code."""
    found = []
    for m in re.finditer(r"^```([^\n`]*)\n(.*?)^```[ \t]*$", text, re.S | re.M):
        found.append(Block(text.count("\n", 0, m.start()) + 1, m.group(1).strip(), m.group(2)))
    return found


def commands(block: Block) -> list[Command]:
    """A bash block's commands, one per logical line (a trailing backslash continues it; blank and
    comment lines skipped), or a python block as one."""
    if RUNNERS[block.language] == "python":
        return [Command(block.line, "python", block.code)]
    out, pending, start = [], "", 0
    for i, line in enumerate(block.code.splitlines(), block.line + 1):
        if not pending:
            start = i
        if line.endswith("\\"):
            pending += line[:-1] + " "
            continue
        line, pending = pending + line, ""
        if line.strip() and not line.lstrip().startswith("#"):
            out.append(Command(start, "bash", line))
    return out


def is_for_a_gpu(command: Command) -> bool:
    """A command line whose comment says it is for a GPU ("... # benchmarks (GPU)")."""
    return command.runner == "bash" and "#" in command.text and "(GPU)" in command.text.split("#", 1)[1]


BLOCKS = blocks(README.read_text())
COMMANDS = [c for b in BLOCKS if b.language in RUNNERS for c in commands(b)]


def test_every_block_is_one_this_test_runs_or_text():
    """A block is bash or python, run below, or has no language (text, such as the layout)."""
    assert BLOCKS, "README.md holds no code block"
    strange = [f"README.md:{b.line} ({b.language})" for b in BLOCKS if b.language and b.language not in RUNNERS]
    assert not strange, f"code blocks in languages this test does not run: {', '.join(strange)}; mark text as a block without one"
    assert any(c.runner == "bash" for c in COMMANDS) and any(c.runner == "python" for c in COMMANDS)


def _copy_of_the_repository(into: pathlib.Path) -> pathlib.Path:
    """The repository as a fresh clone has it: in a git work tree the files git tracks or would
    (what .gitignore leaves out, a user's runs and the README's own outputs, is not copied), else
    every file but NOT_COPIED; the package's links to tasks/ and sweeps/ made as the checkout has them."""
    listed = subprocess.run(["git", "-C", str(ROOT), "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                            capture_output=True) if shutil.which("git") else None
    if listed is None or listed.returncode != 0:
        shutil.copytree(ROOT, into, symlinks=True, ignore=shutil.ignore_patterns(*NOT_COPIED))
        return into
    for name in filter(None, listed.stdout.decode().split("\0")):
        source, target = ROOT / name, into / name
        if source.is_file() and not source.is_symlink():
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, target)
    for link in ("mjx_mips/tasks", "mjx_mips/sweeps"):
        if (ROOT / link).is_symlink() and not os.path.lexists(into / link):
            (into / link).symlink_to(os.readlink(ROOT / link))
    return into


@pytest.fixture(scope="module")
def sandbox(tmp_path_factory, request):
    """(the copy, the environment its commands run with): `python` and `pip` on the PATH run
    tests/_readme_python.py; the run length stubbed in the fast tier."""
    if os.environ.get(SANDBOX):
        pytest.skip("this is the README's own test command, run by tests/test_readme.py: it does not run the README again")
    tmp = tmp_path_factory.mktemp("readme")
    repo = _copy_of_the_repository(tmp / "clone")
    shims = tmp / "bin"
    shims.mkdir()
    runner = pathlib.Path(__file__).resolve().parent / "_readme_python.py"
    for name, first in (("python", ""), ("python3", ""), ("pip", " --pip")):
        shim = shims / name
        shim.write_text(f'#!/bin/sh\nexec "{sys.executable}" "{runner}"{first} "$@"\n')
        shim.chmod(0o755)
    env = dict(ENV, PATH=f"{shims}{os.pathsep}{ENV.get('PATH', '')}", **{SANDBOX: "1"})
    env.pop("MJX_MIPS_TEST_RUN_LENGTH", None)
    if not request.config.getoption("--full"):
        env["MJX_MIPS_TEST_RUN_LENGTH"] = "1"
    return repo, env


@pytest.mark.parametrize("command", COMMANDS, ids=[f"README.md:{c.line}" for c in COMMANDS])
def test_the_readme_runs_as_written(sandbox, command):
    """The command (or block) exits 0 in the copy, after every one above it ran there."""
    if is_for_a_gpu(command):
        pytest.skip(f"README.md:{command.line} is for a GPU machine (its comment says so); the suite runs on the CPU")
    repo, env = sandbox
    if command.runner == "bash" and re.search(r"\bpytest\b", command.text):
        # The README's test command is .ci/run's first step, run there whole right before the full
        # tier; inside the suite it runs its first test (the fast tier's stub), in both tiers.
        env = dict(env, MJX_MIPS_TEST_RUN_LENGTH="1")
    if command.runner == "python":
        script = repo.parent / f"readme_block_{command.line}.py"
        script.write_text(command.text)
        argv = ["python", str(script)]
    else:
        argv = ["bash", "-c", command.text]
    r = subprocess.run(argv, cwd=repo, env=env, capture_output=True, text=True, timeout=3600)
    shown = command.text if command.runner == "bash" else command.text.strip().splitlines()[0] + " ..."
    assert r.returncode == 0, (f"README.md:{command.line}: `{shown}` exited with status {r.returncode}:\n"
                               f"{r.stderr[-3000:]}\n{r.stdout[-1000:]}")

"""`python` and `pip` as README.md's code blocks call them, for tests/test_readme.py, which puts
a `python` and a `pip` that run this file first on the PATH of every block it runs:

    python tests/_readme_python.py SCRIPT ARGS | -m MODULE ARGS | -c CODE ARGS   (what `python ...` does)
    python tests/_readme_python.py --pip install [-e] PATH[EXTRAS] ...           (what `pip ...` does)

`python` runs its script, module or code as the interpreter would (sys.argv, sys.path[0],
__main__). With $MJX_MIPS_TEST_RUN_LENGTH=N (the fast tier) the run length is stubbed, and
nothing else: every run of the search goes N iterations at most (RunSettings.iterations capped
where a run's settings are made, so its folder says so; train.steps, the one loop, stops after N,
for the studies' own loops), and a test session runs its first N tests (tests/conftest.py).

`pip install` is checked, not done: an install inside a test would change the environment the
suite runs in (and offline, it could not fetch its build backend). For each PATH[EXTRAS] it reads
PATH/pyproject.toml, and every extra named must be one it declares, and every requirement of the
project and of those extras must be installed at a version its specifier allows (what pip's
resolver would check first). Exit status 1 with one line naming the first that is not.
"""
import os
import pathlib
import re
import runpy
import sys

RUN_LENGTH = "MJX_MIPS_TEST_RUN_LENGTH"


def _cap_run_length(n: int) -> None:
    """Every run at most n iterations (module docstring)."""
    from mjx_mips.experiment import config, train

    post_init = config.RunSettings.__post_init__

    def capped(self) -> None:
        post_init(self)
        if self.iterations > n:
            object.__setattr__(self, "iterations", n)

    config.RunSettings.__post_init__ = capped
    steps = train.steps

    def capped_steps(search, state, keys, start, stop, *a, **kw):
        return steps(search, state, keys, start, min(stop, start + n), *a, **kw)

    train.steps = capped_steps


def _pip(argv: list[str]) -> int:
    """`pip install` checked (module docstring). -> exit status."""
    import tomllib
    from importlib import metadata

    from packaging.requirements import Requirement

    if argv[:1] != ["install"]:
        print(f"the README test runs `pip install` only, not `pip {' '.join(argv)}`", file=sys.stderr)
        return 1
    for spec in (a for a in argv[1:] if not a.startswith("-")):
        m = re.fullmatch(r"(.*?)(?:\[([^\]]*)\])?", spec)
        path, extras = pathlib.Path(m.group(1) or "."), [e.strip() for e in (m.group(2) or "").split(",") if e.strip()]
        project = tomllib.loads((path / "pyproject.toml").read_text())["project"]
        optional = project.get("optional-dependencies", {})
        unknown = [e for e in extras if e not in optional]
        if unknown:
            print(f"pip install {spec}: {path / 'pyproject.toml'} declares no extra {unknown[0]!r} (it has {', '.join(optional)})",
                  file=sys.stderr)
            return 1
        for text in project.get("dependencies", []) + [r for e in extras for r in optional[e]]:
            req = Requirement(text)
            if req.marker is not None and not req.marker.evaluate():
                continue
            try:
                have = metadata.version(req.name)
            except metadata.PackageNotFoundError:
                print(f"pip install {spec}: {req.name} ({text}) is not installed", file=sys.stderr)
                return 1
            if not req.specifier.contains(have, prereleases=True):
                print(f"pip install {spec}: {req.name} {have} is installed, {text} is required", file=sys.stderr)
                return 1
        print(f"pip install {spec}: every requirement of {project['name']}{'[' + ','.join(extras) + ']' if extras else ''} "
              "is installed (checked, not installed: tests/_readme_python.py)")
    return 0


def main(argv: list[str]) -> None:
    if argv[:1] == ["--pip"]:
        sys.exit(_pip(argv[1:]))
    length = os.environ.get(RUN_LENGTH)
    if argv[:1] == ["-m"]:
        module, args = argv[1], argv[2:]
        if length and module != "pytest":  # a test session's run length is its tests (conftest.py)
            _cap_run_length(int(length))
        sys.argv = [module, *args]
        sys.path[0] = os.getcwd()  # as `python -m` sets it
        runpy.run_module(module, run_name="__main__", alter_sys=True)
        return
    if length:
        _cap_run_length(int(length))
    if argv[:1] == ["-c"]:
        sys.argv = ["-c", *argv[2:]]
        sys.path[0] = ""
        exec(compile(argv[1], "<string>", "exec"), {"__name__": "__main__"})
        return
    script, args = argv[0], argv[1:]
    sys.argv = [script, *args]
    sys.path[0] = str(pathlib.Path(script).resolve().parent)  # as `python <script>` sets it
    runpy.run_path(script, run_name="__main__")


if __name__ == "__main__":
    main(sys.argv[1:])

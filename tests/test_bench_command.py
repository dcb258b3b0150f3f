"""sweeps/bench.py and bench_default_run.py: the start-up cut at the runner's marks and JAX's
logs summed, records added by two processes at once all kept, only its own lines of a partial log
removed, a failed run's status and line passed on, bad benchmark input one line.
"""
from __future__ import annotations

import json
import subprocess
import sys


from _builders import benchmark_records
from _cli import ENV, stderr_lines


def test_bench_default_run_cuts_the_wall_time_at_the_runners_marks_and_sums_the_logs():
    """parts: the wall time from the start to the exit cut at the first mark of each event (a
    multirun's later jobs repeat them), adding up to the whole; None for a run that did not mark
    every event. imports_seconds: the top-level imports of `python -X importtime`, each inner one
    counted inside its parent's cumulative time. compile_seconds: JAX's log per program, tracing
    (to a jaxpr and to MLIR) apart from XLA's compilation."""
    from mjx_mips.commands.bench_default_run import compile_seconds, imports_seconds, parts

    marks = [("cli", 11.0), ("compile", 13.5), ("iterate", 20.0), ("iterated", 30.0), ("written", 30.5), ("cli", 40.0)]
    cut = parts(10.0, marks, 31.0)
    assert cut == {"start": 1.0, "setup": 2.5, "compile": 6.5, "loop": 10.0, "finish": 0.5, "exit": 0.5}
    assert sum(cut.values()) == 31.0 - 10.0
    assert parts(10.0, marks[:3], 31.0) is None
    log = ("import time: self [us] | cumulative | imported package\n"
           "import time:       120 |        120 |   _io\n"      # inside jax: not counted again
           "import time:      2000 |    1500000 | jax\n"
           "import time:        10 |     250000 | mujoco\n"
           "error: something\n")
    assert imports_seconds(log) == 1.75
    log = ("WARNING:jax._src.dispatch:Finished tracing update_one for jit in 0.25 sec\n"
           "Finished jaxpr to MLIR module conversion jit(update_one) in 0.5 sec\n"
           "Finished XLA compilation of jit(update_one) in 3.0 sec\n"
           "Finished XLA compilation of jit(<lambda>) in 1.0 sec\n"
           "Finished XLA compilation of jit(update_one) in 1.0 sec\n")
    assert compile_seconds(log) == {"update_one": {"trace_s": 0.75, "compile_s": 4.0}, "<lambda>": {"trace_s": 0.0, "compile_s": 1.0}}



def test_two_processes_adding_benchmark_records_at_once_lose_none(tmp_path):
    """bench.py and bench_default_run.py add their records to one benchmarks.json (read, extend,
    rename): two at once, each adding 30 records one by one from the same instant, keep all 60."""
    path = tmp_path / "benchmarks.json"
    template = benchmark_records(tmp_path / "template.json", 1)  # a record as bench.py writes one
    code = ("import json, os, pathlib, sys, time\n"
            "from mjx_mips.commands.bench_report import add_records\n"
            "path, me = pathlib.Path(sys.argv[1]), sys.argv[2]\n"
            "(record,) = json.loads(pathlib.Path(sys.argv[3]).read_text())\n"
            "(path.parent / f'ready-{me}').touch()\n"
            "while len(list(path.parent.glob('ready-*'))) < 2:\n"
            "    time.sleep(0.001)\n"
            "for i in range(30):\n"
            "    add_records(path, [record | {'writer': me, 'i': i}])\n")
    procs = [subprocess.Popen([sys.executable, "-c", code, str(path), w, str(template)], env=ENV) for w in "ab"]
    assert [p.wait(timeout=300) for p in procs] == [0, 0]
    got = sorted((r["writer"], r["i"]) for r in json.loads(path.read_text()))
    assert got == [(w, i) for w in "ab" for i in range(30)]


def test_bench_removes_only_its_own_lines_of_the_partial_log(tmp_path, capsys, monkeypatch):
    """bench.py logs each record to benchmarks.json.partial (which survives a kill) and, once they
    are in benchmarks.json, takes its own lines out of it: a killed earlier bench's records there
    (which never reached benchmarks.json), its torn last line too, are kept. It used to delete
    the whole log."""
    from mjx_mips.commands import bench

    out = tmp_path / "out"
    out.mkdir()
    left = b'{"task": "viapoint", "impl": "mjx", "killed": true}\n{"task": "via'
    (out / "benchmarks.json.partial").write_bytes(left)
    monkeypatch.setattr(bench, "bench_em", lambda task, K, repeats: {"jax_ms": {"trajectory": 1.0}, "numpy_ms": 2.0, "mu_rel_err": 0.0})
    assert bench.main(["--tasks", "viapoint", "--skip", "cpu,mjx,iteration,fused", "--iter-K", "8", "--out", str(out)]) == 0
    (record,) = json.loads((out / "benchmarks.json").read_text())
    assert record["impl"] == "em_step" and record["iteration_ms"] == 1.0
    assert (out / "benchmarks.json.partial").read_bytes() == left + b"\n"  # a line of its own now
    assert bench.main(["--tasks", "viapoint", "--skip", "cpu,mjx,iteration,fused", "--iter-K", "8", "--out", str(out)]) == 0
    assert (out / "benchmarks.json.partial").read_bytes() == left + b"\n"
    (out / "benchmarks.json.partial").unlink()
    assert bench.main(["--tasks", "viapoint", "--skip", "cpu,mjx,iteration,fused", "--iter-K", "8", "--out", str(out)]) == 0
    assert not (out / "benchmarks.json.partial").exists() and len(json.loads((out / "benchmarks.json").read_text())) == 3





def test_a_failed_run_of_bench_default_run_is_its_status_and_its_line(tmp_path, capsys):
    """bench_default_run passes on the status and the line of a sweeps/run.py that refused its
    --run override (2, bad input; it was 1, "a bug"), and writes no record."""
    from mjx_mips.commands import bench_default_run

    assert bench_default_run.main(["--out", str(tmp_path / "out"), "--run", "task=nope"]) == 2
    (line,) = stderr_lines(capsys.readouterr().err)
    assert line.startswith("error: python sweeps/run.py task=nope exited with 2: task='nope': choose one of "), line
    assert not (tmp_path / "out" / "benchmarks.json").exists()


def test_bad_benchmark_input_is_one_line_and_status_2(tmp_path, capsys):
    """bench.py's --K and a benchmarks.json that is not a list of records (bench.py,
    bench_default_run.py, bench_report.py; bench_report.py: records that are not objects, lack
    the keys of every record, or those of their impl's table): one line, status 2, before any
    benchmark runs."""
    from mjx_mips.commands import bench, bench_default_run, bench_report

    out = tmp_path / "out"
    out.mkdir()
    (out / "benchmarks.json").write_text('{"not": "a list"}\n')
    records = json.loads(benchmark_records(tmp_path / "two.json", 2).read_text())
    numbers, partial, em_like = tmp_path / "numbers.json", tmp_path / "partial.json", tmp_path / "em_like.json"
    numbers.write_text('[1, 2, "x"]\n')
    partial.write_text(json.dumps([records[0], {k: v for k, v in records[1].items() if k not in ("K", "T")}]))
    em_like.write_text(json.dumps([records[0], records[1] | {"impl": "em_step"}]))  # em_step's table reads em_ms
    cases = [
        (bench, ["--tasks", "viapoint", "--K", "8,x", "--out", str(tmp_path / "other")], "error: argument --K: 'x' is not an integer"),
        (bench, ["--tasks", "viapoint", "--out", str(out)], f"error: {out / 'benchmarks.json'} is not a JSON list of records"),
        (bench_default_run, ["--out", str(out)], f"error: {out / 'benchmarks.json'} is not a JSON list of records"),
        (bench_report, ["--json", str(out / "benchmarks.json"), "--out", str(out)], f"error: {out / 'benchmarks.json'} is not a JSON list of records"),
        (bench_report, ["--json", str(benchmark_records(tmp_path / "b.json", 1)), "--extra", str(tmp_path / "none.md"), "--out", str(out)],
         f"error: --extra {tmp_path / 'none.md'}: No such file or directory"),
        (bench_report, ["--json", str(numbers), "--out", str(out)],
         f"error: {numbers}: record 0 is int, not a record (each record is an object with K, T, command, date, device, impl, task, "
         "versions)"),
        (bench_report, ["--json", str(partial), "--out", str(out)],
         f"error: {partial}: record 1 lacks K, T (each record is an object with K, T, command, date, device, impl, task, versions)"),
        (bench_report, ["--json", str(em_like), "--out", str(out)], f"error: {em_like}: a record lacks 'em_ms', which its impl's table shows"),
    ]
    for module, argv, message in cases:
        assert module.main(argv) == 2, (module.__name__, argv)
        assert stderr_lines(capsys.readouterr().err) == [message], (module.__name__, argv)
    assert sorted(p.name for p in out.iterdir()) == ["benchmarks.json"] and not (tmp_path / "other").exists()

"""Unwritable output paths (issue 7, item 7): one line naming the option, the value and why,
exit code 2, checked before the work starts (the work is replaced by a trap here), nothing
left behind."""

import os
from pathlib import Path

import pytest

from rollnoise_core import fileio
from rollnoise_core.cli import main

A_FILE = Path(__file__)  # an existing regular file: a path "under" it cannot be created


def _bad_paths(tmp_path):
    return {
        "proc": ("/proc/nope", "cannot create files in /proc"),
        "under a file": (str(A_FILE / "x"), f"{A_FILE} is not a directory"),
    }


@pytest.fixture
def trapped(monkeypatch):
    """Every command's real work raises: an output error must come before it."""
    from rollnoise_core import freqdomain, paper, timedomain, track

    def trap(*a, **k):
        raise AssertionError("the work started before the outputs were checked")

    for mod, name in (
        (freqdomain, "predict_bands"),
        (track, "receptance"),
        (timedomain, "Simulator"),
        (paper, "run"),
    ):
        monkeypatch.setattr(mod, name, trap)


COMMANDS = [
    (["predict", "--case", "soft-300"], "--out", True),
    (["predict", "--case", "soft-300"], "--json", False),
    (["predict", "--case", "soft-300"], "--plot", False),
    (["receptance", "--case", "soft-300"], "--json", False),
    (["receptance", "--case", "soft-300"], "--plot", False),
    (["simulate", "--case", "soft-300"], "--out", False),
    (["paper", "--cases", "soft-300"], "--out", True),
]


@pytest.mark.parametrize("kind", ["proc", "under a file"])
@pytest.mark.parametrize("argv,option,is_dir", COMMANDS, ids=[f"{c[0][0]} {c[1]}" for c in COMMANDS])
def test_unwritable_output(argv, option, is_dir, kind, trapped, capsys, tmp_path):
    value, why = _bad_paths(tmp_path)[kind]
    if argv[0] == "simulate":
        value += ".npz"
    assert main([*argv, option, value]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert err.startswith(f"rollnoise: error: {option} = {value!r}: ") and why in err, err


def test_file_option_given_a_directory(trapped, capsys, tmp_path):
    assert main(["predict", "--case", "soft-300", "--json", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err == f"rollnoise: error: --json = {str(tmp_path)!r}: is a directory; expected a file name\n"


def test_the_issue_reproducer_in_a_process():
    import subprocess
    import sys

    r = subprocess.run(
        [
            sys.executable,
            "-P",
            "-m",
            "rollnoise_core.cli",
            "predict",
            "--case",
            "soft-300",
            "--out",
            "/proc/nope",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2, r.stderr
    assert r.stderr == (
        "rollnoise: error: --out = '/proc/nope': cannot create files in /proc (No such file or directory)\n"
    )


def test_check_output_leaves_nothing_and_creates_no_directory(tmp_path):
    target = tmp_path / "a" / "b" / "out.json"
    assert fileio.check_output("--json", target) == target
    assert fileio.check_output("--out", tmp_path / "new" / "dir", directory=True) == tmp_path / "new" / "dir"
    assert list(tmp_path.iterdir()) == []  # the probe is gone, no directory was made
    with pytest.raises(ValueError, match=r"--out = .*: exists and is not a directory"):
        fileio.check_output("--out", A_FILE, directory=True)
    with pytest.raises(ValueError, match="is too long for this file system"):
        fileio.check_output("--json", tmp_path / ("x" * 250 + ".json"))
    with pytest.raises(ValueError, match="exists and is not a regular file"):
        fileio.check_output("--json", os.devnull)  # an atomic write would replace /dev/null
    with pytest.raises(ValueError, match="must be a path"):
        fileio.check_output("--json", "")


def test_writable_outputs_still_work(tmp_path):
    out = tmp_path / "new" / "r.json"
    assert main(["receptance", "--case", "soft-300", "--points", "20", "--json", str(out)]) == 0
    assert out.is_file()

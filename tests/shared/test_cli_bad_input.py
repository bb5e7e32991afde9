"""Commands given bad input answer with one line and a non-zero exit, never a traceback (issue 16):
log commands on files that are not MCAP, an --out that cannot be written, missions with bad
goals, a snapshot to an unwritable place."""

from __future__ import annotations

import pytest

from shared.cli import main as liftnav
from tests.conftest import GDC, GDC_BUILDING


@pytest.fixture
def junk(tmp_path):
    (tmp_path / "notes.txt").write_text("not a log\n")
    (tmp_path / "a_file").write_text("x")
    (tmp_path / "empty").mkdir()
    (tmp_path / "torn.mcap").write_bytes(b"\x89MCAP0\r\n" + b"\x06" * 40)
    return tmp_path


CASES = {
    "log info on a text file": (["log", "info", "{d}/notes.txt"], "not an MCAP file"),
    "log cat on an empty folder": (["log", "cat", "{d}/empty"], "holds no .mcap files"),
    "log diff with a missing file": (
        ["log", "diff", "{d}/nope.mcap", "{d}/torn.mcap"],
        "no such log file",
    ),
    "log export --out under a file": (
        ["log", "export", "{d}/torn.mcap", "--out", "{d}/a_file/out"],
        "a_file",
    ),
    "log replay of a text file": (
        ["log", "replay", "{d}/notes.txt", "--endpoint", "tcp/127.0.0.1:9"],
        "not an MCAP file",
    ),
    "mission without a floor": (["mission", "--to", "office_905"], "must be FLOOR:LOCATION"),
    "mission to a NaN pose": (["mission", "--to", "3:nan,2"], "finite"),
    "mission for a bad robot id": (
        ["mission", "--to", "3:200", "--robot", "r/1"],
        "invalid robot id",
    ),
    "mission with a negative timeout": (
        ["mission", "--to", "3:200", "--timeout-s", "-5"],
        "--timeout-s",
    ),
    "snapshot to an unwritable place": (
        [
            "sim",
            "snapshot",
            "--building",
            str(GDC_BUILDING),
            "--floor",
            "2",
            "--out",
            "{d}/a_file/x.png",
        ],
        "--out",
    ),
}


@pytest.mark.parametrize("name", list(CASES))
def test_bad_input_gives_one_line_and_a_non_zero_exit(name, junk, capsys):
    argv, needle = CASES[name]
    rc = liftnav([a.format(d=junk) for a in argv])
    out, err = capsys.readouterr()
    assert rc != 0 and "Traceback" not in out + err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("liftnav: error:") and needle in lines[0], err


def test_log_of_a_torn_file_reads_what_there_is(junk, capsys):
    assert liftnav(["log", "info", str(junk / "torn.mcap")]) == 0
    assert "truncated" in capsys.readouterr().out


def test_building_check_of_a_folder(capsys):
    assert liftnav(["building", "check", str(GDC)]) == 1
    out, err = capsys.readouterr()
    assert "is a folder" in out and err == ""


@pytest.mark.parametrize("how", ["-m", "-c"])
def test_as_a_module_too_a_command_error_is_one_line(tmp_path, how):
    """``python -m shared.cli`` (as the deploy files and the benches start it) printed the
    traceback of a CliError: __main__ is a second copy of the module, whose except did not
    match the error the commands raise."""
    import subprocess
    import sys

    start = {
        "-m": ["-m", "shared.cli"],
        "-c": ["-c", "import sys; from shared.cli import main; sys.exit(main())"],
    }[how]
    r = subprocess.run(
        [sys.executable, *start, "log", "cat", str(tmp_path / "nope.mcap")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert r.stderr.strip().splitlines() == [
        f"liftnav: error: {tmp_path / 'nope.mcap'}: no such log file or folder"
    ]

"""The console script: help lists every command; an unknown command is rejected."""

import subprocess
import sys

from surveynav import cli


def test_help_lists_commands(capsys):
    parser = cli.build_parser()
    text = parser.format_help()
    for name in cli.COMMANDS:
        assert name in text


def test_console_script_runs():
    out = subprocess.run([sys.executable, "-m", "surveynav.cli", "--version"], capture_output=True, text=True)
    assert out.returncode == 0 and "surveynav" in out.stdout


def test_closed_pipe_ends_quietly(tmp_path):
    """`surveynav decode ... | head -1`: no traceback when the reader stops early."""
    from pathlib import Path

    capture = next((Path(__file__).parent / "data" / "nmea").glob("*.nmea"), None)
    if capture is None:
        import pytest
        pytest.skip("no NMEA capture in tests/data/nmea")
    big = tmp_path / "big.nmea"  # far more output than a pipe buffers, so the write must fail
    big.write_bytes(capture.read_bytes() * 400)
    cmd = f"{sys.executable} -m surveynav.cli decode nmea {big} | head -c 10 >/dev/null"
    out = subprocess.run(["bash", "-o", "pipefail", "-c", cmd], capture_output=True, text=True)
    assert "Traceback" not in out.stderr and "BrokenPipe" not in out.stderr


def _cli(*argv, timeout=120):
    out = subprocess.run([sys.executable, "-m", "surveynav.cli", *map(str, argv)],
                         capture_output=True, text=True, timeout=timeout)
    assert "Traceback" not in out.stderr, out.stderr
    return out.returncode, out.stderr


def test_output_paths_and_numbers_are_checked_before_any_work(tmp_path):
    """A bad --out or --duration stops the command at once, naming the flag and the path or value
    (before: a traceback, for `experiment` only after every seed had run)."""
    afile = tmp_path / "afile"
    afile.write_text("x")
    missing = tmp_path / "no-such-dataset"  # never read: the arguments fail first
    cases = [
        (("export", missing, "--format", "csv", "--out", afile / "x.csv"), "--out", "is a file, not a folder"),
        (("export", missing, "--format", "kml", "--out", tmp_path), "--out", "is a folder"),
        (("export", missing, "--format", "csv", "--out", tmp_path / "x.csv", "--interval", "nan"),
         "--interval", "finite"),
        (("process", missing, "--json", tmp_path), "--json", "is a folder"),
        (("smooth", missing, "--out", afile / "s.csv"), "--out", "is a file"),
        (("report", missing, "--out", afile), "--out", "a folder is needed"),
        (("simulate", "--out", afile), "--out", "a folder is needed"),
        (("simulate", "--out", tmp_path / "s", "--duration", "-5"), "--duration", "above 0"),
        (("simulate", "--out", tmp_path / "s", "--seed", "-1"), "--seed", "0 or more"),
        (("experiment", "paper", "--out", afile), "--out", "a folder is needed"),
        (("log", "info", afile, "--gap", "0"), "--gap", "above 0"),
    ]
    for argv, flag, words in cases:
        rc, err = _cli(*argv)
        assert rc == 2 and flag in err and words in err, (argv, err)
    assert not (tmp_path / "s").exists()


def test_experiment_windows_past_the_drive_are_an_error(tmp_path):
    """The `short` drive moves for 90 s: the paper's windows (180-360 s) cannot be measured."""
    rc, err = _cli("experiment", "paper", "--scenario", "short", "--out", tmp_path / "e",
                   "--no-progress", "--jobs", "1")
    assert rc == 2 and "--windows 180:360 s: past the end of the drive" in err, err
    rc, err = _cli("experiment", "paper", "--scenario", "short", "--duration", "30",
                   "--out", tmp_path / "e", "--no-progress", "--jobs", "1")
    assert rc == 2 and "ends before the vehicle moves" in err, err


def test_a_bad_listen_endpoint_is_an_error_not_a_traceback():
    rc, err = _cli("listen", "--endpoint", "foo", "--timeout", "1")
    assert rc == 2 and "--endpoint" in err


def test_simulate_over_an_old_data_set_leaves_no_stale_inputs(tmp_path):
    """Switching the odometer kind removes the other kind's file (the loader would otherwise see
    both); files that are not the data set's are kept and named in a warning."""
    out = tmp_path / "set"
    rc, _ = _cli("simulate", "--scenario", "short", "--out", out, "--duration", "65")
    assert rc == 0 and (out / "wheel.txt").exists()
    (out / "solution_proposed.csv").write_text("old\n")
    rc, err = _cli("simulate", "--scenario", "short", "--out", out, "--duration", "65",
                   "--odometer", "speed")
    assert rc == 0 and (out / "odo.txt").exists() and not (out / "wheel.txt").exists()
    assert "may belong to the one it replaced: solution_proposed.csv" in err
    assert "ends before the vehicle moves" not in err
    rc, err = _cli("simulate", "--scenario", "short", "--out", tmp_path / "still", "--duration", "30")
    assert rc == 0 and "the drive ends before the vehicle moves" in err

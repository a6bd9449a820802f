"""The systemd unit, sysusers/tmpfiles entries and udev rules: parsed, and checked by systemd.

`systemd-analyze security --offline=yes` rates the unit's exposure (issue 5: at or below 2.0;
gpsd's unit rates 9.6). The systemd tools are optional here: CI's .ci/run installs them best
effort, and the tests that need one skip with the reason when it is absent.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
UNIT = ROOT / "systemd" / "surveynav.service"
SYSUSERS = ROOT / "systemd" / "surveynav.sysusers"
TMPFILES = ROOT / "systemd" / "surveynav.tmpfiles"
RULES = ROOT / "drivers" / "99-surveynav.rules"


def parse_unit(path: Path) -> dict[str, dict[str, list[str]]]:
    """Sections -> key -> every value given (keys like DeviceAllow= repeat)."""
    sections: dict[str, dict[str, list[str]]] = {}
    current = None
    for line in path.read_text().splitlines():
        line = line.strip()
        if not line or line[0] in "#;":
            continue
        if line.startswith("[") and line.endswith("]"):
            current = sections.setdefault(line[1:-1], {})
            continue
        assert current is not None, f"{path}: assignment before any section: {line}"
        key, sep, value = line.partition("=")
        assert sep, f"{path}: not an assignment: {line}"
        current.setdefault(key.strip(), []).append(value.strip())
    return sections


def _one(section: dict[str, list[str]], key: str) -> str:
    assert key in section, f"{key}= missing"
    return section[key][-1]


def test_unit_is_notify_with_watchdog_and_restart():
    service = parse_unit(UNIT)["Service"]
    assert _one(service, "Type") == "notify"
    assert _one(service, "NotifyAccess") == "main"
    watchdog = _one(service, "WatchdogSec")
    assert re.fullmatch(r"\d+s?", watchdog) and int(watchdog.rstrip("s")) > 0
    assert _one(service, "Restart") == "on-failure"
    assert _one(service, "ExecStart") == "/usr/bin/surveynav run --config /etc/surveynav/vehicle.toml"


def test_unit_runs_as_the_sysusers_user_with_serial_and_can_only():
    service = parse_unit(UNIT)["Service"]
    user = re.search(r"^u\s+(\S+)", SYSUSERS.read_text(), re.M).group(1)
    assert _one(service, "User") == user == "surveynav"
    assert _one(service, "SupplementaryGroups") == "dialout"
    assert _one(service, "DevicePolicy") == "closed"
    assert set(service["DeviceAllow"]) == {"char-ttyS rw", "char-ttyUSB rw", "char-ttyACM rw", "char-pps r"}
    families = set(_one(service, "RestrictAddressFamilies").split())
    assert families == {"AF_UNIX", "AF_INET", "AF_INET6", "AF_CAN"}
    assert _one(service, "CapabilityBoundingSet") == ""
    assert _one(service, "IPAddressDeny") == "any"


def test_log_directory_agrees_with_tmpfiles():
    service = parse_unit(UNIT)["Service"]
    logs = "/var/log/" + _one(service, "LogsDirectory")
    entries = [line.split() for line in TMPFILES.read_text().splitlines()
               if line.strip() and not line.startswith("#")]
    assert ["d", logs, "0750", "surveynav", "surveynav", "-"] in entries


def test_log_directory_of_the_example_and_the_default_is_the_units(tmp_path):
    """The MCAP logs go where the unit lets the daemon write them and tmpfiles creates them."""
    from surveynav.settings import load_settings

    logs = Path("/var/log/" + _one(parse_unit(UNIT)["Service"], "LogsDirectory"))
    assert load_settings(ROOT / "config" / "vehicle.example.toml").log.directory == logs
    text = (ROOT / "config" / "vehicle.example.toml").read_text()
    start = text.index("[log]")
    end = text.index("\n[", start + 1)
    no_dir = text[:start] + "[log]\n" + text[end:]
    path = tmp_path / "vehicle.toml"
    path.write_text(no_dir.replace('"../drivers/', '"' + str(ROOT / "drivers") + '/'))
    assert load_settings(path).log.directory == logs


def _tool(name: str) -> str:
    path = shutil.which(name)
    if path is None:
        pytest.skip(f"{name} is not installed (apt-get install systemd); .ci/run installs it")
    return path


def test_systemd_analyze_security_exposure_at_most_2():
    analyze = _tool("systemd-analyze")
    proc = subprocess.run([analyze, "security", "--offline=yes", "--no-pager", str(UNIT)],
                          capture_output=True, text=True, timeout=60)
    if "--offline" in proc.stderr and "unrecognized" in proc.stderr:
        pytest.skip(f"this systemd-analyze has no --offline (systemd >= 250 needed): {proc.stderr.strip()}")
    match = re.search(r"Overall exposure level for \S+: (\d+\.\d+)", proc.stdout)
    assert match, f"no exposure in output:\n{proc.stdout}\n{proc.stderr}"
    exposure = float(match.group(1))
    assert exposure <= 2.0, proc.stdout


def test_sysusers_and_tmpfiles_apply_to_an_empty_root(tmp_path):
    sysusers, tmpfiles = _tool("systemd-sysusers"), _tool("systemd-tmpfiles")
    (tmp_path / "etc").mkdir()
    subprocess.run([sysusers, f"--root={tmp_path}", str(SYSUSERS)], check=True,
                   capture_output=True, timeout=60)
    passwd = (tmp_path / "etc" / "passwd").read_text()
    uid = int(re.search(r"^surveynav:x:(\d+):", passwd, re.M).group(1))
    assert re.search(r"^dialout:x:\d+:.*surveynav", (tmp_path / "etc" / "group").read_text(), re.M)
    subprocess.run([tmpfiles, "--create", f"--root={tmp_path}", str(TMPFILES)], check=True,
                   capture_output=True, timeout=60)
    log_dir = tmp_path / "var" / "log" / "surveynav"
    assert log_dir.is_dir() and log_dir.stat().st_uid == uid
    assert oct(log_dir.stat().st_mode & 0o777) == "0o750"


_UDEV_ITEM = re.compile(r'^[A-Z_]+(\{[^}]+\})?(==|!=|\+=|-=|:=|=)"[^"]*"$')


def test_udev_rules_are_well_formed_and_give_stable_names():
    links = set()
    for number, line in enumerate(RULES.read_text().splitlines(), 1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        items = [item.strip() for item in line.split(",")]
        for item in items:
            assert _UDEV_ITEM.match(item), f"{RULES.name}:{number}: malformed item {item!r}"
        links.update(re.findall(r'SYMLINK\+="([^"]+)"', line))
        if 'SUBSYSTEM=="tty"' in line or 'SUBSYSTEM=="pps"' in line:
            assert 'GROUP="dialout"' in line, f"{RULES.name}:{number}: device not given to dialout"
    assert {"surveynav/imu", "surveynav/gnss", "surveynav/pps"} <= links


_MDWE_PROBE = r"""
import ctypes, os, sys
libc = ctypes.CDLL(None, use_errno=True)
# PR_SET_MDWE (65), PR_MDWE_REFUSE_EXEC_GAIN (1): the kernel's own MemoryDenyWriteExecute.
if libc.prctl(65, 1, 0, 0, 0) != 0:
    print("unsupported", os.strerror(ctypes.get_errno()))
    sys.exit(0)
import asyncio, numpy, scipy.linalg, zmq
import surveynav.timesync, surveynav.service.sd_notify
a = numpy.random.default_rng(0).random((50, 50))
scipy.linalg.cho_factor(a @ a.T + numpy.eye(50))
zmq.Context().socket(zmq.PUB).bind("tcp://127.0.0.1:0")
asyncio.run(asyncio.sleep(0))
print("ok")
"""


def test_the_python_stack_runs_with_memory_deny_write_execute():
    """The unit sets MemoryDenyWriteExecute=yes; numpy, scipy, pyzmq and asyncio must cope."""
    import sys
    proc = subprocess.run([sys.executable, "-c", _MDWE_PROBE], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 0, proc.stderr
    if proc.stdout.startswith("unsupported"):
        pytest.skip(f"kernel has no PR_SET_MDWE (Linux >= 6.3 needed): {proc.stdout.strip()}")
    assert proc.stdout.strip() == "ok"


def test_systemd_analyze_verify_knows_every_directive():
    analyze = _tool("systemd-analyze")
    proc = subprocess.run([analyze, "verify", str(UNIT)], capture_output=True, text=True, timeout=60)
    # /usr/bin/surveynav is not installed here; any other complaint is a mistake in the unit.
    # (A system call newer than this systemd's table is ignored by it, and is no mistake.)
    problems = [line for line in proc.stderr.splitlines()
                if re.search(r"Unknown (key|section|lvalue)|Failed to parse|Invalid|bad-setting", line)
                and "system call" not in line]
    assert not problems, "\n".join(problems)

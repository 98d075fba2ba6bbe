"""The ``twin`` failure contract: bad input is one line and exit 2, a bug is one line plus a
log file and exit 1, SIGINT is "interrupted" and exit 130; never a traceback."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from twin.cli import build_parser, join_option_values, main

ROOT = Path(__file__).resolve().parents[1]
TOMATO = str(ROOT / "scenarios" / "tomato.toml")


def _one_error_line(capsys: pytest.CaptureFixture, prog: str, *fragments: str) -> str:
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith(f"{prog}: error: "), err
    assert "Traceback" not in err
    for f in fragments:
        assert f in lines[0], f"{f!r} missing from: {lines[0]}"
    return lines[0]


@pytest.mark.parametrize(
    ("text", "fragments"),
    [
        ("schema_version = 1\n[ugv]\nx_m = nan\n", ["ugv.x_m", "nan", "finite"]),
        ("", ["the file is empty"]),
        ('name = "t"\n', ["missing required key 'schema_version'"]),
        ("schema_version = 1\n[sensors.rgbd]\ndepth_min_m = 5.0\n", ["depth_min_m = 5.0"]),
        ("schema_version = 1\n[plant]\nposition_m = [0.1, 0.0]\n", ["overlaps"]),
    ],
)
def test_a_bad_scenario_is_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture, text: str, fragments: list[str]
) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    assert main(["scene", str(bad), "--out", str(tmp_path / "o")]) == 2
    _one_error_line(capsys, "twin scene", "bad.toml", *fragments)
    assert not (tmp_path / "o").exists()  # nothing is written before the scenario is valid


def test_invalid_utf8_is_one_line_and_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_bytes(b'schema_version = 1\nname = "\xff\xfe"\n')
    assert main(["scene", str(bad), "--out", str(tmp_path / "o")]) == 2
    _one_error_line(capsys, "twin scene", "not valid UTF-8")


@pytest.mark.parametrize(
    ("argv", "prog", "fragments"),
    [
        (["scene", TOMATO, "--out", ""], "twin scene", ["--out is empty"]),
        (
            ["bench", "render", TOMATO, "--out", "x", "--repeats", "0"],
            "twin bench",
            ["--repeats", "allowed: an integer from 1 to 1000"],
        ),
        (
            ["bench", "render", TOMATO, "--out", "x", "--repeats", "many"],
            "twin bench",
            ["--repeats", "'many' is not an integer"],
        ),
        (
            ["render", TOMATO, "--out", "x", "--joints", "1,2"],
            "twin render",
            ["--joints", "expected 6 comma-separated finite numbers"],
        ),
        (
            ["render", TOMATO, "--out", "x", "--pose", "0,0,0,0,0,nan"],
            "twin render",
            ["--pose", "finite"],
        ),
        (
            ["render", TOMATO, "--out", "x", "--pose", "-0.3,0,1,0,0,inf"],
            "twin render",
            ["--pose", "finite"],
        ),
        (["scene"], "twin scene", ["required"]),
    ],
)
def test_a_bad_option_is_one_line_and_exit_2(
    capsys: pytest.CaptureFixture, argv: list[str], prog: str, fragments: list[str]
) -> None:
    assert main(argv) == 2
    _one_error_line(capsys, prog, *fragments)


def test_a_negative_pose_value_needs_no_equals_sign() -> None:
    argv = ["render", TOMATO, "--out", "o", "--pose", "-0.3,0.1,0.5,0.4,-0.2,0.1"]
    assert join_option_values(argv)[-1] == "--pose=-0.3,0.1,0.5,0.4,-0.2,0.1"
    args = build_parser().parse_args(join_option_values(argv))
    assert args.pose == "-0.3,0.1,0.5,0.4,-0.2,0.1"
    # an option name after --pose is left alone (argparse then reports the missing value)
    assert join_option_values(["--pose", "--out", "x"]) == ["--pose", "--out", "x"]


def test_a_camera_inside_the_ugv_given_with_a_negative_pose_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    # base frame: the arm base is 0.4 m above the ground on the deck; (-0.1, 0, -0.2) is in the
    # chassis. The value starts with '-' and is passed without '='.
    code = main(["render", TOMATO, "--out", str(tmp_path / "o"), "--pose", "-0.1,0,-0.2,0.5,0,0.1"])
    assert code == 2
    _one_error_line(capsys, "twin render", "inside the UGV", "free space")
    run = json.loads((tmp_path / "o" / "run.json").read_text())
    assert run["status"] == "failed" and "inside the UGV" in run["error"]
    assert not (tmp_path / "o" / "metrics.json").exists()


@pytest.mark.parametrize("pose", ["0.5,0.2,0.5,0.5,0.2,0.5", "0.5,0.2,0.5,0.5,0.2,0.5004"])
def test_eye_equal_to_target_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture, pose: str
) -> None:
    assert main(["render", TOMATO, "--out", str(tmp_path / "o"), "--pose", pose]) == 2
    _one_error_line(capsys, "twin render", "the eye and the target are", "at least 1 mm")


def test_a_camera_inside_the_hemisphere_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    code = main(
        ["render", TOMATO, "--out", str(tmp_path / "o"), "--pose", "0.37,-0.30,-0.13,0.37,0,-0.13"]
    )
    assert code == 2
    _one_error_line(capsys, "twin render", "inside the hemisphere")


def test_out_below_a_file_or_unwritable_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["scene", TOMATO, "--out", str(f / "sub")]) == 2
    _one_error_line(capsys, "twin scene", f"--out {f / 'sub'} cannot be used")
    assert main(["scene", TOMATO, "--out", str(f)]) == 2
    _one_error_line(capsys, "twin scene", "exists and is not a folder")
    # /sys refuses new folders to everyone, root included (a folder without write permission)
    assert main(["scene", TOMATO, "--out", "/sys/twin_out"]) == 2
    _one_error_line(capsys, "twin scene", "--out /sys/twin_out cannot be used")


def test_an_internal_error_is_one_line_with_a_log_file_and_exit_1(
    tmp_path: Path, capsys: pytest.CaptureFixture, monkeypatch: pytest.MonkeyPatch
) -> None:
    from twin.outputs import RunDir
    from twin.pipeline import scene_job

    def broken(scenario_path: str, out: str) -> dict[str, object]:
        run = RunDir(out, command="scene")
        run.write_text("partial.txt", "x")
        return {"x": 1 / 0}

    monkeypatch.setattr(scene_job, "run_scene", broken)
    assert main(["scene", TOMATO, "--out", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert err.startswith("twin scene: internal error: ZeroDivisionError: division by zero")
    log = Path(err.rsplit("(traceback in ", 1)[1].rstrip(")"))
    text = log.read_text()
    assert "Traceback (most recent call last)" in text and "1 / 0" in text
    run = json.loads((tmp_path / "o" / "run.json").read_text())
    assert run["status"] == "failed" and run["error_log"] == str(log)
    assert run["files"] == ["partial.txt"]
    log.unlink()


def _interrupt_acquire(out: Path, preexec_fn: Any = None) -> tuple[int, str]:
    """Start ``twin acquire`` into ``out``, SIGINT it one second after its run began (still
    running: asserted), and return its exit code and stderr."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "twin.cli", "acquire", TOMATO, "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": "egl"},
        preexec_fn=preexec_fn,
    )
    deadline = time.monotonic() + 120
    while not (out / "run.json").exists():  # the run has started: the scenario loaded
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline
        time.sleep(0.05)
    time.sleep(1.0)
    assert proc.poll() is None  # still running: the signal interrupts it
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    return proc.returncode, err


def test_sigint_prints_interrupted_exits_130_and_leaves_an_honest_folder(tmp_path: Path) -> None:
    """SIGINT during a job that runs for a minute or more (``twin acquire``: a faster job such
    as ``twin scene`` can finish between its first write and the signal on an idle machine)."""
    out = tmp_path / "o"
    code, err = _interrupt_acquire(out)
    assert code == 130, err
    assert err.strip().splitlines()[-1] == "twin acquire: interrupted"
    assert "Traceback" not in err and "KeyboardInterrupt" not in err
    run = json.loads((out / "run.json").read_text())
    assert run["status"] == "interrupted" and run["ended_utc"] is not None
    assert not (out / "metrics.json").exists()
    on_disk = {p.name for p in out.iterdir()}
    assert on_disk == {*run["files"], "run.json"}  # no temporary file left behind


def test_sigint_interrupts_a_twin_started_with_sigint_ignored(tmp_path: Path) -> None:
    """A background job of a shell without job control starts with SIGINT ignored: twin still
    honours SIGINT (exit 130), as its failure contract says."""
    code, err = _interrupt_acquire(
        tmp_path / "o", lambda: signal.signal(signal.SIGINT, signal.SIG_IGN)
    )
    assert code == 130, err
    assert err.strip().splitlines()[-1] == "twin acquire: interrupted"


def test_a_view_straight_down_renders(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """Issue 10: a --pose looking straight down raised a look_at ValueError (traceback)."""
    assert main(["render", TOMATO, "--out", str(tmp_path), "--pose", "0.5,0,0.4,0.5,0,0.1"]) == 0
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["depth_valid_fraction"] > 0.2  # ground and pot (leaves nearer than 0.45 m)
    meta = json.loads((tmp_path / "meta.json").read_text())
    optical_axis = [row[2] for row in meta["rgbd"]["base_T_cam"][:3]]
    assert optical_axis[2] == pytest.approx(-1.0, abs=1e-6)


def test_a_frame_without_valid_depth_is_a_warning(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    """A camera looking up at the sky: exit 0, one warning line, the metric says 0."""
    assert (
        main(["render", TOMATO, "--out", str(tmp_path), "--pose", "0.3,0.2,0.4,0.3,0.6,1.5"]) == 0
    )
    err = capsys.readouterr().err
    warnings = [line for line in err.splitlines() if ": warning: " in line]
    assert warnings == [line for line in err.splitlines() if line.strip()]
    assert len(warnings) == 1 and warnings[0].startswith(
        "twin render: warning: the RGB-D frame has 0 % valid depth"
    )
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["depth_valid_fraction"] == 0.0 and metrics["depth_min_m"] is None


def test_an_interrupt_inside_a_c_extension_is_still_interrupted(
    tmp_path: Path, capsys: pytest.CaptureFixture, monkeypatch: pytest.MonkeyPatch
) -> None:
    """SIGINT during ``import mujoco`` surfaces as ImportError('initialization failed') caused
    by the KeyboardInterrupt (seen in the SIGINT test under load): still exit 130."""
    from twin.outputs import RunDir
    from twin.pipeline import scene_job

    def interrupted_import(scenario_path: str, out: str) -> dict[str, object]:
        RunDir(out, command="scene")
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:
            raise ImportError("initialization failed") from exc

    monkeypatch.setattr(scene_job, "run_scene", interrupted_import)
    assert main(["scene", TOMATO, "--out", str(tmp_path / "o")]) == 130
    assert capsys.readouterr().err == "twin scene: interrupted\n"
    assert json.loads((tmp_path / "o" / "run.json").read_text())["status"] == "interrupted"

"""``twin run``'s bad input fails before any work: one line naming the key, exit 2."""

from __future__ import annotations

from pathlib import Path

import pytest

from twin.cli import EXIT_USAGE, main

ROOT = Path(__file__).resolve().parents[1]


def _scenario(tmp_path: Path, study: str) -> Path:
    text = (ROOT / "scenarios" / "tomato.toml").read_text().split("[study]")[0]
    p = tmp_path / "s.toml"
    p.write_text(text + "[study]\n" + study)
    return p


@pytest.mark.parametrize(
    ("study", "message"),
    [
        ("plants = 2\n", "needs at least 3 plants"),
        ("reference_azimuth_step_deg = 7.0\n", "divisor of 360"),
        ("plants = 4\nseeds = [8]\n", "needs 3"),
        ("plant = 4\n", "plant"),
        ('views = ["nope"]\n', "study.views"),
    ],
)
def test_bad_study_input_is_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture, study: str, message: str
) -> None:
    out = tmp_path / "out"
    assert (
        main(["--quiet", "run", str(_scenario(tmp_path, study)), "--out", str(out)]) == EXIT_USAGE
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("twin run: error:") and message in err[0], err
    assert not (out / "stages").exists()  # nothing ran


def test_a_method_below_the_study_floor_is_reported_unavailable_not_a_crash() -> None:
    import numpy as np

    from twin.pipeline.evaluate import RoiSample
    from twin.pipeline.run_calibration import _usable

    s = np.full(25, 0.4)
    samples = [
        RoiSample("tomato", f"p{i % 2}", i, 40.0, s, s if i < 4 else None) for i in range(10)
    ]
    out, notes = _usable(samples, min_rois=6)
    assert notes["study_rois_hr"] == 10 and notes["study_rois_fr"] == 4
    assert "of 2 plants" in str(notes["spad_unavailable_hr"])
    assert "4 ROIs carry FR" in str(notes["spad_unavailable_fr"])
    assert all(x.spectrum_hr is None and x.spectrum_fr is None for x in out)
    more = [*samples, RoiSample("tomato", "p2", 11, 30.0, s, None)]
    out, notes = _usable(more, min_rois=6)
    assert "spad_unavailable_hr" not in notes
    assert sum(x.spectrum_hr is not None for x in out) == 11
    # the true spectra (the twin's reference) below the floor: reported, not a crash
    truth = [
        RoiSample("tomato", f"p{i % 3}", i, 40.0, s, s, s if i < 5 else None) for i in range(9)
    ]
    out, notes = _usable(truth, min_rois=6)
    assert "5 ROIs carry the true reflectance" in str(notes["spad_unavailable_truth"])
    assert all(x.spectrum_truth is None for x in out) and "spad_unavailable_hr" not in notes

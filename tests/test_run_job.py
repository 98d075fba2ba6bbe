"""``twin run --fast`` end to end on a reduced tomato study (three plants, the FVPs), run once
per module: every required metric present and finite, a self-contained report.html (checked
in headless Chromium where Debian's package is installed), the whole-plant 3DMPC's PLY read
back with its named properties, a re-run that reuses every stage, a late-stage change that
rebuilds the study only, and FR unavailable without a panel view while HR goes on."""

from __future__ import annotations

import json
import math
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from twin.cli import EXIT_OK, main
from twin.pipeline.run_job import REQUIRED_METRICS

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]


def _scenario(path: Path, max_components: int) -> Path:
    text = (ROOT / "scenarios" / "tomato.toml").read_text()
    text = text.split("[study]")[0]
    text += f'[study]\nplants = 3\nviews = ["fvp"]\nplsr_max_components = {max_components}\n'
    path.write_text(text)
    return path


def _metrics(out: Path) -> dict[str, object]:
    return json.loads((out / "metrics.json").read_text())


@pytest.fixture(scope="module")
def fast_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("twin_run")
    scen = _scenario(tmp / "tomato_small.toml", 10)
    out = tmp / "out"
    assert main(["--quiet", "run", str(scen), "--out", str(out), "--fast"]) == EXIT_OK
    first = _metrics(out)
    markers = {p.parent.name: p.stat().st_mtime_ns for p in (out / "stages").glob("*/stage.json")}
    assert main(["--quiet", "run", str(scen), "--out", str(out), "--fast"]) == EXIT_OK
    second = _metrics(out)
    markers2 = {p.parent.name: p.stat().st_mtime_ns for p in (out / "stages").glob("*/stage.json")}
    return {
        "tmp": tmp,
        "out": out,
        "scenario": scen,
        "first": first,
        "second": second,
        "markers": markers,
        "markers2": markers2,
    }


def test_every_required_metric_is_present_and_finite(fast_run) -> None:
    m = fast_run["first"]
    for key in REQUIRED_METRICS:
        assert key in m, key
        assert isinstance(m[key], (int, float)) and math.isfinite(m[key]), (key, m[key])
    assert 0 < m["refl_rmse_hr"] < 1 and 0 < m["refl_rmse_fr"] < 1
    assert m["coverage_rgb"] >= m["coverage_rgbms"] > 0
    assert m["study_rois"] >= 12 and m["fr_available"] is True
    assert m["study_rois_hr"] >= 6 and m["study_rois_fr"] >= 6
    for kind in ("acquire", "reference", "neref", "mpc", "study"):
        assert m[f"time_{kind}_s"] > 0
    # bad input counted: unreliable normals, grazing, outside the reference's range
    for reason in ("unreliable_normal", "grazing", "out_of_range"):
        assert f"mpc_hr_{reason}" in m
    assert m["mpc_hr_unreliable_normal"] > 0 and m["mpc_hr_calibrated"] > 0
    # every plant point of every view counted once: calibrated or excluded for one reason
    assert m["mpc_points"] == sum(
        m[f"mpc_hr_{r}"]
        for r in (
            "not_seen_by_ms",
            "saturated",
            "unreliable_normal",
            "grazing",
            "out_of_range",
            "dark_reference",
            "calibrated",
        )
    )


def test_report_is_self_contained(fast_run) -> None:
    text = (fast_run["out"] / "report.html").read_text()
    assert not re.search(r"""(src|href)\s*=\s*["']?\s*(https?:)?//""", text, re.I)
    imgs = re.findall(r'<img[^>]+src="([^"]+)"', text)
    assert len(imgs) >= 6 and all(s.startswith("data:image/png;base64,") for s in imgs)
    assert "0.083" in text or "0.07" in text  # the seed's numbers beside ours


def test_mpc_ply_has_named_properties(fast_run) -> None:
    o3d = pytest.importorskip("open3d")
    pcd = o3d.t.io.read_point_cloud(str(fast_run["out"] / "mpc.ply"))
    for name in (
        "refl_hr_0",
        "refl_hr_24",
        "refl_hr_std_12",
        "refl_fr_0",
        "refl_fr_std_24",
        "n_views",
    ):
        assert name in pcd.point, name
    hr = pcd.point["refl_hr_12"].numpy().ravel()
    fr = pcd.point["refl_fr_12"].numpy().ravel()
    # HR only where the depth normal is reliable (about 15 % of the fused points in --fast),
    # FR wherever the MS camera saw the plant
    assert np.isfinite(fr).mean() > np.isfinite(hr).mean() > 0.05
    assert 0.2 < float(np.nanmedian(fr)) < 0.8  # a leaf in the NIR plateau
    assert np.all(np.isfinite(fr[np.isfinite(hr)]))  # HR points are MS-seen points
    assert (fast_run["out"] / "mpc.rrd").stat().st_size > 10_000


def test_whole_plant_mpc_is_the_plant_after_the_mixed_pixel_filters(fast_run) -> None:
    """The 3DMPC passes the acquisition's cloud filters (issue 9): with the ToF mixed pixels
    on, its points are on the plant. Checked from mpc.ply against the true surface sampled
    here (1 mm), independently of the stage's own metric."""
    from scipy.spatial import cKDTree

    from algorithms.fusion.ply import read_ply_vertices
    from twin.config import load_scenario
    from twin.scene import build_scene

    m = fast_run["first"]
    assert m["mpc_filtered_out_points"] > 0  # the filters ran and removed something
    sc = load_scenario(str(fast_run["scenario"]))
    assert sc.sensors.rgbd.tof_mixed_pixels  # the case the filters exist for
    scene = build_scene(sc)
    gt = scene.base_T_plant.apply(
        scene.plant.sample_surface(0.001, np.random.default_rng(1)).points
    )
    v = read_ply_vertices(fast_run["out"] / "mpc.ply")
    pts = np.stack([v["x"], v["y"], v["z"]], axis=1).astype(np.float64)
    far = float(np.mean(cKDTree(gt).query(pts)[0] > 0.02))
    assert far < 0.002, far
    # the stage's metric says the same (another ground-truth sample: within 0.1 pp)
    assert abs(m["share_far_from_plant_scenario_plant"] - far) < 1e-3


def test_rerun_reuses_every_stage(fast_run) -> None:
    m = fast_run["second"]
    assert m["stages_built"] == 0 and m["stages_reused"] == 3 * 2 + 3  # 3 plants
    assert fast_run["markers2"] == fast_run["markers"]  # no stage.json rewritten
    for key in ("refl_rmse_hr", "spad_r2_hr", "neref_r2"):
        assert m[key] == fast_run["first"][key]


def test_a_late_stage_change_rebuilds_only_that_stage(fast_run) -> None:
    out = fast_run["out"]
    scen = _scenario(fast_run["tmp"] / "tomato_small_k3.toml", 3)
    assert main(["--quiet", "run", str(scen), "--out", str(out), "--fast"]) == EXIT_OK
    m = _metrics(out)
    built = [
        k for k, v in m.items() if k.startswith("stage_") and k.endswith("_reused") and v is False
    ]
    assert built == ["stage_study_reused"]
    assert m["refl_rmse_hr"] == fast_run["first"]["refl_rmse_hr"]


def test_without_a_panel_view_fr_fails_clearly_and_hr_goes_on(fast_run, tmp_path) -> None:
    from twin.config import load_scenario
    from twin.pipeline.run_calibration import plant_mpc_stage
    from twin.pipeline.stage_cache import MARKER

    stages = fast_run["out"] / "stages"
    acq = next(p for p in stages.glob("acquire-s7-*") if (p / MARKER).is_file())
    ref = next(stages.glob("reference-*"))
    neref = next(stages.glob("neref-*"))
    scenario = load_scenario(fast_run["scenario"])
    m = plant_mpc_stage(
        tmp_path,
        scenario=scenario,
        seed=7,
        recording=acq / "recording",
        panel_npz=None,
        panel_missing_reason="the reference acquisition has no panel view (test)",
        checkpoint=neref / "training" / "checkpoint.pt",
        dataset_dir=ref / "dataset",
        reference_grid_step_deg=90.0,
        n_rois=6,
        roi_radius_m=0.008,
        write_rerun=False,
    )
    assert m["fr_available"] is False
    assert "flat-reference calibration impossible" in str(m["fr_unavailable_reason"])
    assert "no panel view" in str(m["fr_unavailable_reason"])
    assert math.isfinite(m["refl_rmse_hr"]) and math.isnan(m["refl_rmse_fr"])
    from algorithms.fusion.ply import read_ply_vertices

    v = read_ply_vertices(tmp_path / "mpc.ply")
    assert "refl_hr_0" in v and "refl_fr_0" not in v


def _chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


def _load_in_chromium(exe: str, page: Path, shot: Path, profile: Path) -> list[str]:
    """Load ``page`` headless, screenshot it; returns the page's console lines (Chromium logs
    every console message of the page as ``INFO:CONSOLE`` on stderr, whatever its level)."""
    res = subprocess.run(
        [
            exe,
            "--headless",
            "--disable-gpu",
            "--no-sandbox",
            "--enable-logging=stderr",
            "--v=0",
            f"--user-data-dir={profile}",
            "--window-size=1200,3000",
            f"--screenshot={shot}",
            page.resolve().as_uri(),
        ],
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert res.returncode == 0, res.stderr[-2000:]
    return [ln for ln in res.stderr.splitlines() if ":CONSOLE" in ln]


def test_report_loads_in_headless_chromium_without_console_errors(fast_run, tmp_path) -> None:
    exe = _chromium()
    if exe is None:
        pytest.skip("headless Chromium is not installed (Debian: apt-get install chromium)")
    # the check can fail: a page that logs an error is caught
    bad = tmp_path / "bad.html"
    bad.write_text('<!DOCTYPE html><html><body><script>console.error("x")</script></body></html>')
    assert _load_in_chromium(exe, bad, tmp_path / "bad.png", tmp_path / "p0")
    shot = tmp_path / "report.png"
    console = _load_in_chromium(exe, fast_run["out"] / "report.html", shot, tmp_path / "p1")
    assert console == []  # the report runs no script; any console line is a load problem
    from twin.outputs import read_png

    img = read_png(shot)
    assert img.shape[0] >= 1000 and img.std() > 10  # text, tables and figures, not a blank page
    # the figures are drawn: many rows of the page hold non-white pixels
    rows = (img[..., :3].min(axis=2) < 200).any(axis=1)
    assert rows.mean() > 0.3

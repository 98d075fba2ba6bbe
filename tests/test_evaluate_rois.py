"""ROI evaluation against hand-computed eq. (6)/(7) values, the whole-plant 3DMPC's PLY round
trip through open3d's tensor API, and the SPAD study runner on samples with a known answer."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

from algorithms.fusion.mpc import FrameMPC
from twin.config.schema import PlantConfig
from twin.pipeline.evaluate import (
    RoiSample,
    evaluate_plant,
    leaf_band_reflectance,
    leaf_spad,
    run_spad_study,
    spad_map,
)
from twin.pipeline.mpc import PlantMPC
from twin.plants.plant import generate_plant
from twin.spectra.bands import load_bands

HR_ERR = np.array([0.01, -0.02, 0.03])
FR_ERR = np.array([0.20, 0.30, -0.10])
BASE_T_PLANT = np.eye(4)
BASE_T_PLANT[:3, 3] = (0.7, 0.05, 0.0)


@lru_cache(maxsize=1)
def _plant():
    return generate_plant(PlantConfig(species="tomato"), 3)


def _view(plant, truth: np.ndarray, v: int) -> FrameMPC:
    s = plant.sample_surface(0.002, v)
    pts = s.points + BASE_T_PLANT[:3, 3]
    leaf = s.leaf_id >= 0
    true = np.full((len(pts), truth.shape[1]), np.nan)
    true[leaf] = truth[s.leaf_id[leaf]]
    n = len(pts)
    nan3 = np.full((n, 3), np.nan)
    return FrameMPC(
        pts,
        np.full((n, 3), 100.0),
        nan3,
        nan3,
        np.zeros(n, bool),
        np.zeros((n, 2), np.int64),
        np.zeros((n, 2), np.int64),
        true.copy(),
        true * (1 + HR_ERR[v]),
        true * (1 + FR_ERR[v]),
    )


@lru_cache(maxsize=1)
def _mpc() -> tuple[PlantMPC, np.ndarray]:
    plant = _plant()
    truth = leaf_band_reflectance(plant, load_bands())
    mpc = PlantMPC()
    for v in range(3):
        mpc.add(_view(plant, truth, v))
    return mpc, truth


def test_ground_truth_is_the_renderers_leaf_material_in_each_band() -> None:
    plant = _plant()
    bands = load_bands()
    truth = leaf_band_reflectance(plant, bands)
    assert truth.shape == (plant.leaf_count, 25)
    # Independent check: PROSPECT-D of leaf 0 via twin.spectra, band-averaged by hand.
    from twin.sensors.renderer import prospect_traits_of
    from twin.spectra.grid import WAVELENGTHS_NM
    from twin.spectra.materials import leaf_material

    r = leaf_material(prospect_traits_of(plant.leaves[0])).reflectance
    b = bands[12]
    resp = b.response(WAVELENGTHS_NM)
    assert truth[0, 12] == pytest.approx(
        np.trapezoid(resp * r, WAVELENGTHS_NM) / np.trapezoid(resp, WAVELENGTHS_NM), rel=1e-9
    )
    spad = leaf_spad(plant)
    assert np.all((spad > 5) & (spad < 80))


def test_roi_rmse_and_ed_range_match_hand_computed_eq6_eq7() -> None:
    mpc, truth = _mpc()
    ev = evaluate_plant(_plant(), BASE_T_PLANT, mpc, load_bands(), plant_id="t3", rng=1)
    assert len(ev.rois) == 6
    assert len({r.roi.leaf_id for r in ev.rois}) == 6
    for r in ev.rois:
        rms = float(np.sqrt(np.mean(truth[r.roi.leaf_id] ** 2)))
        assert r.view_spectra["hr"].shape == (3, 25)
        # eq. (6): (1/N) Σ_v sqrt((1/M) Σ_b (e_v s_b)²) = mean|e_v| · rms(s)
        assert r.rmse["hr"] == pytest.approx(np.mean(np.abs(HR_ERR)) * rms, rel=1e-6)
        assert r.rmse["fr"] == pytest.approx(np.mean(np.abs(FR_ERR)) * rms, rel=1e-6)
        # eq. (7): max_{m,n} |e_m − e_n| · rms(s)
        assert r.ed_range["hr"] == pytest.approx(0.05 * rms, rel=1e-6)
        assert r.ed_range["fr"] == pytest.approx(0.40 * rms, rel=1e-6)
    m = ev.metrics()
    assert m["refl_rmse_fr"] > m["refl_rmse_hr"] > 0


def test_a_plant_with_fewer_leaves_than_rois_gets_second_spots_on_a_leaf() -> None:
    from twin.pipeline.evaluate import sample_rois

    mpc, _ = _mpc()
    plant = _plant()
    n = plant.leaf_count + 3
    rois = sample_rois(plant, BASE_T_PLANT, mpc, n_rois=n, rng=2)
    assert len(rois) == n
    assert len({r.leaf_id for r in rois}) == plant.leaf_count  # every leaf first
    for i, a in enumerate(rois):
        for b in rois[i + 1 :]:
            if a.leaf_id == b.leaf_id:  # a second clip spot, not overlapping the first
                assert np.linalg.norm(a.centre_m - b.centre_m) >= 2 * a.radius_m


def test_rois_sit_where_both_calibrations_measured_the_leaf() -> None:
    """A leaf whose points carry FR but no HR (e.g. unreliable depth normals) gets no ROI:
    FR and HR are compared on the same spots."""
    from twin.pipeline.evaluate import sample_rois

    plant = _plant()
    truth = leaf_band_reflectance(plant, load_bands())
    mpc = PlantMPC()
    for v in range(3):
        view = _view(plant, truth, v)
        s = plant.sample_surface(0.002, v)
        assert view.reflectance_hr is not None
        view.reflectance_hr[s.leaf_id == 0] = np.nan
        mpc.add(view)
    rois = sample_rois(plant, BASE_T_PLANT, mpc, n_rois=6, rng=1)
    assert len(rois) == 6 and 0 not in {r.leaf_id for r in rois}


def test_plant_mpc_ply_reads_back_with_open3d_tensor_api(tmp_path) -> None:
    o3d = pytest.importorskip("open3d")
    mpc, _ = _mpc()
    path = mpc.write_ply(tmp_path / "mpc.ply")
    pcd = o3d.t.io.read_point_cloud(str(path))
    attrs = pcd.point
    for name in (
        "refl_hr_0",
        "refl_hr_24",
        "refl_hr_std_0",
        "refl_fr_7",
        "refl_fr_std_24",
        "n_views",
    ):
        assert name in attrs, name
    np.testing.assert_allclose(pcd.point.positions.numpy(), mpc.cloud.points_m, rtol=1e-12)
    hr = mpc.cloud.attribute("refl_hr")
    got = attrs["refl_hr_3"].numpy().ravel()
    ok = np.isfinite(hr[:, 3])
    np.testing.assert_allclose(got[ok], hr[ok, 3].astype(np.float32), rtol=1e-6)
    assert np.array_equal(attrs["n_views"].numpy().ravel(), mpc.cloud.frame_counts)


def test_exclusion_totals_sum_the_views() -> None:
    mpc, _ = _mpc()
    for v in mpc.views:
        v.counts.update({"points": len(v), "hr_grazing": 2})
    tot = mpc.exclusion_totals()
    assert tot["mpc_points"] == sum(len(v) for v in mpc.views)
    assert tot["mpc_hr_grazing"] == 6


def test_fused_std_is_the_spread_over_views() -> None:
    from algorithms.fusion.voxel import FusedCloud

    fc = FusedCloud(0.01)
    p = np.array([[0.001, 0.001, 0.001], [0.5, 0.5, 0.5]])
    vals = [
        np.array([[1.0, 10.0], [2.0, np.nan]]),
        np.array([[3.0, 14.0], [2.0, 5.0]]),
        np.array([[8.0, 12.0], [np.nan, np.nan]]),
    ]
    for v in vals:
        fc.add_frame(p, {"a": v})
    std = fc.attribute_std("a")
    assert std[0, 0] == pytest.approx(np.std([1.0, 3.0, 8.0]), rel=1e-12)
    assert std[0, 1] == pytest.approx(np.std([10.0, 14.0, 12.0]), rel=1e-12)
    assert std[1, 0] == 0.0 and std[1, 1] == 0.0


def _study_samples(n_plants: int = 10, per_plant: int = 6, noise: float = 0.0) -> list[RoiSample]:
    rng = np.random.default_rng(0)
    band = np.linspace(0, 1, 25)
    out = []
    for p in range(n_plants):
        for k in range(per_plant):
            spad = float(rng.uniform(20, 55))
            hr = (
                0.5 - 0.006 * spad * np.exp(-(((band - 0.3) / 0.2) ** 2)) + rng.normal(0, 0.002, 25)
            )
            fr = hr * rng.uniform(0.6, 1.6) + rng.normal(0, noise, 25)
            out.append(RoiSample("tomato", f"p{p}", k, spad, hr, fr))
    return out


def test_study_runner_recovers_a_linear_spad_signal_and_fr_scaling_hurts() -> None:
    samples = _study_samples(noise=0.01)
    res = run_spad_study(samples)
    m = res.metrics()
    assert m["spad_r2_hr"] > 0.95
    assert m["spad_r2_hr"] > m["spad_r2_fr"]
    assert m["spad_rmse_hr"] < m["spad_rmse_fr"]
    assert m["study_rois_tomato"] == 60
    pear = res.species["tomato"].pearson_abs["hr"]
    assert pear.shape == (25,) and pear[7] > 0.9 > pear[24]


def test_the_true_spectra_are_the_studys_reference_where_given() -> None:
    """A study given the true spectra fits them as a third method (``truth``): a noiseless
    linear SPAD signal is recovered almost exactly; without them there is no ``truth``."""
    import dataclasses

    samples = _study_samples(noise=0.01)
    rng = np.random.default_rng(1)
    band = np.linspace(0, 1, 25)
    truth = [
        dataclasses.replace(
            s,
            spectrum_truth=0.5
            - 0.006 * s.spad * np.exp(-(((band - 0.3) / 0.2) ** 2))
            + rng.normal(0, 1e-5, 25),
        )
        for s in samples
    ]
    m = run_spad_study(truth).metrics()
    assert m["spad_r2_truth"] > 0.999 and m["spad_rmse_truth"] < 0.3
    assert m["spad_r2_hr"] == run_spad_study(samples).metrics()["spad_r2_hr"]  # unchanged
    assert np.isnan(run_spad_study(samples).metrics()["spad_r2_truth"])


def test_study_runner_refuses_too_few_rois() -> None:
    with pytest.raises(ValueError, match="at least 60 required"):
        run_spad_study(_study_samples(n_plants=5))


def test_spad_map_applies_the_model_to_every_point() -> None:
    mpc, _ = _mpc()
    samples = _study_samples()
    spad = spad_map(samples, mpc, "hr")
    hr = mpc.cloud.attribute("refl_hr")
    ok = np.all(np.isfinite(hr), axis=1)
    assert np.isfinite(spad[ok]).all() and np.isnan(spad[~ok]).all()


def test_figures_and_rerun_log_are_written(tmp_path) -> None:
    from twin.viz.mpc_figures import (
        nearest_band,
        plot_band_map,
        plot_pearson,
        plot_plsr,
        plot_roi_errors,
        plot_spad_map,
    )

    mpc, _ = _mpc()
    bands = load_bands()
    b = nearest_band([x.center_nm for x in bands])
    assert abs(bands[b].center_nm - 740.7) <= min(abs(x.center_nm - 740.7) for x in bands)
    pts = mpc.cloud.points_m
    p10 = plot_band_map(
        tmp_path / "f10.png",
        pts,
        mpc.reflectance("fr"),
        mpc.reflectance("hr"),
        b,
        f"{bands[b].center_nm:.1f} nm",
    )
    ev = evaluate_plant(_plant(), BASE_T_PLANT, mpc, bands, plant_id="t3", rng=1)
    p9 = plot_roi_errors(
        tmp_path / "f9.png",
        [str(r.roi.leaf_id) for r in ev.rois],
        {m: [r.rmse[m] for r in ev.rois] for m in ("fr", "hr")},
        {m: [r.ed_range[m] for r in ev.rois] for m in ("fr", "hr")},
    )
    study = run_spad_study(_study_samples(noise=0.01))
    p11 = plot_plsr(tmp_path / "f11.png", {s: v.plsr for s, v in study.species.items()})
    ps2 = plot_pearson(
        tmp_path / "s2.png",
        [x.center_nm for x in bands],
        {s: v.pearson_abs for s, v in study.species.items()},
    )
    spad = spad_map(_study_samples(), mpc)
    p12 = plot_spad_map(tmp_path / "f12.png", pts, mpc.cloud.attribute("rgb"), spad)
    from twin.outputs import read_png

    for p in (p9, p10, p11, ps2, p12):
        img = read_png(p)
        assert img.shape[0] > 200 and img.std() > 5, p  # a drawn picture, not a blank page
    import rerun as rr

    rec = rr.RecordingStream("phenotwin-test")
    rec.save(str(tmp_path / "mpc.rrd"))
    mpc.log_rerun(rec, band_labels=[f"{x.center_nm:.1f} nm" for x in bands])
    rec.flush()
    assert (tmp_path / "mpc.rrd").stat().st_size > 10_000

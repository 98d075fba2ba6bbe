"""The calibration stages of ``twin run`` (issue 13, seed §2.2-2.4, §3.3-3.4).

* :func:`plant_mpc_stage` -- one plant: every recorded capture (RGB-D + MS, read back from the
  acquisition's recording) through the single-frame 3DMPC
  (:func:`twin.pipeline.mpc.frame_mpc`) with FR (the panel's rate in its own view,
  :func:`panel_rate_from_view`) and HR (the trained NeREF, features outside the reference's
  range excluded, :func:`reference_coverage`); the views fused into the whole-plant 3DMPC
  (:class:`~twin.pipeline.mpc.PlantMPC`: ``mpc.ply`` with named per-point properties); six ROIs
  scored against the twin's ground truth (:func:`twin.pipeline.evaluate.evaluate_plant`):
  ``rois.npz``; Figure 10 (one frame at 740.7 nm, FR | HR) and the whole-plant band map.
* :func:`study_stage` -- every plant's ROIs: leave-plants-out PLSR of SPAD for FR and HR
  (:func:`twin.pipeline.evaluate.run_spad_study`), Figures 9, 11, S2 and 12.

The plant pixels of a frame are found as the acquisition finds them (the pass-through filter
around the pot and the self-filter of :class:`~twin.pipeline.acquire.Acquisition`, after the
same flying-pixel filter), and the whole-plant 3DMPC passes through the acquisition's cloud
filters against mixed pixels (free-space carving with every view's raw depth, then the
statistical outlier filter: :func:`twin.pipeline.acquire.filter_fused_cloud`), so that it is
the cloud ``fused.ply`` is; the twin's labels and ground truth are read only to score.
The camera poses are the frames' own (eq. (2)): with the twin's exact hand-eye calibration the
acquisition's ICP refinement is a no-op correction, so no refined pose is needed here.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from algorithms.calibration import FeatureCoverage, MissingReferenceError
from twin.errors import ConfigError
from twin.types import Band, CameraIntrinsics, Pose, RGBDFrame, SpectralFrame

if TYPE_CHECKING:
    from twin.config import Scenario
    from twin.pipeline.acquire import Acquisition
    from twin.pipeline.mpc import PlantMPC

__all__ = [
    "RecordedCapture",
    "panel_rate_from_view",
    "plant_mpc_stage",
    "recorded_captures",
    "reference_coverage",
    "reference_field_from_checkpoint",
    "study_stage",
]

PANEL_INSET = 0.6
"""Share of the panel's edge whose central square is used (away from its rim and stand) [-]."""
COVERAGE_MAX_ROWS = 300_000
"""Training features kept for the range check (a uniform subsample beyond this)."""
COVERAGE_MAX_DISTANCE = 0.1
"""A plant pixel whose normal is farther than this (chord, ~0.1 rad) from every normal the
reference observed is out of its range and excluded (``hr_out_of_range``)."""
MPC_PLY = "mpc.ply"
ROIS = "rois.npz"
FIG10 = "fig10_single_frame_740nm.png"
BAND_MAP = "band_map_740nm.png"
RRD = "mpc.rrd"


@dataclasses.dataclass(frozen=True)
class RecordedCapture:
    """One recorded capture: its RGB-D and MS frames and the arm's joints [rad] then."""

    rgbd: RGBDFrame
    ms: SpectralFrame
    q: NDArray[np.float64]


def recorded_captures(folder: str | Path) -> tuple[list[RecordedCapture], tuple[Band, ...]]:
    """Every (RGB-D, MS) capture of a recording (:mod:`twin.hardware.replay`), in order, with
    the last joint state read before it, and the MS bands."""
    from twin.hardware.replay import Recording, _bands, _intrinsics

    rec = Recording(folder)
    rgbd_k = _intrinsics(rec.index.get("rgbd_intrinsics"), "RGB-D intrinsics")
    ms_k = _intrinsics(rec.index.get("ms_intrinsics"), "MS intrinsics")
    bands = _bands(rec.index.get("ms_bands"))
    out: list[RecordedCapture] = []
    q = np.full(6, np.nan)
    pending: RGBDFrame | None = None
    for e in rec.events:
        if e["kind"] == "joint_state":
            q = np.asarray(e["positions"], dtype=np.float64)
        elif e["kind"] == "rgbd":
            a = rec.load_frame(e)
            pending = RGBDFrame(
                a["rgb"], a["depth_mm"], rgbd_k, Pose(np.array(e["base_T_cam"])), e["stamp_s"]
            )
        elif e["kind"] == "ms" and pending is not None:
            a = rec.load_frame(e)
            ms = SpectralFrame(
                a["dn"],
                a["dark_dn"],
                bands,
                float(e["exposure_s"]),
                int(e["bit_depth"]),
                ms_k,
                Pose(np.array(e["base_T_cam"])),
                e["stamp_s"],
            )
            out.append(RecordedCapture(pending, ms, q.copy()))
            pending = None
    return out, bands


def plant_pixel_mask(acq: Acquisition, rgbd: RGBDFrame, q: NDArray) -> NDArray[np.bool_]:
    """(H, W) plant pixels of a frame as the acquisition segments them (pass-through filter
    around the pot, excess green near the soil, the robot self-filtered at ``q``)."""
    from algorithms.fusion.backproject import backproject_depth, cam_points_to_base

    bp = backproject_depth(rgbd.depth_mm, rgbd.intrinsics, attributes={"rgb": rgbd.rgb})
    base = cam_points_to_base(bp.points_m, rgbd.base_T_cam.matrix, np.eye(4))
    plant = acq.plant_points(base, bp.attributes["rgb"], q)
    mask = np.zeros(rgbd.depth_mm.shape, dtype=bool)
    mask[bp.pixels[plant, 0], bp.pixels[plant, 1]] = True
    return mask


def panel_mask(
    intrinsics: CameraIntrinsics,
    world_T_cam: NDArray[np.float64],
    panel_centre_world_m: Sequence[float],
    panel_size_m: float,
    inset: float = PANEL_INSET,
) -> NDArray[np.bool_]:
    """(h, w) MS pixels whose ray meets the panel's top (a horizontal square of edge
    ``panel_size_m`` centred on ``panel_centre_world_m``, world frame, as the rig knows its
    layout) within its central ``inset`` share; pinhole, OpenCV pixel-centre convention."""
    k = intrinsics
    v, u = np.mgrid[0 : k.height, 0 : k.width].astype(np.float64)
    d_cam = np.stack([(u - k.cx) / k.fx, (v - k.cy) / k.fy, np.ones_like(u)], axis=-1)
    rot, origin = world_T_cam[:3, :3], world_T_cam[:3, 3]
    d = d_cam @ rot.T
    c = np.asarray(panel_centre_world_m, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (c[2] - origin[2]) / d[..., 2]
    hit = origin + s[..., None] * d
    half = inset * panel_size_m / 2.0
    return (
        np.isfinite(s)
        & (s > 0)
        & (np.abs(hit[..., 0] - c[0]) <= half)
        & (np.abs(hit[..., 1] - c[1]) <= half)
    )


def panel_rate_from_view(
    panel_npz: Path,
    intrinsics: CameraIntrinsics,
    bands: tuple[Band, ...],
    bit_depth: int,
    world_T_base: NDArray[np.float64],
    panel_centre_world_m: Sequence[float],
    panel_size_m: float,
) -> tuple[NDArray[np.float64], int]:
    """The flat panel's mean DN rate (B,) in its own view (``panel_view.npz`` of the
    reference acquisition) and its pixel count; raises
    :class:`~algorithms.calibration.MissingReferenceError` when too few panel pixels are in
    it."""
    from twin.pipeline.mpc import panel_rate_in_view

    with np.load(panel_npz) as z:
        ms = SpectralFrame(
            z["dn"],
            z["dark_dn"],
            bands,
            float(z["exposure_s"]),
            bit_depth,
            intrinsics,
            Pose(np.asarray(z["base_T_ms"])),
            float(z["clock_s"]),
        )
    mask = panel_mask(
        intrinsics, world_T_base @ ms.base_T_cam.matrix, panel_centre_world_m, panel_size_m
    )
    return panel_rate_in_view(ms, mask), int(mask.sum())


def reference_field_from_checkpoint(
    checkpoint: Path,
) -> Callable[[NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64]]:
    """The trained NeREF as ``(v (N, 3), n (N, 3)) → DN rate (N, B)`` (the dataset's feature
    convention: base frame, v toward the camera, n outward)."""
    from algorithms.neref.model import load_checkpoint

    model, _ = load_checkpoint(checkpoint)

    def field(v: NDArray[np.float64], n: NDArray[np.float64]) -> NDArray[np.float64]:
        return model.predict_dn(np.hstack([v, n]).astype(np.float32))

    return field


def reference_coverage(dataset_dir: Path, grid_step_deg: float, seed: int = 0) -> FeatureCoverage:
    """The range of (v, n) the reference acquisition observed: its training features
    (at most :data:`COVERAGE_MAX_ROWS`, a seeded subsample); a plant pixel is in range when its
    normal is within :data:`COVERAGE_MAX_DISTANCE` of an observed normal and its view
    direction within one grid step (``grid_step_deg``, as a chord) of an observed one."""
    from algorithms.neref.dataset import read_dataset

    x, _ = read_dataset(dataset_dir).arrays("train")
    f = np.asarray(x, dtype=np.float64)
    if len(f) > COVERAGE_MAX_ROWS:
        f = f[np.random.default_rng(seed).choice(len(f), COVERAGE_MAX_ROWS, replace=False)]
    v = f[:, :3] / np.linalg.norm(f[:, :3], axis=1, keepdims=True)
    n = f[:, 3:] / np.linalg.norm(f[:, 3:], axis=1, keepdims=True)
    step = float(np.radians(grid_step_deg))
    return FeatureCoverage(v, n, COVERAGE_MAX_DISTANCE, max_view_distance=2 * np.sin(step / 2))


def _band_labels(bands: Sequence[Band]) -> list[str]:
    return [f"{b.center_nm:.1f} nm" for b in bands]


def plant_mpc_stage(
    folder: Path,
    *,
    scenario: Scenario,
    seed: int,
    recording: Path,
    panel_npz: Path | None,
    panel_missing_reason: str,
    checkpoint: Path,
    dataset_dir: Path,
    reference_grid_step_deg: float,
    n_rois: int,
    roi_radius_m: float,
    write_rerun: bool,
) -> dict[str, object]:
    """One plant's calibrated 3DMPCs, its ROI evaluation and figures (module docstring)."""
    from twin.hardware.replay import ReplayBackend
    from twin.pipeline.acquire import Acquisition, capture_depth_view, filter_fused_cloud
    from twin.pipeline.acquire_job import GT_SPACING_M, distance_to_plant
    from twin.pipeline.evaluate import evaluate_plant
    from twin.pipeline.mpc import PlantMPC, frame_mpc
    from twin.robot.planning_model import PlanningModel
    from twin.scene import build_scene
    from twin.viz.mpc_figures import nearest_band, plot_band_map

    t0 = time.perf_counter()
    sc = dataclasses.replace(scenario, seed=int(seed))
    scene = build_scene(sc)
    model = PlanningModel.from_scene(scene)
    acq = Acquisition(ReplayBackend(recording), model, sc.acquisition, sc.seed)
    captures, bands = recorded_captures(recording)
    if not captures:
        raise ConfigError(f"the recording {recording} holds no RGB-D + MS capture")
    metrics: dict[str, object] = {"seed": int(seed), "n_captures": len(captures)}
    prate = None
    fr_reason = panel_missing_reason
    if panel_npz is not None:
        ms0 = captures[0].ms
        try:
            prate, n_px = panel_rate_from_view(
                panel_npz,
                ms0.intrinsics,
                bands,
                ms0.bit_depth,
                model.world_T_base.matrix,
                sc.layout.panel_position_m,
                sc.layout.panel_size_m,
            )
            metrics["panel_pixels"] = n_px
        except MissingReferenceError as exc:
            fr_reason = f"the panel view is unusable: {exc}"
    field = reference_field_from_checkpoint(checkpoint)
    coverage = reference_coverage(dataset_dir, reference_grid_step_deg)
    mpc = PlantMPC(sc.acquisition.fusion_voxel_m)
    views = []
    for cap in captures:
        depth = acq.filtered_depth(cap.rgbd.depth_mm)
        rgbd = dataclasses.replace(cap.rgbd, depth_mm=depth)
        mask = plant_pixel_mask(acq, rgbd, cap.q)
        view = capture_depth_view(
            cap.rgbd.depth_mm, cap.rgbd.intrinsics, cap.rgbd.base_T_cam.matrix, sc.acquisition
        )
        if view is not None:
            views.append(view)
        mpc.add(
            frame_mpc(
                rgbd,
                cap.ms,
                plant_mask=mask,
                panel_rate_b=prate,
                reference_field=field,
                coverage=coverage,
                missing_panel_reason=fr_reason,
            )
        )
    metrics["fr_available"] = prate is not None
    # the views' own error line: "flat-reference calibration impossible: <why>"
    metrics["fr_unavailable_reason"] = (
        "" if prate is not None else (mpc.views[0].fr_error or fr_reason)
    )
    metrics |= mpc.exclusion_totals()
    fused = len(mpc.cloud)
    mpc.cloud = filter_fused_cloud(mpc.cloud, views, sc.acquisition)
    metrics["mpc_fused_points"] = len(mpc.cloud)
    metrics["mpc_filtered_out_points"] = fused - len(mpc.cloud)
    mpc.write_ply(folder / MPC_PLY)
    centres = [b.center_nm for b in bands]
    b740 = nearest_band(centres)
    label = f"{bands[b740].center_nm:.1f} nm"
    _figure10(folder / FIG10, mpc, b740, label)
    plot_band_map(
        folder / BAND_MAP,
        mpc.cloud.points_m,
        mpc.reflectance("fr") if "refl_fr" in mpc.cloud.attribute_names else None,
        mpc.reflectance("hr") if "refl_hr" in mpc.cloud.attribute_names else None,
        b740,
        label + " (whole plant)",
    )
    if write_rerun:
        _write_rerun(folder / RRD, mpc, bands)
    ev = evaluate_plant(
        scene.plant,
        scene.base_T_plant.matrix,
        mpc,
        bands,
        plant_id=f"{sc.plant.species}-{seed}",
        n_rois=n_rois,
        radius_m=roi_radius_m,
        rng=int(seed),
    )
    _write_rois(folder / ROIS, ev, len(bands))
    metrics |= ev.metrics()
    gt = scene.plant.sample_surface(GT_SPACING_M, np.random.default_rng(sc.seed))
    share, p99 = distance_to_plant(mpc.cloud.points_m, scene.base_T_plant.apply(gt.points))
    metrics["share_far_from_plant"] = share
    metrics["distance_to_plant_p99_m"] = p99
    metrics["wall_time_s"] = time.perf_counter() - t0
    return metrics


def _figure10(path: Path, mpc: PlantMPC, band: int, label: str) -> None:
    """Figure 10-like: the single-frame 3DMPC with the most HR-calibrated points."""
    from twin.viz.mpc_figures import plot_band_map

    best = max(mpc.views, key=lambda v: int(v.counts.get("hr_calibrated", 0)))
    plot_band_map(path, best.points_base_m, best.reflectance_fr, best.reflectance_hr, band, label)


def _write_rerun(path: Path, mpc: PlantMPC, bands: Sequence[Band]) -> None:
    import rerun as rr

    from twin.outputs import atomic_write

    def w(p: Path) -> None:
        rec = rr.RecordingStream("phenotwin_run")
        rec.save(str(p))
        mpc.log_rerun(rec, band_labels=_band_labels(bands))
        rec.flush()

    atomic_write(path, w)


def _write_rois(path: Path, ev: Any, n_bands: int) -> None:
    from twin.outputs import atomic_write

    nan = np.full(n_bands, np.nan)
    rois = ev.rois

    def fused(m: str) -> NDArray[np.float64]:
        return np.array([r.fused.get(m, nan) for r in rois]).reshape(len(rois), n_bands)

    arrays = {
        "plant_id": np.array([ev.plant_id] * len(rois)),
        "species": np.array([ev.species] * len(rois)),
        "leaf_id": np.array([r.roi.leaf_id for r in rois], dtype=np.int64),
        "spad": np.array([r.spad for r in rois], dtype=np.float64),
        "truth": np.array([r.truth for r in rois]).reshape(len(rois), n_bands),
        "fused_hr": fused("hr"),
        "fused_fr": fused("fr"),
        "rmse_hr": np.array([r.rmse["hr"] for r in rois], dtype=np.float64),
        "rmse_fr": np.array([r.rmse["fr"] for r in rois], dtype=np.float64),
        "ed_hr": np.array([r.ed_range["hr"] for r in rois], dtype=np.float64),
        "ed_fr": np.array([r.ed_range["fr"] for r in rois], dtype=np.float64),
        "views_hr": np.array([len(r.view_spectra["hr"]) for r in rois], dtype=np.int64),
        "views_fr": np.array([len(r.view_spectra["fr"]) for r in rois], dtype=np.int64),
        "centre_m": np.array([r.roi.centre_m for r in rois]).reshape(len(rois), 3),
    }

    members: dict[str, Any] = arrays  # numpy's stub binds ** to allow_pickle

    def w(p: Path) -> None:
        with p.open("wb") as fh:
            np.savez(fh, **members)

    atomic_write(path, w)


def load_rois(path: Path) -> dict[str, NDArray]:
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def _usable(samples: list[Any], min_rois: int) -> tuple[list[Any], dict[str, object]]:
    """Drop a method's spectra from the study where fewer than ``min_rois`` ROIs, or ROIs of
    fewer than 3 plants, carry it (its PLSR is then reported unavailable, with
    ``spad_unavailable_<m>`` saying why)."""
    from twin.pipeline.evaluate import STUDY_METHODS

    out = list(samples)
    notes: dict[str, object] = {}
    for m in STUDY_METHODS:
        key = f"spectrum_{m}"
        carry = [s for s in samples if getattr(s, key) is not None]
        n, plants = len(carry), len({s.plant_id for s in carry})
        notes[f"study_rois_{m}"] = n
        why = ""
        if n < min_rois:
            what = "the true" if m == "truth" else m.upper()
            why = f"{n} ROIs carry {what} reflectance, at least {min_rois} required"
        elif plants < 3:
            why = f"{m.upper()} ROIs of {plants} plants; the leave-plants-out PLSR needs 3"
        if why:
            notes[f"spad_unavailable_{m}"] = why
            out = [dataclasses.replace(s, **{key: None}) for s in out]
    return out, notes


def study_stage(
    folder: Path,
    *,
    plant_folders: Sequence[Path],
    main_folder: Path,
    bands: Sequence[Band],
    min_rois: int,
    max_components: int,
) -> dict[str, object]:
    """The PLSR SPAD study over every plant's ROIs and Figures 9, 11, S2, 12."""
    from algorithms.fusion.ply import read_ply_vertices
    from twin.pipeline.evaluate import RoiSample, run_spad_study, spad_map
    from twin.viz.mpc_figures import plot_pearson, plot_plsr, plot_roi_errors, plot_spad_map

    t0 = time.perf_counter()
    samples: list[RoiSample] = []
    labels: list[str] = []
    rmse: dict[str, list[float]] = {"hr": [], "fr": []}
    ed: dict[str, list[float]] = {"hr": [], "fr": []}
    for f in plant_folders:
        r = load_rois(f / ROIS)
        for i in range(len(r["leaf_id"])):
            hr, fr = r["fused_hr"][i], r["fused_fr"][i]
            samples.append(
                RoiSample(
                    str(r["species"][i]),
                    str(r["plant_id"][i]),
                    int(r["leaf_id"][i]),
                    float(r["spad"][i]),
                    hr if np.all(np.isfinite(hr)) else None,
                    fr if np.all(np.isfinite(fr)) else None,
                    np.asarray(r["truth"][i], dtype=np.float64),
                )
            )
            labels.append(f"{r['plant_id'][i]}:{int(r['leaf_id'][i])}")
            for m in ("hr", "fr"):
                rmse[m].append(float(r[f"rmse_{m}"][i]))
                ed[m].append(float(r[f"ed_{m}"][i]))
    metrics: dict[str, object] = {"study_plants": len(plant_folders), "study_rois": len(samples)}
    for m in ("hr", "fr"):
        a, e = np.array(rmse[m]), np.array(ed[m])
        metrics[f"refl_rmse_{m}"] = float(np.nanmean(a)) if np.isfinite(a).any() else np.nan
        metrics[f"ed_range_{m}"] = float(np.nanmean(e)) if np.isfinite(e).any() else np.nan
        metrics[f"refl_rmse_{m}_rois"] = int(np.isfinite(a).sum())
    plot_roi_errors(folder / "fig9_roi_rmse_ed.png", labels, rmse, ed)
    samples, unusable = _usable(samples, min_rois)
    metrics |= unusable
    study = run_spad_study(samples, min_rois=min_rois, max_components=max_components)
    metrics |= study.metrics()
    for m in ("hr", "fr", "truth"):
        metrics.setdefault(f"spad_r2_{m}", np.nan)
        metrics.setdefault(f"spad_rmse_{m}", np.nan)
        k = [float(np.mean(s.plsr[m].components)) for s in study.species.values() if m in s.plsr]
        if k:
            metrics[f"spad_plsr_components_{m}"] = float(np.mean(k))
    plot_plsr(folder / "fig11_plsr.png", {s: v.plsr for s, v in study.species.items()})
    plot_pearson(
        folder / "figS2_pearson.png",
        [b.center_nm for b in bands],
        {s: v.pearson_abs for s, v in study.species.items()},
    )
    v = read_ply_vertices(main_folder / MPC_PLY)
    pts = np.stack([v["x"], v["y"], v["z"]], axis=1)
    n_b = len(bands)
    # the map by HR where the study could use HR, else by FR; none when neither is usable
    usable = [
        m
        for m in ("hr", "fr")
        if f"refl_{m}_{n_b - 1}" in v and f"spad_unavailable_{m}" not in metrics
    ]
    rgb = np.stack([v["red"], v["green"], v["blue"]], axis=1).astype(np.float64)
    if usable:
        method = usable[0]
        refl = np.stack([v[f"refl_{method}_{b}"] for b in range(n_b)], axis=1).astype(np.float64)
        spad = spad_map(samples, refl, method, max_components=max_components)
    else:
        method, spad = "none", np.full(len(pts), np.nan)
    plot_spad_map(folder / "fig12_spad_map.png", pts, rgb, spad)
    metrics["spad_map_method"] = method
    metrics["spad_map_points"] = int(np.isfinite(spad).sum())
    metrics["wall_time_s"] = time.perf_counter() - t0
    return metrics

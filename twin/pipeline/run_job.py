"""``twin run SCENARIO --out DIR [--fast]``: the seed's whole experiment, the project's main job
(issue 13; seed §2.1-2.4, §3.2-3.4).

Stages, each a content-keyed folder under ``DIR/stages`` (:mod:`twin.pipeline.stage_cache`):

1. ``acquire-s<seed>`` per study plant: the scenario's own plant by ``twin acquire`` with its
   recording (coverage eq. (5) against ground truth); the other plants of the study
   (``[study]``: same species, other seeds, same cell and light) by the same acquisition with
   ``study.views`` (:mod:`twin.pipeline.run_acquisition`);
2. ``reference``: the reference acquisition (hemisphere grid + the flat panel) and the NeREF
   dataset, once for the study's light;
3. ``neref``: NeREF training on it;
4. ``mpc-s<seed>`` per plant: FR and HR calibration of every capture, the single-frame and the
   whole-plant 3DMPC (PLY; rerun recording with a band timeline for the scenario's plant), six
   ROIs scored against the true leaf spectra (:mod:`twin.pipeline.run_calibration`);
5. ``study``: leave-plants-out PLSR of SPAD from FR and from HR, Figures 9, 11, S2, 12.

Each stage is built once the stages it reads are finished, on ``--workers`` processes
(:meth:`~twin.pipeline.stage_cache.StageCache.run_graph`): the reference acquisition first, the
NeREF training as soon as it is done (beside the plants' acquisitions), each plant's 3DMPC as
soon as its acquisition and the NeREF are.

Then ``report.html`` (self-contained), ``mpc.ply`` and ``mpc.rrd`` (the scenario's plant) and
a flat ``metrics.json`` in ``DIR``. A re-run reuses every stage whose key (its resolved
configuration, its inputs' keys, the code version) is unchanged; ``--fast`` keeps every stage
with fewer views, fewer plants, a coarser reference grid and a shorter training
(:data:`FAST`), for CI.
"""

from __future__ import annotations

import dataclasses
import functools
import shutil
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from twin import manifest
from twin.config import Scenario, StudyConfig, load_scenario
from twin.errors import ConfigError
from twin.outputs import RunDir
from twin.pipeline.stage_cache import Builder, StageCache, StageNode, StageOutput, StageSpec

__all__ = ["FAST", "REQUIRED_METRICS", "run_twin", "study_seeds"]

FAST: dict[str, object] = {
    "scenario_views": ("fvp",),
    "plants": 3,
    "study_views": ("fvp",),
    "reference_azimuth_step_deg": 90.0,
    "reference_pixel_stride": 4,
    "neref_max_time_s": 20.0,
    "neref_max_epochs": 30,
    "min_rois": 6,
}
"""``--fast``: every stage, with the FVPs only, three plants, a 90° reference grid, every
fourth hemisphere pixel, 20 s of NeREF training and a study floor of 6 ROIs."""

STUDY_METRICS = (
    "refl_rmse_hr",
    "refl_rmse_fr",
    "ed_range_hr",
    "ed_range_fr",
    "spad_r2_hr",
    "spad_r2_fr",
    "spad_rmse_hr",
    "spad_rmse_fr",
)
"""The study's headline numbers, as metrics.json carries them."""

REQUIRED_METRICS = (
    "neref_r2",
    "neref_rmse",
    *STUDY_METRICS,
    "coverage_rgb",
    "coverage_rgbms",
    "wall_time_s",
)

_ACQ_SOURCES = (
    "twin/pipeline/run_acquisition.py",
    "twin/pipeline/acquire.py",
    "twin/pipeline/acquire_job.py",
    "twin/pipeline/planning.py",
    "twin/pipeline/tour.py",
    "twin/strategies.py",
    "twin/hardware/replay.py",
    "twin/config",
    "twin/sensors",
    "twin/sim",
    "twin/scene",
    "twin/plants",
    "twin/spectra",
    "twin/light",
    "twin/robot",
    "algorithms/nbv",
    "algorithms/fusion",
    "algorithms/motion",
    "algorithms/ordering",
    "algorithms/kinematics",
    "algorithms/metrics",
)
_REFERENCE_SOURCES = (
    *_ACQ_SOURCES,
    "twin/pipeline/reference_acquisition.py",
    "twin/pipeline/reference_views.py",
    "twin/pipeline/neref_dataset_job.py",
    "twin/pipeline/neref_jobs.py",
    "algorithms/neref",
)
_NEREF_SOURCES = (
    "twin/pipeline/run_acquisition.py",
    "twin/pipeline/neref_jobs.py",
    "algorithms/neref",
)
_MPC_SOURCES = (
    "twin/pipeline/run_calibration.py",
    "twin/pipeline/mpc.py",
    "twin/pipeline/acquire.py",
    "twin/pipeline/acquire_job.py",
    "twin/pipeline/evaluate.py",
    "twin/viz/mpc_figures.py",
    "algorithms/calibration",
    "algorithms/fusion",
    "algorithms/metrics",
    "algorithms/neref/model.py",
    "twin/spectra",
    "twin/plants",
    "twin/scene",
)
_STUDY_SOURCES = (
    "twin/pipeline/run_calibration.py",
    "twin/pipeline/evaluate.py",
    "twin/viz/mpc_figures.py",
    "algorithms/traits",
    "algorithms/metrics",
)


def study_seeds(scenario: Scenario, plants: int) -> list[int]:
    """The study's plant seeds: the scenario's own first, then ``study.seeds`` (or
    ``seed + 1, seed + 2, ...``), ``plants`` in all."""
    cfg = scenario.study
    others = list(cfg.seeds) or [scenario.seed + k for k in range(1, plants)]
    others = [s for s in others if s != scenario.seed]
    if len(others) < plants - 1:
        raise ConfigError(
            f"study.seeds names {len(others)} other plants; study.plants = {plants} needs "
            f"{plants - 1} (or leave study.seeds empty)"
        )
    return [scenario.seed, *others[: plants - 1]]


@dataclasses.dataclass(frozen=True)
class _Settings:
    fast: bool
    scenario_views: tuple[str, ...]
    plants: int
    study_views: tuple[str, ...]
    azimuth_step_deg: float
    pixel_stride: int
    neref_model: str
    neref_max_time_s: float
    neref_max_epochs: int | None
    min_rois: int
    rois_per_plant: int
    roi_radius_m: float
    max_components: int


def _settings(scenario: Scenario, fast: bool) -> _Settings:
    cfg = scenario.study
    s = _Settings(
        fast=fast,
        scenario_views=tuple(scenario.acquisition.views),
        plants=cfg.plants,
        study_views=tuple(cfg.views),
        azimuth_step_deg=cfg.reference_azimuth_step_deg,
        pixel_stride=cfg.reference_pixel_stride,
        neref_model=cfg.neref_model,
        neref_max_time_s=cfg.neref_max_time_s,
        neref_max_epochs=None,
        min_rois=cfg.min_rois,
        rois_per_plant=cfg.rois_per_plant,
        roi_radius_m=cfg.roi_radius_m,
        max_components=cfg.plsr_max_components,
    )
    if fast:
        f = FAST
        s = dataclasses.replace(
            s,
            scenario_views=tuple(f["scenario_views"]),  # type: ignore[arg-type]
            plants=min(cfg.plants, int(f["plants"])),  # type: ignore[call-overload]
            study_views=tuple(f["study_views"]),  # type: ignore[arg-type]
            azimuth_step_deg=float(f["reference_azimuth_step_deg"]),  # type: ignore[arg-type]
            pixel_stride=int(f["reference_pixel_stride"]),  # type: ignore[call-overload]
            neref_max_time_s=min(cfg.neref_max_time_s, float(f["neref_max_time_s"])),  # type: ignore[arg-type]
            neref_max_epochs=int(f["neref_max_epochs"]),  # type: ignore[call-overload]
            min_rois=min(cfg.min_rois, int(f["min_rois"])),  # type: ignore[call-overload]
        )
    if s.plants < 3:
        raise ConfigError(
            f"study.plants = {s.plants}: the leave-plants-out PLSR needs at least 3 plants"
        )
    if abs(360.0 / s.azimuth_step_deg - round(360.0 / s.azimuth_step_deg)) > 1e-9:
        raise ConfigError(
            f"study.reference_azimuth_step_deg = {s.azimuth_step_deg:g}: allowed a divisor "
            "of 360 (e.g. 15, 30, 45, 90)"
        )
    return s


@dataclasses.dataclass(frozen=True)
class _Nested:
    """A stage builder that runs another command's job (``twin acquire``, ``twin neref
    dataset|train``) as that command: its :class:`RunDir` folders inside the stage belong to
    a nested invocation of ``command`` (so they accept the command's own nested folders), and
    a failure or interrupt marks them ``failed``/``interrupted`` before it propagates.
    ``overwrite``: the nested job may reopen its own folder (``twin neref dataset`` opens its
    output folder twice, the second time without the scenario, which the usual rules refuse;
    the stage's folder is new and empty, so nothing else can be overwritten). Picklable
    (``build`` a ``functools.partial`` of a module-level function), so that independent
    stages can be built on worker processes."""

    command: str
    build: Builder
    overwrite: bool = False

    def __call__(self, folder: Path) -> Mapping[str, object]:
        with manifest.invocation(
            self.command, {"stage": folder.name}, overwrite=self.overwrite
        ) as inv:
            try:
                return self.build(folder)
            except BaseException as exc:
                status = "interrupted" if isinstance(exc, KeyboardInterrupt) else "failed"
                manifest.abandon_runs(inv, status, f"{type(exc).__name__}: {exc}")
                raise


def _progress(quiet: bool, total: int) -> tuple[Any, Callable[[str, str], None]]:
    from twin.pipeline.acquire_job import progress_bar

    bar = progress_bar(total, "twin run", quiet)

    def on_event(name: str, what: str) -> None:
        bar.set_postfix_str(f"{name}: {what}")
        if what in ("reused", "built"):
            bar.update(1)

    return bar, on_event


def run_twin(
    scenario_path: str | Path,
    out: str | Path,
    *,
    fast: bool = False,
    quiet: bool = False,
    workers: int = 2,
) -> dict[str, object]:
    """Run the whole experiment of ``scenario_path`` into ``out`` (module docstring).
    ``workers``: processes that build independent stages at once (the plants' acquisitions
    and the reference acquisition; the plants' 3DMPCs); 1 builds every stage here."""
    if workers < 1:
        raise ConfigError(f"--workers {workers}: allowed 1 or more")
    t_start = time.perf_counter()
    scenario = load_scenario(str(scenario_path))
    st = _settings(scenario, fast)
    seeds = study_seeds(scenario, st.plants)
    prev = manifest.read_manifest(Path(out)) if Path(out).is_dir() else None
    run = RunDir(
        out,
        command="run",
        scenario=scenario,
        scenario_file=scenario_path,
        # a previous `twin run` here (another scenario revision included) is replaced, its
        # stage cache kept; any other folder follows the usual rules
        overwrite=True if prev is not None and prev.get("command") == "run" else None,
    )
    base = dataclasses.asdict(dataclasses.replace(scenario, study=StudyConfig()))
    n_stages = len(seeds) * 2 + 3
    bar, on_event = _progress(quiet, n_stages)
    cache = StageCache(run.path / "stages", on_event)
    try:
        outputs = _run_stages(cache, scenario, scenario_path, st, seeds, base, workers)
    finally:
        bar.close()
    return _finish(run, scenario, st, seeds, outputs, cache, t_start, workers)


def _run_stages(
    cache: StageCache,
    scenario: Scenario,
    scenario_path: str | Path,
    st: _Settings,
    seeds: list[int],
    base: dict[str, object],
    workers: int,
) -> dict[str, StageOutput]:
    """Every stage, each once the stages it reads are finished, on ``workers`` processes
    (:meth:`StageCache.run_graph`). Priority when a worker frees: the reference acquisition,
    then the NeREF training (which waits only for it, so it runs beside the plants'
    acquisitions), the plants' acquisitions (the scenario's plant first), their 3DMPCs, the
    study."""
    from twin.pipeline import run_acquisition as ra

    nodes = [
        StageNode(
            "reference", (), functools.partial(_reference_node, str(scenario_path), st, base)
        ),
        StageNode("neref", ("reference",), functools.partial(_neref_node, st)),
    ]
    for i, seed in enumerate(seeds):
        nodes.append(
            StageNode(
                f"acquire-s{seed}",
                (),
                functools.partial(
                    _acquire_node, scenario, str(scenario_path), st, base, seed, i == 0
                ),
            )
        )
    for i, seed in enumerate(seeds):
        nodes.append(
            StageNode(
                f"mpc-s{seed}",
                (f"acquire-s{seed}", "reference", "neref"),
                functools.partial(_mpc_node, scenario, st, base, seed, i == 0),
            )
        )
    mpc_names = tuple(f"mpc-s{seed}" for seed in seeds)
    nodes.append(
        StageNode(
            "study",
            (*mpc_names, f"acquire-s{seeds[0]}"),
            functools.partial(_study_node, st, mpc_names, f"acquire-s{seeds[0]}", ra.RECORDING),
        )
    )
    return dict(cache.run_graph(nodes, workers))


def _reference_node(
    scenario_path: str, st: _Settings, base: dict[str, object], _done: Mapping[str, StageOutput]
) -> tuple[StageSpec, Builder]:
    spec = StageSpec(
        "reference",
        {"scenario": base, "azimuth_step_deg": st.azimuth_step_deg, "stride": st.pixel_stride},
        sources=_REFERENCE_SOURCES,
    )
    build = functools.partial(
        _acquire_reference, scenario_path, st.azimuth_step_deg, st.pixel_stride
    )
    return spec, _Nested("neref dataset", build, overwrite=True)


def _neref_node(st: _Settings, done: Mapping[str, StageOutput]) -> tuple[StageSpec, Builder]:
    from twin.pipeline.run_acquisition import DATASET

    ref = done["reference"]
    spec = StageSpec(
        "neref",
        {
            "model": st.neref_model,
            "max_time_s": st.neref_max_time_s,
            "max_epochs": st.neref_max_epochs,
        },
        inputs=(ref,),
        sources=_NEREF_SOURCES,
    )
    build = functools.partial(
        _train_reference_field,
        ref.path / DATASET,
        st.neref_model,
        st.neref_max_time_s,
        st.neref_max_epochs,
    )
    return spec, _Nested("neref train", build)


def _acquire_node(
    scenario: Scenario,
    scenario_path: str,
    st: _Settings,
    base: dict[str, object],
    seed: int,
    scenario_plant: bool,
    _done: Mapping[str, StageOutput],
) -> tuple[StageSpec, Builder]:
    views = st.scenario_views if scenario_plant else st.study_views
    spec = StageSpec(
        f"acquire-s{seed}",
        {"scenario": base, "seed": seed, "views": views, "scenario_plant": scenario_plant},
        sources=_ACQ_SOURCES,
    )
    build: Builder = (
        functools.partial(_acquire_scenario_plant, scenario_path, views)
        if scenario_plant
        else functools.partial(_acquire_study_plant, scenario, seed, views)
    )
    return spec, _Nested("acquire", build)


def _mpc_node(
    scenario: Scenario,
    st: _Settings,
    base: dict[str, object],
    seed: int,
    scenario_plant: bool,
    done: Mapping[str, StageOutput],
) -> tuple[StageSpec, Builder]:
    from twin.pipeline import run_acquisition as ra
    from twin.pipeline.neref_dataset_job import PANEL_NAME
    from twin.pipeline.neref_jobs import CHECKPOINT_NAME

    acq, ref, neref = done[f"acquire-s{seed}"], done["reference"], done["neref"]
    dataset = ref.path / ra.DATASET
    panel = dataset / PANEL_NAME
    spec = StageSpec(
        f"mpc-s{seed}",
        {
            "scenario": base,
            "seed": seed,
            "rois_per_plant": st.rois_per_plant,
            "roi_radius_m": st.roi_radius_m,
            "rerun": scenario_plant,
            "reference_grid_step_deg": st.azimuth_step_deg,
        },
        inputs=(acq, ref, neref),
        sources=_MPC_SOURCES,
    )
    build = functools.partial(
        _plant_mpc,
        scenario=scenario,
        seed=seed,
        recording=acq.path / ra.RECORDING,
        panel_npz=panel if panel.is_file() else None,
        panel_missing_reason=_panel_reason(ref),
        checkpoint=neref.path / ra.TRAINING / CHECKPOINT_NAME,
        dataset_dir=dataset,
        reference_grid_step_deg=st.azimuth_step_deg,
        n_rois=st.rois_per_plant,
        roi_radius_m=st.roi_radius_m,
        write_rerun=scenario_plant,
    )
    return spec, build


def _study_node(
    st: _Settings,
    mpc_names: tuple[str, ...],
    main_acquisition: str,
    recording: str,
    done: Mapping[str, StageOutput],
) -> tuple[StageSpec, Builder]:
    from twin.pipeline import run_calibration as rc

    mpcs = tuple(done[n] for n in mpc_names)
    _, bands = rc.recorded_captures(done[main_acquisition].path / recording)
    spec = StageSpec(
        "study",
        {"min_rois": st.min_rois, "max_components": st.max_components},
        inputs=mpcs,
        sources=_STUDY_SOURCES,
    )
    build = functools.partial(
        _study,
        plant_folders=[m.path for m in mpcs],
        main_folder=mpcs[0].path,
        bands=bands,
        min_rois=st.min_rois,
        max_components=st.max_components,
    )
    return spec, build


def _acquire_reference(
    scenario_path: str, azimuth_step_deg: float, pixel_stride: int, folder: Path
) -> Mapping[str, object]:
    from twin.pipeline.run_acquisition import acquire_reference

    return acquire_reference(
        scenario_path, folder, azimuth_step_deg=azimuth_step_deg, pixel_stride=pixel_stride
    )


def _train_reference_field(
    dataset: Path, model: str, max_time_s: float, max_epochs: int | None, folder: Path
) -> Mapping[str, object]:
    from twin.pipeline.run_acquisition import train_reference_field

    return train_reference_field(
        dataset, folder, model=model, max_time_s=max_time_s, max_epochs=max_epochs
    )


def _acquire_scenario_plant(
    scenario_path: str | Path, views: tuple[str, ...], folder: Path
) -> Mapping[str, object]:
    from twin.pipeline.run_acquisition import acquire_scenario_plant

    return acquire_scenario_plant(scenario_path, folder, views)


def _acquire_study_plant(
    scenario: Scenario, seed: int, views: tuple[str, ...], folder: Path
) -> Mapping[str, object]:
    from twin.pipeline.run_acquisition import acquire_study_plant

    return acquire_study_plant(scenario, seed, views, folder)


def _plant_mpc(folder: Path, **kw: Any) -> Mapping[str, object]:
    from twin.pipeline.run_calibration import plant_mpc_stage

    return plant_mpc_stage(folder, **kw)


def _study(folder: Path, **kw: Any) -> Mapping[str, object]:
    from twin.pipeline.run_calibration import study_stage

    return study_stage(folder, **kw)


def _panel_reason(ref: StageOutput) -> str:
    """Why the reference acquisition has no panel view (its ``reference_views.json``)."""
    import json

    try:
        views = json.loads((ref.path / "dataset" / "reference_views.json").read_text())
        why = views.get("panel_reason") or "not recorded"
    except (OSError, ValueError):
        why = "the reference acquisition wrote no reference_views.json"
    return f"the reference acquisition has no panel view ({why})"


def _finish(
    run: RunDir,
    scenario: Scenario,
    st: _Settings,
    seeds: list[int],
    outputs: dict[str, StageOutput],
    cache: StageCache,
    t_start: float,
    workers: int,
) -> dict[str, object]:
    from twin.pipeline import run_calibration as rc
    from twin.viz.run_report import write_report

    main_acq = outputs[f"acquire-s{seeds[0]}"]
    main_mpc = outputs[f"mpc-s{seeds[0]}"]
    study = outputs["study"]
    neref = outputs["neref"]
    m: dict[str, object] = {
        "scenario": scenario.name,
        "species": scenario.plant.species,
        "fast": st.fast,
        "study_seeds": ",".join(str(s) for s in seeds),
        "neref_r2": neref.metrics.get("r2_test"),
        "neref_rmse": neref.metrics.get("rmse_test"),
        "neref_rmse_dn_per_s": neref.metrics.get("rmse_dn_per_s_test"),
        "neref_epochs": neref.metrics.get("epochs_run"),
        "coverage_rgb": main_acq.metrics.get("coverage_rgb"),
        "coverage_rgbms": main_acq.metrics.get("coverage_rgbms"),
        "n_views": main_acq.metrics.get("n_views"),
        "reference_views_captured": outputs["reference"].metrics.get("reference_views_captured"),
        "panel_captured": outputs["reference"].metrics.get("panel_captured"),
    }
    for k in STUDY_METRICS:
        m[k] = study.metrics.get(k, np.nan)
    m |= {
        k: v
        for k, v in study.metrics.items()
        if k not in m and k != "wall_time_s" and isinstance(v, (int, float, str))
    }
    for k in (
        "refl_rmse_hr",
        "refl_rmse_fr",
        "ed_range_hr",
        "ed_range_fr",
        "share_far_from_plant",
        "distance_to_plant_p99_m",
    ):
        m[f"{k}_scenario_plant"] = main_mpc.metrics.get(k, np.nan)
    mpcs = [outputs[f"mpc-s{s}"] for s in seeds]
    totals: dict[str, int] = {}
    for o in mpcs:
        for k, v in o.metrics.items():
            if k.startswith("mpc_") and isinstance(v, (int, float)):
                totals[k] = totals.get(k, 0) + int(v)
    m |= totals
    fr_missing = [
        str(o.metrics.get("fr_unavailable_reason"))
        for o in mpcs
        if not o.metrics.get("fr_available")
    ]
    m["fr_available"] = not fr_missing
    m["fr_unavailable_reason"] = fr_missing[0] if fr_missing else ""
    groups = {"acquire": 0.0, "reference": 0.0, "neref": 0.0, "mpc": 0.0, "study": 0.0}
    cpu = dict.fromkeys(groups, 0.0)
    for o in cache.outputs:
        kind = o.name.split("-")[0]
        groups[kind] = groups.get(kind, 0.0) + float(o.build_time_s)
        cpu[kind] = cpu.get(kind, 0.0) + float(o.build_cpu_s)
        m[f"stage_{o.name}_s"] = float(o.build_time_s)
        m[f"stage_{o.name}_cpu_s"] = float(o.build_cpu_s)
        m[f"stage_{o.name}_reused"] = o.reused
    for kind, t in groups.items():
        m[f"time_{kind}_s"] = t  # summed over the group's stages (parallel builds overlap)
        m[f"cpu_{kind}_s"] = cpu[kind]
    m["workers"] = workers
    m["stages_built"] = sum(not o.reused for o in cache.outputs)
    m["stages_reused"] = sum(o.reused for o in cache.outputs)
    run.write_with("mpc.ply", lambda p: shutil.copyfile(main_mpc.file(rc.MPC_PLY), p))
    if main_mpc.file(rc.RRD).is_file():
        run.write_with("mpc.rrd", lambda p: shutil.copyfile(main_mpc.file(rc.RRD), p))
    figures = [
        (
            main_acq.path / "acquire" / "coverage.png",
            "Figure 8-like: coverage eq. (5) of the scenario plant per view combination",
        ),
        (
            main_mpc.file(rc.FIG10),
            "Figure 10-like: single-frame 3DMPC at 740.7 nm, FR | HR (scenario plant)",
        ),
        (main_mpc.file(rc.BAND_MAP), "whole-plant 3DMPC at 740.7 nm, FR | HR (scenario plant)"),
        (
            study.file("fig9_roi_rmse_ed.png"),
            "Figure 9-like: RMSE eq. (6) and ED range eq. (7) per ROI, FR vs HR",
        ),
        (study.file("fig11_plsr.png"), "Figure 11-like: leave-plants-out PLSR of SPAD, FR | HR"),
        (
            study.file("figS2_pearson.png"),
            "Figure S2-like: |Pearson r| (eq. (4)) of band reflectance with SPAD",
        ),
        (
            study.file("fig12_spad_map.png"),
            "Figure 12-like: RGB and predicted SPAD on the scenario plant's 3DMPC",
        ),
    ]
    m["wall_time_s"] = time.perf_counter() - t_start
    notes = [
        f"Study: {len(seeds)} {scenario.plant.species} plants (seeds {m['study_seeds']}), "
        f"{study.metrics.get('study_rois')} ROIs; reference acquisition and NeREF shared by "
        "all plants (one light).",
    ]
    if st.fast:
        notes.append(
            "--fast: FVPs only, three plants, 90° reference grid, short NeREF training, "
            f"study floor {st.min_rois} ROIs: numbers are a smoke test, not the experiment."
        )
    if fr_missing:
        notes.append(f"FR unavailable: {fr_missing[0]}")
    write_report(
        run.file("report.html"),
        title=f"twin run {scenario.name}",
        species=scenario.plant.species,
        metrics=m,
        stages=[
            {"name": o.name, "reused": o.reused, "build_time_s": o.build_time_s, "key": o.key}
            for o in cache.outputs
        ],
        figures=[(p, c) for p, c in figures if p.is_file()],
        notes=notes,
    )
    m["wall_time_s"] = time.perf_counter() - t_start
    run.add_metrics(m)
    return dict(run.metrics)

"""The ``twin`` command line.

Every command takes a scenario TOML file and ``--out DIR``, and writes everything it produces
into that one folder: ``run.json`` (the manifest, :mod:`twin.manifest`), its outputs and a flat
``metrics.json`` last.

Failure contract (README, "Errors and exit codes"):

* exit 0: done; a warning (a plant beyond reach, a frame without valid depth) is one line
  ``twin CMD: warning: ...`` on stderr;
* exit 2: bad input or an expected failure (:class:`~twin.errors.TwinError`, an unusable path,
  a bad option): one line ``twin CMD: error: ...`` naming the cause;
* exit 1: an internal error (a bug): one line naming it and the log file holding the
  traceback;
* exit 130: interrupted (SIGINT / Ctrl-C): one line ``twin CMD: interrupted``, no traceback.

A failed or interrupted run leaves ``run.json`` with status ``failed`` / ``interrupted`` and no
``metrics.json``; every file it did write is whole (atomic writes).
"""

from __future__ import annotations

import argparse
import inspect
import math
import os
import sys
import tempfile
import time
import traceback
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

from twin import manifest
from twin.errors import TwinError, TwinWarning

EXIT_OK, EXIT_INTERNAL, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
MAX_REPEATS = 1000
VALUE_OPTIONS = ("--pose", "--joints", "--views", "--out", "--repeats")
"""Options whose value may start with '-' (``--pose -0.3,0.1,...``)."""


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (``twin CMD: error: ...``, exit 2) instead of usage."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _out_dir(text: str) -> str:
    if not text.strip():
        raise argparse.ArgumentTypeError("--out is empty; allowed: a folder path")
    return text


def _repeats(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not an integer; allowed: an integer from 1 to {MAX_REPEATS}"
        ) from None
    if not 1 <= n <= MAX_REPEATS:
        raise argparse.ArgumentTypeError(
            f"{n} is out of range; allowed: an integer from 1 to {MAX_REPEATS}"
        )
    return n


def _numbers(n: int, what: str) -> Callable[[str], str]:
    """An argparse type: ``n`` comma-separated finite numbers (kept as the text)."""

    def parse(text: str) -> str:
        parts = text.split(",")
        try:
            values = [float(p) for p in parts]
        except ValueError:
            values = []
        if len(values) != n or not all(math.isfinite(v) for v in values):
            raise argparse.ArgumentTypeError(
                f"{text!r}: expected {n} comma-separated finite numbers ({what})"
            )
        return text

    return parse


def _job(
    module: str, name: str, **kwargs: Any
) -> Callable[[argparse.Namespace], dict[str, object]]:
    """Call ``module.name(args.scenario, args.out, **kwargs from args)``; ``quiet`` is passed
    only to jobs that take it."""

    def run(args: argparse.Namespace) -> dict[str, object]:
        import importlib

        fn = getattr(importlib.import_module(module), name)
        extra = {k: getattr(args, attr) for k, attr in kwargs.items()}
        if "quiet" in inspect.signature(fn).parameters:
            extra["quiet"] = args.quiet_effective
        return dict(fn(args.scenario, args.out, **extra))

    return run


def _bench(args: argparse.Namespace) -> dict[str, object]:
    if args.what == "nbv":
        from twin.pipeline.bench_nbv import run_bench_nbv

        return run_bench_nbv(
            args.out,
            args.strategies,
            args.plants,
            args.seeds,
            args.budget,
            fidelity=args.fidelity,
            workers=args.workers,
            quiet=args.quiet_effective,
            quick=args.quick,
            executor=args.executor,
            ray_address=args.ray_address,
        )
    if args.what == "neref":
        return _job("twin.pipeline.neref_dataset_job", "bench_neref_job", max_time_s="max_time_s")(
            args
        )
    if args.what == "render":
        return _job("twin.pipeline.bench_render", "run_bench_render", repeats="repeats")(args)
    if args.what == "env":
        return _job("twin.pipeline.bench_env", "run_bench_env", repeats="repeats")(args)
    return _job("twin.pipeline.bench_acquire", "run_bench_acquire", repeats="repeats")(args)


def _regress(args: argparse.Namespace) -> dict[str, object]:
    from twin.pipeline.regress import run_regress

    return run_regress(
        args.suite, args.out, args.baseline, update=args.update, quiet=args.quiet_effective
    )


def _serve_ur(args: argparse.Namespace) -> dict[str, object]:
    from twin.pipeline.serve_ur_job import run_serve_ur

    return run_serve_ur(args)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="twin", description="Digital twin of a UGV + UR5 plant-phenotyping robot."
    )
    parser.add_argument(
        "--quiet",
        action="store_true",
        help="no progress bars (also off when stderr is not a terminal)",
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def common(p: argparse.ArgumentParser) -> None:
        p.add_argument(
            "--out", required=True, type=_out_dir, help="output folder (created if missing)"
        )
        p.add_argument(
            "--overwrite",
            action="store_true",
            help="replace another run's outputs in --out (its files are removed first)",
        )
        p.add_argument(
            "--quiet", action="store_true", default=argparse.SUPPRESS, help="no progress bars"
        )

    def add(
        name: str, helptext: str, fn: Callable[[argparse.Namespace], dict[str, object]]
    ) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=helptext, description=helptext)
        p.add_argument("scenario", help="scenario TOML file, e.g. scenarios/tomato.toml")
        common(p)
        p.set_defaults(func=fn)
        return p

    from twin.strategies import available_strategies

    add(
        "scene",
        "build the scene; write MJCF, previews, a rerun recording and plant traits",
        _job("twin.pipeline.scene_job", "run_scene"),
    )
    r = add(
        "render",
        "render one RGB-D frame and one 25-band MS frame",
        _job("twin.pipeline.render_job", "run_render", pose="pose", joints="joints"),
    )
    r.add_argument(
        "--pose",
        default=None,
        type=_numbers(6, "eye x,y,z and target x,y,z [m]"),
        help="camera pose as 'x,y,z,tx,ty,tz': RGB-D camera position and look-at "
        "target in the arm base frame [m] (default: a view of the plant)",
    )
    r.add_argument(
        "--joints",
        default=None,
        type=_numbers(6, "joint angles [rad]"),
        help="six comma-separated joint angles [rad] instead of --pose",
    )
    a = add(
        "acquire",
        "run the seed's adaptive acquisition (FVP, VVP, AVP)",
        _job(
            "twin.pipeline.acquire_job",
            "run_acquire",
            views="views",
            backend="backend",
            robot_host="robot_host",
            robot_ports="robot_ports",
            camera_port="camera_port",
            record="record",
        ),
    )
    a.add_argument(
        "--views",
        default=None,
        help="comma-separated view strategies, run in order: "
        f"{','.join(available_strategies())} (twin.strategies)",
    )
    from twin.pipeline.serve_ur_job import parse_port
    from twin.sim.ur_server import parse_ports

    a.add_argument(
        "--backend",
        choices=("sim", "ur"),
        default="sim",
        help="sim: the twin in this process; ur: the UR controller at --robot-host "
        "(a real one, or `twin serve-ur`) with the cameras of that twin over "
        "the camera wire protocol",
    )
    a.add_argument("--robot-host", default="127.0.0.1", help="the controller's address (ur)")
    a.add_argument(
        "--robot-ports",
        type=parse_ports,
        default=(30002, 30003, 30004),
        help="script,real-time,RTDE ports of the controller (ur)",
    )
    a.add_argument(
        "--camera-port",
        type=parse_port,
        default=30010,
        help="camera wire protocol port beside serve-ur (ur)",
    )
    a.add_argument(
        "--record",
        default=None,
        help="also write a recording of every frame, pose, joint state and clock "
        "reading to this new folder (twin.hardware.replay)",
    )
    w = add(
        "run",
        "the whole experiment: acquisition, reference, NeREF, FR/HR calibration, 3DMPC, "
        "ROI evaluation and the SPAD study, with report.html (stages cached by content)",
        _job("twin.pipeline.run_job", "run_twin", fast="fast", workers="workers"),
    )
    w.add_argument(
        "--fast",
        action="store_true",
        help="every stage with fewer views, plants and reference views and a shorter "
        "NeREF training (CI)",
    )
    w.add_argument(
        "--workers",
        type=int,
        default=2,
        help="processes building independent stages at once (the plants' acquisitions and "
        "the reference acquisition, the plants' 3DMPCs); 1: every stage in this process "
        "(default: 2)",
    )
    _add_train_policy(add)
    s = sub.add_parser(
        "serve-ur",
        help="serve the twin as a UR controller (ports 30002-30004) "
        "and its cameras, until Ctrl-C or --duration-s",
    )
    from twin.pipeline.serve_ur_job import add_serve_ur_arguments

    add_serve_ur_arguments(s)
    s.set_defaults(func=_serve_ur, overwrite=False)
    g = sub.add_parser(
        "regress",
        help="run a regression suite of NBV cells against a baseline (exit 3 on a regression)",
    )
    g.add_argument("suite", help="suite TOML file, e.g. tests/regress/quick.toml")
    common(g)
    g.add_argument("--baseline", required=True, help="baseline JSON file")
    g.add_argument("--update", action="store_true", help="rewrite the baseline from this run")
    g.set_defaults(func=_regress)
    _add_neref(sub, common)
    b = sub.add_parser("bench", help="speed benchmarks, reported as ratios measured in one run")
    b.add_argument("what", choices=("render", "acquire", "env", "nbv", "neref"))
    b.add_argument(
        "scenario",
        nargs="?",
        default="scenarios/tomato.toml",
        help="scenario TOML file (render, acquire, env) or NeREF dataset folder (neref)",
    )
    common(b)
    b.add_argument(
        "--repeats", type=_repeats, default=5, help=f"timed repetitions, 1 to {MAX_REPEATS}"
    )
    b.add_argument(
        "--strategies",
        default=None,
        help="nbv: comma-separated strategies (twin.strategies, and oracle: the upper "
        "reference), or all (the default: every benchmark strategy and the oracle)",
    )
    b.add_argument(
        "--plants", default=None, help="nbv: comma-separated species, or all (the default)"
    )
    b.add_argument("--seeds", type=int, default=None, help="nbv: seeds 0 … N-1 per cell [5]")
    b.add_argument(
        "--budget", type=int, default=None, help="nbv: views per run after the starting view [20]"
    )
    b.add_argument(
        "--quick",
        action="store_true",
        help="nbv: the quick sweep (8 strategies, tomato, 2 seeds, 3 views) where the options "
        "above are not given",
    )
    b.add_argument(
        "--fidelity",
        default="sweep",
        choices=("full", "sweep"),
        help="nbv: full (as twin acquire), or sweep (colour/depth at half resolution, no MS "
        "camera: the RGB+MS coverage columns are NaN)",
    )
    b.add_argument(
        "--executor",
        default="local",
        choices=("local", "ray"),
        help="nbv: local processes (--workers), or a Ray cluster (pip install 'phenotwin[ray]')",
    )
    b.add_argument(
        "--ray-address",
        default=None,
        help="nbv: the Ray cluster to join (ray.init(address=...), e.g. auto); default: the "
        "running Ray session or a new single-node one with --workers CPUs",
    )
    b.add_argument(
        "--workers",
        type=int,
        default=2,
        help="nbv: local worker processes (CPUs of a new Ray cluster)",
    )
    b.add_argument(
        "--max-time-s",
        type=float,
        default=None,
        dest="max_time_s",
        help="neref: wall-clock budget per training run [s] (default: none, train to the "
        "early stop)",
    )
    b.set_defaults(func=_bench)
    return parser


def _add_train_policy(add: Callable[..., argparse.ArgumentParser]) -> None:
    """``twin train-policy SCENARIO --out DIR`` (issue 15): PPO on twin/PlantView-v0."""
    t = add(
        "train-policy",
        "train a view policy with PPO on twin/PlantView-v0 (checkpoint, metrics, curve)",
        _job(
            "twin.envs.ppo",
            "run_train_policy",
            total_steps="total_steps",
            n_steps="n_steps",
            seed="seed",
            max_time_s="max_time_s",
            eval_episodes="eval_episodes",
        ),
    )
    t.add_argument("--total-steps", type=int, default=4096, dest="total_steps", help="env steps")
    t.add_argument("--n-steps", type=int, default=256, dest="n_steps", help="steps per update")
    t.add_argument("--seed", type=int, default=0, help="torch and env seed")
    t.add_argument(
        "--max-time-s",
        type=float,
        default=None,
        dest="max_time_s",
        help="wall-clock budget [s]: stop after the update that passes it",
    )
    t.add_argument(
        "--eval-episodes",
        type=int,
        default=10,
        dest="eval_episodes",
        help="greedy evaluation episodes before and after training (and random views)",
    )


def _neref_eval(args: argparse.Namespace) -> dict[str, object]:
    from twin.pipeline.neref_dataset_job import neref_eval_job

    return dict(neref_eval_job(args.checkpoint, args.scenario, args.out))


def _add_neref(sub: Any, common: Callable[[argparse.ArgumentParser], None]) -> None:
    """``twin neref dataset|train|eval`` (issue 12): the positional dataset folder is stored
    as ``scenario`` so :func:`_job` passes it first."""
    n = sub.add_parser("neref", help="NeREF reference light field: datasets, training, evaluation")
    ns = n.add_subparsers(dest="neref_what", required=True, parser_class=_Parser)
    d = ns.add_parser(
        "dataset",
        help="reference acquisition on the twin, written as a NeREF "
        "dataset (Parquet + header + card)",
    )
    d.add_argument("scenario", help="scenario TOML file, e.g. scenarios/tomato.toml")
    common(d)
    d.add_argument(
        "--pixel-stride",
        type=_repeats,
        default=1,
        dest="pixel_stride",
        help="keep every k-th kept hemisphere pixel of a view (default 1: all)",
    )
    d.add_argument(
        "--normals",
        choices=("sphere-fit", "oracle"),
        default="sphere-fit",
        help="normals from a sphere fitted to the depth (default) or the "
        "configured sphere (ablation)",
    )
    d.add_argument(
        "--azimuth-step",
        type=float,
        default=None,
        dest="azimuth_step_deg",
        choices=(15.0, 30.0, 45.0, 90.0),
        help="azimuth step of the viewpoint grid [deg] (default the seed's 15)",
    )
    d.add_argument(
        "--oracle-ablation",
        action="store_true",
        dest="oracle_ablation",
        help="also write the same frames with oracle normals to DIR/oracle",
    )
    d.add_argument(
        "--no-arm-shadow",
        action="store_false",
        dest="arm_shadow",
        help="keep the hemisphere pixels the arm's predicted sun shadow covers (ablation; "
        "default: excluded and counted)",
    )
    d.add_argument(
        "--no-sun-safe",
        action="store_false",
        dest="sun_safe",
        help="let the tour use any IK configuration per view (ablation; default: those "
        "that shade the least of the sun-lit dome)",
    )
    d.set_defaults(
        func=_job(
            "twin.pipeline.neref_dataset_job",
            "run_neref_dataset",
            pixel_stride="pixel_stride",
            normals="normals",
            azimuth_step_deg="azimuth_step_deg",
            oracle_ablation="oracle_ablation",
            arm_shadow="arm_shadow",
            sun_safe="sun_safe",
        )
    )
    t = ns.add_parser("train", help="train a NeREF model on a dataset folder")
    t.add_argument("scenario", metavar="DATASET", help="NeREF dataset folder")
    common(t)
    t.add_argument(
        "--model",
        choices=("baseline", "sh"),
        default="sh",
        help="the seed's MLP (baseline) or the spherical-harmonics variant (sh, default)",
    )
    t.add_argument(
        "--max-epochs",
        type=_repeats,
        default=None,
        dest="max_epochs",
        help="epoch cap (default: the model's, with early stopping)",
    )
    t.add_argument(
        "--max-time-s",
        type=float,
        default=None,
        dest="max_time_s",
        help="wall-clock budget [s]: stop after the epoch that passes it",
    )
    t.set_defaults(
        func=_job(
            "twin.pipeline.neref_dataset_job",
            "neref_train_job",
            model="model",
            max_epochs="max_epochs",
            max_time_s="max_time_s",
        )
    )
    e = ns.add_parser("eval", help="R² and RMSE per split and a Figure S1-like figure")
    e.add_argument("checkpoint", help="checkpoint.pt written by twin neref train")
    e.add_argument("scenario", metavar="DATASET", help="NeREF dataset folder")
    common(e)
    e.set_defaults(func=_neref_eval)


def join_option_values(argv: Sequence[str]) -> list[str]:
    """``--pose -0.3,0,1,...`` → ``--pose=-0.3,0,1,...``: argparse takes a value starting with
    '-' for an option unless it is glued on with '='."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        arg = argv[i]
        if (
            arg in VALUE_OPTIONS
            and i + 1 < len(argv)
            and argv[i + 1].startswith("-")
            and not argv[i + 1].startswith("--")
        ):
            out.append(f"{arg}={argv[i + 1]}")
            i += 2
            continue
        out.append(arg)
        i += 1
    return out


def _error_log(command: str) -> Path:
    """Write the current exception's traceback to a new log file; returns its path."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    fd, name = tempfile.mkstemp(prefix=f"twin-{command.replace(' ', '-')}-{stamp}-", suffix=".log")
    with os.fdopen(fd, "w") as fh:
        fh.write(f"twin {command}: internal error\nargv: {sys.argv!r}\n\n")
        fh.write(traceback.format_exc())
    return Path(name)


def _caused_by_interrupt(exc: BaseException) -> bool:
    """Whether a KeyboardInterrupt lies in ``exc``'s cause/context chain (a C extension that
    was interrupted re-raises it as its own error, e.g. ``ImportError``)."""
    seen: set[int] = set()
    e: BaseException | None = exc
    while e is not None and id(e) not in seen:
        if isinstance(e, KeyboardInterrupt):
            return True
        seen.add(id(e))
        e = e.__cause__ or e.__context__
    return False


def _print_warning(prog: str, fallback: Callable[..., None]) -> Callable[..., None]:
    """``warnings.showwarning`` that prints a :class:`TwinWarning` as one line."""

    def show(
        message: Warning | str,
        category: type[Warning],
        filename: str,
        lineno: int,
        file: Any = None,
        line: str | None = None,
    ) -> None:
        if issubclass(category, TwinWarning):
            print(f"{prog}: warning: {_one_line(str(message))}", file=sys.stderr)
        else:
            fallback(message, category, filename, lineno, file, line)

    return show


def _report_failure(exc: BaseException, prog: str, command: str, inv: manifest.Invocation) -> int:
    """Print the one line of the failure contract, mark the runs, return the exit code."""
    if isinstance(exc, KeyboardInterrupt) or _caused_by_interrupt(exc):
        # a C extension interrupted by SIGINT re-raises it as its own error (ImportError)
        manifest.abandon_runs(inv, "interrupted", "interrupted (SIGINT)")
        print(f"{prog}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    if isinstance(exc, (TwinError, OSError)):
        message = _one_line(str(exc)) or type(exc).__name__
        manifest.abandon_runs(inv, "failed", message)
        print(f"{prog}: error: {message}", file=sys.stderr)
        return int(getattr(exc, "exit_code", EXIT_USAGE))
    log = _error_log(command)  # a bug: one line and the traceback in a log file
    message = _one_line(f"{type(exc).__name__}: {exc}")
    manifest.abandon_runs(inv, "failed", f"internal error: {message}", log)
    print(f"{prog}: internal error: {message[:300]} (traceback in {log})", file=sys.stderr)
    return EXIT_INTERNAL


def _honour_sigint() -> None:
    """SIGINT interrupts ``twin`` (exit 130) however it was started: a shell without job control
    starts a background command (``twin run ... &``) with SIGINT ignored, which Python keeps,
    so ``kill -INT`` would be lost and the job would run to its end."""
    import signal
    import threading

    if (
        threading.current_thread() is threading.main_thread()
        and signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    ):
        signal.signal(signal.SIGINT, signal.default_int_handler)


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``twin``; returns the exit code (module docstring)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    _honour_sigint()
    raw = list(sys.argv[1:] if argv is None else argv)
    try:
        args = build_parser().parse_args(join_option_values(raw))
    except SystemExit as exc:  # argparse: --help (0) or a one-line usage error (2)
        return int(exc.code or 0)
    except KeyboardInterrupt:
        print("twin: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    command = {
        "bench": lambda: f"bench {args.what}",
        "neref": lambda: f"neref {args.neref_what}",
    }.get(args.command, lambda: args.command)()
    prog = f"twin {command}"
    args.quiet_effective = bool(args.quiet) or not sys.stderr.isatty()
    arguments = {
        k: v for k, v in vars(args).items() if k not in ("func", "quiet_effective", "command")
    }
    with (
        warnings.catch_warnings(),
        manifest.invocation(command, arguments, overwrite=args.overwrite) as inv,
    ):
        warnings.simplefilter("always", TwinWarning)
        warnings.showwarning = _print_warning(prog, warnings.showwarning)
        try:
            metrics = args.func(args)
        except (KeyboardInterrupt, Exception) as exc:
            return _report_failure(exc, prog, command, inv)
    if args.out is None:  # serve-ur without --out writes nothing
        print(f"{prog}: done ({len(metrics)} metrics, none written: no --out)")
    else:
        print(f"{prog}: wrote {args.out}/metrics.json ({len(metrics)} metrics)")
    return EXIT_OK


if __name__ == "__main__":
    raise SystemExit(main())

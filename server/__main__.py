"""The ``touchteleop`` command: serve the console, run benchmarks and checks."""

from __future__ import annotations

import argparse
import logging
import sys

from .camera import cli as camera_cli
from .config import Config, load_config

# CLI flag -> config key, for the flags that are shorthands of config values.
SERVE_FLAGS = {
    "host": "server.host", "port": "server.port", "certfile": "server.certfile", "keyfile": "server.keyfile",
    "link_delay_ms": ("link.input_delay_ms", "link.output_delay_ms"),
    "link_jitter_ms": ("link.input_jitter_ms", "link.output_jitter_ms"),
    "link_loss": ("link.input_loss", "link.output_loss"),
    "link_rate_mbit": "link.output_rate_mbit",
    "inspector_port": "inspector.port",
    "robot": "robot.kind", "robot_ip": "robot.ip", "ft": "ft.url",
    "camera": "camera.source", "camera_calibration": "camera.calibration",
}


def _config(args: argparse.Namespace) -> Config:
    overrides = list(args.set or [])
    for flag, keys in SERVE_FLAGS.items():
        value = getattr(args, flag, None)
        if value is not None:
            overrides += [f"{k}={value}" for k in ((keys,) if isinstance(keys, str) else keys)]
    if getattr(args, "spectators", False):
        overrides.append("server.spectators_without_token=true")
    if getattr(args, "inspector_port", None) is not None:
        overrides.append("inspector.enabled=true")
    return load_config(args.config, overrides)


def cmd_serve(args: argparse.Namespace) -> int:
    import os

    import uvicorn

    from .web import create_app
    from .web.access import TOKEN_ENV, RedactTokens, make_token

    cfg = _config(args)
    token = args.token or cfg.server.token or os.environ.get(TOKEN_ENV) or make_token()
    cfg.server.token = token
    if bool(cfg.server.certfile) != bool(cfg.server.keyfile):
        raise ValueError("TLS needs both --certfile and --keyfile")
    runtime = inspector = None
    if cfg.inspector.enabled:
        from .inspector import start_for_console

        runtime, inspector = start_for_console(cfg)
    app = create_app(cfg, runtime)
    host = cfg.server.host
    shown = "127.0.0.1" if host in ("0.0.0.0", "::") else host
    scheme = "https" if cfg.server.certfile else "http"
    print(f"touchteleop console: {scheme}://{shown}:{cfg.server.port}/?token={token}", flush=True)
    for name in ("uvicorn.access", "uvicorn.error", "touchteleop"):
        logging.getLogger(name).addFilter(RedactTokens())
    try:
        uvicorn.run(
            app, host=host, port=cfg.server.port, log_level=args.log_level,
            ws_max_size=cfg.server.ws_max_bytes,
            ssl_certfile=cfg.server.certfile or None, ssl_keyfile=cfg.server.keyfile or None,
        )
    finally:
        if inspector is not None:
            inspector.stop()
    return 0


def cmd_inspect(args: argparse.Namespace) -> int:
    from .inspector import run_standalone

    return run_standalone(_config(args), attend=args.attend)


def cmd_bench_stream(args: argparse.Namespace) -> int:
    from .bench.stream import run

    return run(args)


def cmd_bench_calibration(args: argparse.Namespace) -> int:
    from .bench.calibration import run

    return run(args)


def cmd_bench_video(args: argparse.Namespace) -> int:
    from .bench.video import run

    return run(args)


def cmd_check_control(args: argparse.Namespace) -> int:
    from .check.control import run

    return run(args)


def cmd_check_task(args: argparse.Namespace) -> int:
    from .check.task import run

    return run(args, _config(args))


def cmd_bench_load(args: argparse.Namespace) -> int:
    from .bench.load import run

    return run(args)


def cmd_bench_loop(args: argparse.Namespace) -> int:
    from .bench.loop import run

    return run(args)


def cmd_bench_control(args: argparse.Namespace) -> int:
    if args.envelope:
        from .bench.envelope import run
    else:
        from .bench.control import run

    return run(args)


def cmd_bench_trust(args: argparse.Namespace) -> int:
    from .bench.trust import run

    return run(args)


def cmd_standin(args: argparse.Namespace) -> int:
    from .standin.main import run

    return run(args, _config(args))


def cmd_record_export(args: argparse.Namespace) -> int:
    from .record import export_csv

    written = export_csv(args.file, args.out)
    for topic, path in written.items():
        print(f"{topic:16s} -> {path}")
    return 0 if written else 1


def cmd_study_report(args: argparse.Namespace) -> int:
    from .study.report import run

    return run(args, _config(args))


def cmd_study_simulate(args: argparse.Namespace) -> int:
    from .study.simulate import run

    return run(args, _config(args))


def cmd_study_import(args: argparse.Namespace) -> int:
    from .study.signals import run

    return run(args, _config(args))


def cmd_calibrate(args: argparse.Namespace) -> int:
    from .camera import commands

    if args.calibrate == "board":
        return commands.run_board(args)
    if args.calibrate == "touch":
        return commands.run_touch(args)
    if args.calibrate == "verify":
        from .camera.verify import run_verify

        return run_verify(args, _config(args))
    run = {"intrinsics": commands.run_intrinsics, "extrinsics": commands.run_extrinsics}[args.calibrate]
    return run(args, _config(args))


def _robot_flags(serve: argparse.ArgumentParser) -> None:
    serve.add_argument("--robot", choices=["sim", "fr3", "panda"],
                       help="the arm: the embedded simulator (default), an FR3 (pylibfranka), a Panda (panda-py)")
    serve.add_argument("--robot-ip", help="the arm's address (fr3, panda)")
    serve.add_argument("--ft", metavar="URL", help="the wrist F/T sensor: netft://HOST[:PORT] or franka://")


def _hardware_commands(sub, bench_sub, common) -> None:
    """``bench loop`` and ``standin``: the real-arm path's benchmark and its stand-in."""
    loop = bench_sub.add_parser("loop", help="the 1 kHz loop's period p50/p99/max and late periods, idle and "
                                "with 20 spectators")
    common(loop)
    loop.add_argument("--seconds", type=float, default=6.0, help="measurement time per phase")
    loop.add_argument("--json", action="store_true", help="print one JSON object on the last line")
    loop.set_defaults(func=cmd_bench_loop)
    standin = sub.add_parser("standin", help="the hardware stand-in: a MuJoCo FR3 on the libfranka protocol and a "
                             "Net F/T on RDT, on this machine")
    common(standin)
    from .standin.main import add_arguments as standin_arguments

    standin_arguments(standin)
    standin.set_defaults(func=cmd_standin)


def _bench_commands(bench_sub, common) -> None:
    """The benchmarks that need no hardware: stream, video, load, control, trust, calibration."""
    stream = bench_sub.add_parser("stream", help="render/encode/stream throughput and latency")
    common(stream)
    stream.add_argument("--seconds", type=float, default=6.0, help="measurement time per case")
    stream.add_argument("--json", action="store_true", help="print one JSON object on the last line")
    stream.set_defaults(func=cmd_bench_stream)
    video = bench_sub.add_parser("video", help="encode cost, bytes and pipe cost per codec on rendered frames")
    common(video)
    video.add_argument("--json", action="store_true", help="print one JSON object on the last line")
    video.set_defaults(func=cmd_bench_video)
    load = bench_sub.add_parser("load", help="one operator and 1/5/20 spectators: fps, rtf, latency, CPU, memory")
    common(load)
    load.add_argument("--seconds", type=float, default=6.0, help="measurement time per case")
    load.add_argument("--json", action="store_true", help="print one JSON object on the last line")
    load.add_argument("--codec", choices=["h264", "jpeg"], default="h264", help="every client's video codec")
    load.set_defaults(func=cmd_bench_load)
    control = bench_sub.add_parser("control", help="force-control matrix with two baselines, against ground truth")
    common(control)
    control.add_argument("--quick", action="store_true", help="a small subset of the matrix")
    control.add_argument("--jobs", type=int, default=2, help="parallel episode processes (default 2)")
    control.add_argument("--markdown", action="store_true", help="also print the tables as Markdown")
    control.add_argument("--doc", metavar="FILE",
                         help="write the run's summary and tables as a Markdown document (docs/control.md)")
    control.add_argument("--envelope", action="store_true",
                         help="map where the controller holds (stiffness x delay, speed, curvature, incline) instead")
    control.add_argument("--out", default=".", metavar="DIR", help="--envelope: where the PNG map goes (default .)")
    control.add_argument("--json", action="store_true", help="print one JSON object on the last line")
    control.set_defaults(func=cmd_bench_control)
    trust = bench_sub.add_parser("trust", help="the trust model's posterior: emcee, and NumPyro / PyMC if installed")
    trust.add_argument("--participants", type=int, default=20, help="synthetic participants (default 20)")
    trust.add_argument("--seed", type=int, default=1, help="seed of the synthetic data")
    trust.add_argument("--json", action="store_true", help="print one JSON object on the last line")
    trust.set_defaults(func=cmd_bench_trust)
    calib = bench_sub.add_parser("calibration", help="camera calibration on exact synthetic views, against the truth")
    common(calib)
    camera_cli.add_bench_arguments(calib)
    calib.set_defaults(func=cmd_bench_calibration)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="touchteleop", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    def common(p: argparse.ArgumentParser) -> None:
        p.add_argument("--config", help="JSON or TOML config file")
        p.add_argument("--set", action="append", metavar="KEY=VALUE",
                       help="override a config value, e.g. camera.width=960 (repeatable)")

    serve = sub.add_parser("serve", help="serve the console on the embedded simulator")
    common(serve)
    serve.add_argument("--host", help="bind address (default 127.0.0.1)")
    serve.add_argument("--port", type=int, help="port (default 8000)")
    serve.add_argument("--token", help="access token (else $TOUCHTELEOP_TOKEN, else a random one)")
    serve.add_argument("--spectators", action="store_true", help="let clients without the token watch read-only")
    serve.add_argument("--certfile", help="TLS certificate (PEM) to serve https/wss")
    serve.add_argument("--keyfile", help="TLS private key (PEM)")
    serve.add_argument("--link-delay-ms", type=float, help="simulated one-way delay, both directions")
    serve.add_argument("--link-jitter-ms", type=float, help="simulated jitter (uniform +-), both directions")
    serve.add_argument("--link-loss", type=float, help="simulated loss probability, both directions")
    _robot_flags(serve)
    camera_cli.add_serve_arguments(serve)
    serve.add_argument("--link-rate-mbit", type=float,
                       help="simulated bandwidth cap on each client's frames, with a queue (link.output_queue_bytes)")
    serve.add_argument("--log-level", default="info", choices=["critical", "error", "warning", "info", "debug"])
    serve.add_argument("--inspector-port", type=int, metavar="PORT",
                       help="also start the 3D inspector on this loopback port (0 = any free port)")
    serve.set_defaults(func=cmd_serve)

    inspect = sub.add_parser("inspect", help="the 3D inspector alone (no web console), the arm's loop in its "
                             "own process")
    common(inspect)
    inspect.add_argument("--port", dest="inspector_port", type=int, help="loopback port (default 8001)")
    inspect.add_argument("--attend", action="store_true",
                         help="count as a present operator: the robot approaches and presses the surface")
    inspect.set_defaults(func=cmd_inspect)

    bench = sub.add_parser("bench", help="benchmarks that print measured figures")
    bench_sub = bench.add_subparsers(dest="bench", required=True)
    _bench_commands(bench_sub, common)

    check = sub.add_parser("check", help="headless checks that print measured figures")
    check_sub = check.add_subparsers(dest="check", required=True)
    from .check.control import add_arguments as check_control_arguments

    check_control = check_sub.add_parser(
        "control", help="one force-control episode on a surface (approach, ramp, hold, sweep), ground truth")
    common(check_control)
    check_control_arguments(check_control)
    check_control.set_defaults(func=cmd_check_control)
    from .check.task import add_arguments as check_task_arguments

    check_task = check_sub.add_parser("task", help="one headless trial of a task in a condition, scored")
    common(check_task)
    check_task_arguments(check_task)
    check_task.set_defaults(func=cmd_check_task)

    study = sub.add_parser("study", help="user study: demo data and the paper's analysis")
    study_sub = study.add_subparsers(dest="study", required=True)
    from .study.cli import add_import_arguments, add_report_arguments, add_simulate_arguments

    study_report = study_sub.add_parser("report", help="statistics, plots and a Markdown report of a study DB")
    common(study_report)
    add_report_arguments(study_report)
    study_report.set_defaults(func=cmd_study_report)
    study_simulate = study_sub.add_parser("simulate", help="fill a study DB with scripted (or --fast sampled) runs")
    common(study_simulate)
    add_simulate_arguments(study_simulate)
    study_simulate.set_defaults(func=cmd_study_simulate)
    study_import = study_sub.add_parser("import", help="import physiological features (CSV) into a study DB")
    common(study_import)
    add_import_arguments(study_import)
    study_import.set_defaults(func=cmd_study_import)

    _hardware_commands(sub, bench_sub, common)
    camera_cli.add_calibrate_commands(sub, common, cmd_calibrate)

    record = sub.add_parser("record", help="MCAP recordings of trials and sessions")
    record_sub = record.add_subparsers(dest="record", required=True)
    export = record_sub.add_parser("export", help="one CSV per series channel (time_s, then the fields)")
    export.add_argument("file", help="a .mcap recording (also one cut short by a crash)")
    export.add_argument("--out", help="directory for the CSV files (default: next to the recording)")
    export.set_defaults(func=cmd_record_export)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    try:
        return int(args.func(args) or 0)
    except ValueError as exc:  # bad config or arguments: a clear message, no traceback
        print(f"touchteleop: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

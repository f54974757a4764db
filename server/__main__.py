"""The ``touchteleop`` command: serve the console, run benchmarks and checks."""

from __future__ import annotations

import argparse
import logging
import sys


from .config import Config, load_config

WS_MAX_BYTES = 64 * 1024  # larger WebSocket messages close that connection (code 1009)


def _config(args: argparse.Namespace) -> Config:
    overrides = list(args.set or [])
    if getattr(args, "host", None) is not None:
        overrides.append(f"server.host={args.host}")
    if getattr(args, "port", None) is not None:
        overrides.append(f"server.port={args.port}")
    return load_config(args.config, overrides)


def cmd_serve(args: argparse.Namespace) -> int:
    import uvicorn

    from .app import create_app

    cfg = _config(args)
    app = create_app(cfg)
    host = cfg.server.host
    shown = "127.0.0.1" if host in ("0.0.0.0", "::") else host
    print(f"touchteleop console: http://{shown}:{cfg.server.port}/", flush=True)
    uvicorn.run(app, host=host, port=cfg.server.port, log_level=args.log_level, ws_max_size=WS_MAX_BYTES)
    return 0


def cmd_bench_stream(args: argparse.Namespace) -> int:
    from .bench.stream import run

    return run(args)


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
    serve.add_argument("--log-level", default="info", choices=["critical", "error", "warning", "info", "debug"])
    serve.set_defaults(func=cmd_serve)

    bench = sub.add_parser("bench", help="benchmarks that print measured figures")
    bench_sub = bench.add_subparsers(dest="bench", required=True)
    stream = bench_sub.add_parser("stream", help="render/encode/stream throughput and latency")
    common(stream)
    stream.add_argument("--seconds", type=float, default=6.0, help="measurement time per case")
    stream.add_argument("--json", action="store_true", help="print one JSON object on the last line")
    stream.set_defaults(func=cmd_bench_stream)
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

"""Arguments of the ``touchteleop study`` commands (light: the analysis libraries load only when one runs)."""

from __future__ import annotations

import argparse


def add_report_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("db", help="study database (SQLite)")
    p.add_argument("--out", default="study_report", help="output directory (default study_report)")


def add_simulate_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--participants", type=int, help="how many (default study.simulate.participants)")
    p.add_argument("--db", help="database file (default study.db)")
    p.add_argument("--seed", type=int, help="seed of the synthetic draws (default study.simulate.seed)")
    p.add_argument(
        "--fast",
        action="store_true",
        help="draw trial metrics from the calibrated model instead of running trials (flagged synthetic)",
    )


def add_import_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("db", help="study database (SQLite)")
    p.add_argument("csv", help="features CSV: participant, condition, time, then one column per feature")

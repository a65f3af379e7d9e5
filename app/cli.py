"""The `vs25` command: list the built-in scenarios, run one headless (the run contract)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from app import sweep as sweep_cli
from app.carriers import make_carrier
from vs25.control import LAWS
from vs25.presets import PRESETS, load_scenario
from vs25.scenario import Scenario
from vs25.simulation import RunResult, Simulation


def _parse_set(items: list[str]) -> dict:
    """--set key=value pairs; values are JSON when they parse as JSON, else strings."""
    out = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not key:
            raise ValueError(f"--set takes key=value, got {item!r}.")
        try:
            out[key] = json.loads(raw)
        except json.JSONDecodeError:
            out[key] = raw
    return out


def run_scenario(scenario: Scenario) -> RunResult:
    """Run to the end on the scenario's carrier."""
    return Simulation(scenario, make_carrier(scenario)).run()


def failed_start(scenario: Scenario, status: str, message: str) -> dict:
    """The run contract's JSON for a run that ended before its first image."""
    return {
        "scenario": scenario.to_dict(),
        "result": {
            "status": status,
            "iterations": 0,
            "final_max_error_px": None,
            "message": message,
        },
        "first_estimate": None,
        "log": {
            key: []
            for key in (
                "pose",
                "v",
                "omega",
                "thetau_deg",
                "r",
                "ref_error_px",
                "max_error_px",
                "points_px",
            )
        },
    }


def _write(path: Path, data: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data), encoding="utf-8")


class _OneLineParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line (exit 2), like every other error here."""

    def error(self, message: str) -> None:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _build_parser() -> argparse.ArgumentParser:
    parser = _OneLineParser(
        prog="vs25", description="2½-D visual servoing (Malis, Chaumette & Boudet 1998), headless."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("scenarios", help="list the built-in scenarios, one a line")
    run = sub.add_parser("run", help="run a scenario and write its JSON log")
    run.add_argument("--scenario", required=True, help="a built-in name or a .json/.toml file")
    run.add_argument("--law", choices=LAWS, help="control law (default: the scenario's)")
    run.add_argument("--robot", help="carry the camera on this arm (e.g. panda, ur5)")
    run.add_argument("--out", type=Path, help="where to write run.json")
    run.add_argument("--figures", type=Path, metavar="DIR", help="write JSON, CSV, PNG figures")
    run.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario key, e.g. --set gain=0.5 --set camera.fx=700",
    )
    sweep_cli.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = _build_parser().parse_args(argv)
    if args.command == "scenarios":
        for name in PRESETS:
            print(name)
        return 0
    if args.command == "sweep":
        return sweep_cli.run(args)
    try:
        overrides = _parse_set(args.set)
        if args.law:
            overrides["law"] = args.law
        if args.robot:
            overrides["robot"] = args.robot
        scenario = load_scenario(args.scenario, overrides)
        try:
            result = run_scenario(scenario)
        except ValueError as exc:
            # A run that cannot start (e.g. status `unreachable`) still leaves its record.
            status = getattr(exc, "status", None)
            if status is not None and args.out is not None:
                _write(args.out, failed_start(scenario, status, str(exc)))
            raise
        if args.out is not None:
            _write(args.out, result.to_json_dict())
        if args.figures is not None:
            from app.figures import write_figures, write_run_files

            write_run_files(result.to_json_dict(), args.figures)
            write_figures(result.to_json_dict(), args.figures)
    except (ValueError, OSError) as exc:
        status = getattr(exc, "status", None)
        prefix = f"{status}: " if status else ""
        print(f"vs25: error: {prefix}{exc}", file=sys.stderr)
        return 2
    print(result.summary())
    return 0


if __name__ == "__main__":
    sys.exit(main())

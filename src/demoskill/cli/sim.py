"""``demoskill sim collect pick-place``: scripted demonstrations in the MuJoCo simulation."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import TYPE_CHECKING

from demoskill.exceptions import KinematicsError, OutputError, SimulationError

if TYPE_CHECKING:
    from demoskill.sim.pickplace import PickPlaceConfig

TASKS = ("pick-place",)


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("sim", help="simulated robot: collect scripted demonstrations")
    commands = parser.add_subparsers(dest="sim_command", metavar="SIM_COMMAND")
    collect = commands.add_parser(
        "collect",
        help="record scripted demonstrations of a task",
        description="Run the scripted demonstrator (the paper's hand-coded controllers) in "
        "each configuration, with physics, and save one 8-D demonstration (x y z qx qy qz qw "
        "gripper, 10 Hz, smoothed) per configuration, plus configs.json.",
    )
    collect.add_argument("task", choices=TASKS)
    collect.add_argument(
        "--configs",
        default="demo",
        help="'demo' (the 5 demonstration configurations), 'novel' (the 5 test ones), "
        "'random:N' (N random ones, see --seed) or a JSON file of configurations",
    )
    collect.add_argument("--out", required=True, type=Path, help="output folder")
    collect.add_argument("--seed", type=int, default=0, help="seed for random:N (default 0)")
    collect.add_argument(
        "--format",
        default="npz",
        choices=("npz", "json"),
        help="npz, or json (a manifest beside a CSV); both keep joints, scene and metadata",
    )
    collect.add_argument("--quiet", action="store_true", help="no progress display")
    collect.set_defaults(func=_collect)
    parser.set_defaults(func=lambda args: parser.print_help() or 1)


def configurations_from_option(option: str, seed: int) -> list[PickPlaceConfig]:
    """The configurations named by ``--configs``."""
    from demoskill.sim import pickplace

    if option == "demo":
        return pickplace.demonstration_configurations()
    if option == "novel":
        return pickplace.novel_configurations()
    if option.startswith("random:"):
        try:
            n = int(option.split(":", 1)[1])
        except ValueError:
            raise SimulationError(
                f"--configs {option!r}: expected random:N with an integer N"
            ) from None
        return pickplace.random_configurations(n, seed=seed)
    path = Path(option)
    if not path.is_file():
        raise SimulationError(
            f"--configs {option!r} is neither demo, novel, random:N nor an existing JSON file"
        )
    return pickplace.load_configurations(path)


def _save(demo, path: Path) -> None:
    try:
        from demoskill.io import save_demonstration
    except ImportError:  # pragma: no cover - io is part of the package
        raise SimulationError("demoskill.io is unavailable") from None
    save_demonstration(demo, path)


def _collect(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from demoskill._atomic import write_text_atomic
    from demoskill.cli._common import show_progress
    from demoskill.sim import pickplace

    configs = configurations_from_option(args.configs, args.seed)
    if not configs:
        raise SimulationError(f"--configs {args.configs!r}: no configurations to record")
    try:
        args.out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"--out {args.out}: cannot create the folder ({exc.strerror})") from None
    pickplace.save_configurations(configs, args.out / "configs.json")
    summary = []
    for i, config in enumerate(
        tqdm(configs, desc="demonstrations", disable=not show_progress(args))
    ):
        try:
            recording = pickplace.record_demonstration(config)
        except KinematicsError as exc:
            raise SimulationError(
                f"configuration {config.name or i + 1!r} (red {config.red}, green "
                f"{config.green}): the arm cannot follow the demonstrator's path: {exc}"
            ) from None
        demo = pickplace.demonstration_from_recording(recording)
        name = config.name or f"config{i + 1}"
        path = args.out / f"{name}.{args.format}"
        _save(demo.replace(name=name), path)
        summary.append(
            {
                "name": name,
                "file": path.name,
                "steps": demo.n_steps,
                "duration_s": demo.duration,
                "phase_boundaries": list(demo.metadata["phase_boundaries"]),
                "wall_time_s": sum(recording.timings.values()),
            }
        )
    write_text_atomic(args.out / "summary.json", json.dumps(summary, indent=2) + "\n")
    if not args.quiet:
        print(f"wrote {len(summary)} demonstrations and configs.json to {args.out}")
    return 0

"""``demoskill sim collect TASK``: scripted demonstrations recorded in the MuJoCo simulation."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from demoskill.exceptions import OutputError, SimulationError
from demoskill.sim.tasks import TASKS


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("sim", help="simulated robot: collect scripted demonstrations")
    commands = parser.add_subparsers(dest="sim_command", metavar="SIM_COMMAND")
    collect = commands.add_parser(
        "collect",
        help="record scripted demonstrations of a task",
        description="Run the scripted demonstrator (the paper's hand-coded controllers) in "
        "each configuration, with physics, and save one raw recording per configuration, as a "
        "robot records it: x y z qx qy qz qw gripper at the 100 Hz control rate, the joint "
        "angles, the scene at the start and the true phases; plus configs.json. "
        "`demoskill learn` preprocesses them.",
    )
    collect.add_argument("task", choices=tuple(TASKS))
    collect.add_argument(
        "--configs",
        default="demo",
        help="'demo' (the task's demonstration configurations), 'novel' (its fixed test ones), "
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


def configurations_from_option(task: Any, option: str, seed: int) -> list[Any]:
    """The configurations of ``task`` named by ``--configs``."""
    if option == "demo":
        return task.demonstration_configurations()
    if option == "novel":
        return task.novel_configurations()
    if option.startswith("random:"):
        try:
            n = int(option.split(":", 1)[1])
        except ValueError:
            raise SimulationError(
                f"--configs {option!r}: expected random:N with an integer N"
            ) from None
        return task.random_configurations(n, seed=seed)
    path = Path(option)
    if not path.is_file():
        raise SimulationError(
            f"--configs {option!r} is neither demo, novel, random:N nor an existing JSON file"
        )
    return task.load_configurations(path)


def _collect(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from demoskill._atomic import write_text_atomic
    from demoskill.cli._common import show_progress
    from demoskill.io import save_demonstration
    from demoskill.sim.tasks import get_task

    task = get_task(args.task)
    configs = configurations_from_option(task, args.configs, args.seed)
    if not configs:
        raise SimulationError(f"--configs {args.configs!r}: no configurations to record")
    try:
        args.out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"--out {args.out}: cannot create the folder ({exc.strerror})") from None
    task.save_configurations(configs, args.out / "configs.json")
    summary = []
    for i, config in enumerate(
        tqdm(configs, desc="demonstrations", disable=not show_progress(args))
    ):
        recording = task.record_demonstration(config)
        name = config.name or f"config{i + 1}"
        demo = task.demonstration(recording).replace(name=name)
        path = args.out / f"{name}.{args.format}"
        save_demonstration(demo, path)
        summary.append(
            {
                "name": name,
                "file": path.name,
                "steps": demo.n_steps,
                "rate_hz": round(demo.rate, 3),
                "duration_s": demo.duration,
                "phases": demo.metadata["phases"],
                "wall_time_s": sum(recording.timings.values()),
            }
        )
    write_text_atomic(args.out / "summary.json", json.dumps(summary, indent=2) + "\n")
    if not args.quiet:
        print(f"wrote {len(summary)} demonstrations and configs.json to {args.out}")
    return 0

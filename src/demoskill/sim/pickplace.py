"""Experiment 1 of Niekum et al. (2012) as a simulated task: put the red block on the green one.

The scene: a small red cube (4 cm) and a larger green one (7 cm) on the table, both free bodies
moved only by physics. The demonstrator plays the paper's hand-coded controllers: reach above
the red block, descend, grasp, lift, return home, move over the green block, descend, release,
lift, return home, as one continuous motion. Success: the red block rests on the green block's
top face, inside its footprint, for the hold time after the arm is home.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np

from demoskill._random import SeedLike, as_generator
from demoskill.sim.blocks import HOME_TOLERANCE, Block, home, home_error, pick, put_down, resting_on
from demoskill.sim.task import (
    Check,
    Configuration,
    Move,
    Run,
    SimTask,
    random_count,
    sample_separated,
)

RED = Block("red_block", 0.04, 0.05, ".85 .1 .1 1")
GREEN = Block("green_block", 0.07, 0.3, ".1 .7 .2 1")
#: The table region (x, y ranges, metres) the blocks are placed in.
TABLE_REGION = ((0.35, 0.65), (-0.25, 0.25))
#: Smallest distance between the block centres in generated configurations, metres.
MIN_SEPARATION = 0.15

#: The task's steps: pick up the red block, return home, place it on the green block, return
#: home. The true task boundaries a segmentation should recover are where these change.
STEPS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("pick_red", ("reach_red", "descend_red", "grasp", "lift_red")),
    ("home", ("home_1",)),
    ("place_green", ("reach_green", "descend_green", "release", "lift_green")),
    ("home", ("home_2",)),
)


class PickPlace(SimTask):
    """Put the red block on the green block (see the module docstring)."""

    name = "pick-place"
    layout: ClassVar[dict[str, int]] = {RED.name: 2, GREEN.name: 2}
    perceived = (RED.name, GREEN.name)
    cameras = ("front", "side", "top")
    steps = STEPS

    def objects_xml(self) -> str:
        return RED.xml() + GREEN.xml()

    def cameras_xml(self) -> str:
        return """
    <camera name="front" pos="1.75 0 1.05" xyaxes="0 1 0 -0.5 0 0.87" fovy="50"/>
    <camera name="side" pos="0.4 -1.5 0.9" xyaxes="1 0 0 0 0.5 0.87" fovy="50"/>
    <camera name="top" pos="0.5 0 1.4" xyaxes="0 -1 0 1 0 0" fovy="45"/>"""

    def place(self, data: Any, config: Configuration) -> None:
        bodies = self.free_bodies()
        for block in (RED, GREEN):
            block.place(data, bodies[block.name], config[block.name])

    def moves(self, config: Configuration) -> list[Move]:
        return [
            *pick(RED, "red"),
            home("home_1", 1.0),
            *put_down(GREEN.name, (GREEN.size + RED.size) / 2, "green"),
            home("home_2", 0.0),
        ]

    def check(self, run: Run) -> Check:
        """The red block on the green block's top face for the hold window
        (:func:`~demoskill.sim.blocks.resting_on`), the arm home when the commands end."""
        failure, offset, drift = resting_on(run, RED, GREEN)
        error = home_error(run)
        if failure is None and error > HOME_TOLERANCE:
            failure = f"arm ended {error * 1e3:.0f} mm from home"
        details = {"offset": offset.tolist(), "drift": drift, "home_error": error}
        return Check(failure is None, failure or "ok", details)

    # -- configurations ----------------------------------------------------------------------
    def layout_configuration(
        self, red: Sequence[float], green: Sequence[float], speed: float = 1.0, name: str = ""
    ) -> Configuration:
        """The configuration with the red and green block centres at ``red`` and ``green``."""
        return self.configuration({RED.name: red, GREEN.name: green}, speed, name)

    def demonstration_configurations(self) -> list[Configuration]:
        """The paper's protocol: 5 demonstration configurations, the 5th the 1st at 1.5× speed.

        The red block is always to the robot's left of the green one (larger y), at varying
        places: an AR skill is a direction of motion, so reaching left and reaching right are
        two skills and a demonstration set that mixes them shares fewer skills across
        demonstrations (docs/segmentation.md measures both). The novel scenes, fixed and
        random, have no such restriction.
        """
        layouts = [
            ((0.45, 0.15), (0.55, -0.12)),
            ((0.60, 0.05), (0.42, -0.15)),
            ((0.40, 0.20), (0.60, -0.05)),
            ((0.55, 0.10), (0.45, -0.20)),
        ]
        configs = [
            self.layout_configuration(r, g, 1.0, f"demo{i + 1}") for i, (r, g) in enumerate(layouts)
        ]
        return [*configs, self.layout_configuration(*layouts[0], 1.5, "demo5")]

    def novel_configurations(self) -> list[Configuration]:
        """The 5 fixed novel test configurations (none equal to a demonstration's)."""
        layouts = [
            ((0.50, 0.05), (0.62, -0.18)),
            ((0.38, 0.18), (0.52, -0.02)),
            ((0.62, 0.05), (0.40, -0.15)),
            ((0.45, -0.20), (0.58, 0.18)),
            ((0.55, -0.02), (0.40, 0.20)),
        ]
        return [
            self.layout_configuration(r, g, 1.0, f"novel{i + 1}")
            for i, (r, g) in enumerate(layouts)
        ]

    def random_configurations(
        self, n: int, seed: SeedLike = None, red_left_of_green: bool = False
    ) -> list[Configuration]:
        """``n`` random configurations: both block centres uniform over :data:`TABLE_REGION`
        (0.35–0.65 m ahead of the base, ±0.25 m to the side, all reachable with the hand
        pointing down), at least :data:`MIN_SEPARATION` apart (rejection sampling) and, with
        ``red_left_of_green``, the red centre at the larger y (the arrangement of
        :meth:`demonstration_configurations`). Speed 1; the same seed, the same draws."""
        rng = as_generator(seed)

        def left(draw: dict[str, np.ndarray]) -> bool:
            return not red_left_of_green or draw[RED.name][1] > draw[GREEN.name][1]

        names = (RED.name, GREEN.name)
        return [
            self.configuration(
                sample_separated(rng, names, TABLE_REGION, MIN_SEPARATION, left),
                name=f"random{i + 1}",
            )
            for i in range(random_count(n))
        ]

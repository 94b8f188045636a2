"""Stacking three blocks as a simulated task: red on green, then blue on red.

The scene: a red (4 cm) and a blue (4 cm) cube and a larger green one (7 cm) on the table, free
bodies moved only by physics. The demonstrator picks the red block up, returns home, puts it on
the green block, returns home, picks the blue block up, returns home and puts it on the red one,
and returns home. Success: the red block rests on the green one's top face and the blue block
on the red one's, inside their footprints, for the hold time after the arm is home.

Every arrangement comes from one stated distribution (:meth:`Stack.random_configurations`),
the demonstrations' too: unlike Experiment 1's, they are not restricted to one arrangement of
the blocks.
"""

from __future__ import annotations

from typing import Any, ClassVar

from demoskill._random import SeedLike, as_generator
from demoskill.sim.blocks import (
    HOME_TOLERANCE,
    Block,
    home,
    home_error,
    pick,
    put_down,
    resting_on,
)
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
BLUE = Block("blue_block", 0.04, 0.05, ".15 .3 .9 1")
BLOCKS = (RED, GREEN, BLUE)
#: The table region (x, y ranges, metres) the blocks are placed in.
TABLE_REGION = ((0.35, 0.65), (-0.25, 0.25))
#: Smallest distance between any two block centres, metres.
MIN_SEPARATION = 0.15
#: The task's steps, each a run of the demonstrator's phases.
STEPS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("pick_red", ("reach_red", "descend_red", "grasp_red", "lift_red")),
    ("home", ("home_1",)),
    ("place_red", ("reach_on_green", "descend_on_green", "release_red", "lift_on_green")),
    ("home", ("home_2",)),
    ("pick_blue", ("reach_blue", "descend_blue", "grasp_blue", "lift_blue")),
    ("home", ("home_3",)),
    ("place_blue", ("reach_on_red", "descend_on_red", "release_blue", "lift_on_red")),
    ("home", ("home_4",)),
)
#: The arrangements of the fixed novel scenes: red, green, blue centres (x, y), metres.
NOVEL_LAYOUTS = (
    ((0.45, 0.15), (0.55, -0.10), (0.60, 0.12)),
    ((0.60, -0.15), (0.40, 0.05), (0.50, 0.20)),
    ((0.38, -0.05), (0.58, 0.15), (0.55, -0.15)),
    ((0.55, 0.00), (0.40, -0.18), (0.40, 0.18)),
    ((0.62, 0.20), (0.50, -0.02), (0.37, -0.20)),
)
#: Seed of the default demonstration arrangements (:meth:`Stack.demonstration_configurations`).
DEMONSTRATION_SEED = 2012


class Stack(SimTask):
    """Stack the red block on the green one, then the blue block on the red one."""

    name = "stack"
    layout: ClassVar[dict[str, int]] = {b.name: 2 for b in BLOCKS}
    perceived = tuple(b.name for b in BLOCKS)
    cameras = ("front", "top")
    steps = STEPS

    def objects_xml(self) -> str:
        return "".join(b.xml() for b in BLOCKS)

    def cameras_xml(self) -> str:
        return """
    <camera name="front" pos="1.75 0 1.05" xyaxes="0 1 0 -0.5 0 0.87" fovy="50"/>
    <camera name="top" pos="0.5 0 1.4" xyaxes="0 -1 0 1 0 0" fovy="45"/>"""

    def place(self, data: Any, config: Configuration) -> None:
        bodies = self.free_bodies()
        for block in BLOCKS:
            block.place(data, bodies[block.name], config[block.name])

    def moves(self, config: Configuration) -> list[Move]:
        """Both placements in the green block's frame: where the red block ends up is fixed
        relative to it, and so is the blue block's place on top of the red one."""
        on_green = (GREEN.size + RED.size) / 2
        on_red = GREEN.size / 2 + RED.size + BLUE.size / 2
        return [
            *pick(RED, "red", grasp="grasp_red"),
            home("home_1", 1.0),
            *put_down(GREEN.name, on_green, "on_green", release="release_red"),
            home("home_2", 0.0),
            *pick(BLUE, "blue", grasp="grasp_blue"),
            home("home_3", 1.0),
            *put_down(GREEN.name, on_red, "on_red", release="release_blue"),
            home("home_4", 0.0),
        ]

    def check(self, run: Run) -> Check:
        """Red on green and blue on red for the hold window, the arm home at the end."""
        red_failure, red_offset, red_drift = resting_on(run, RED, GREEN)
        blue_failure, blue_offset, blue_drift = resting_on(run, BLUE, RED)
        error = home_error(run)
        failure = red_failure or blue_failure
        if failure is None and error > HOME_TOLERANCE:
            failure = f"arm ended {error * 1e3:.0f} mm from home"
        details = {
            "red_offset": red_offset.tolist(),
            "blue_offset": blue_offset.tolist(),
            "drift": max(red_drift, blue_drift),
            "home_error": error,
        }
        return Check(failure is None, failure or "ok", details)

    # -- configurations ----------------------------------------------------------------------
    def demonstration_configurations(self, seed: SeedLike = DEMONSTRATION_SEED) -> list:
        """5 demonstration arrangements drawn from :meth:`random_configurations` (named
        ``demo1``...``demo5``), speed 1."""
        configs = self.random_configurations(5, seed)
        return [
            self.configuration(c.placements, 1.0, f"demo{i + 1}") for i, c in enumerate(configs)
        ]

    def novel_configurations(self) -> list[Configuration]:
        """The 5 fixed novel arrangements (:data:`NOVEL_LAYOUTS`)."""
        return [
            self.configuration(dict(zip(self.layout, layout, strict=True)), name=f"novel{i + 1}")
            for i, layout in enumerate(NOVEL_LAYOUTS)
        ]

    def random_configurations(self, n: int, seed: SeedLike = None) -> list[Configuration]:
        """``n`` arrangements: the three centres independent and uniform on
        :data:`TABLE_REGION`, every two at least :data:`MIN_SEPARATION` apart (rejection
        sampling). Speed 1; the same seed, the same arrangements."""
        rng = as_generator(seed)
        return [
            self.configuration(
                sample_separated(rng, self.layout, TABLE_REGION, MIN_SEPARATION),
                name=f"random{i + 1}",
            )
            for i in range(random_count(n))
        ]

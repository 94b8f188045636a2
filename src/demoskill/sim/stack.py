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

from demoskill._random import SeedLike
from demoskill.sim.blocks import BLUE, GREEN, RED, BlockTask, home, pick, put_down, stacked
from demoskill.sim.task import Check, Configuration, Move, Run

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


class Stack(BlockTask):
    """Stack the red block on the green one, then the blue block on the red one."""

    name = "stack"
    blocks = (RED, GREEN, BLUE)
    steps = STEPS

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
        """Red on green and blue on red for the hold window, the arm home at the end
        (:func:`~demoskill.sim.blocks.stacked`)."""
        return stacked(run, [(RED, GREEN), (BLUE, RED)])

    def demonstration_configurations(self, seed: SeedLike = DEMONSTRATION_SEED) -> list:
        """5 demonstration arrangements drawn from :meth:`random_configurations` (named
        ``demo1``...``demo5``), speed 1."""
        configs = self.random_configurations(5, seed)
        return [
            self.configuration(c.placements, 1.0, f"demo{i + 1}") for i, c in enumerate(configs)
        ]

    def novel_configurations(self) -> list[Configuration]:
        return [self.arrangement(c, f"novel{i + 1}") for i, c in enumerate(NOVEL_LAYOUTS)]

"""Experiment 1 of Niekum et al. (2012) as a simulated task: put the red block on the green one.

The scene: a small red cube (4 cm) and a larger green one (7 cm) on the table, both free bodies
moved only by physics. The demonstrator plays the paper's hand-coded controllers: reach above
the red block, descend, grasp, lift, return home, move over the green block, descend, release,
lift, return home, as one continuous motion. Success: the red block rests on the green block's
top face, inside its footprint, for the hold time after the arm is home.
"""

from __future__ import annotations

from typing import Any

from demoskill._random import SeedLike
from demoskill.sim.blocks import GREEN, RED, BlockTask, home, pick, put_down, stacked
from demoskill.sim.task import Check, Configuration, Move, Run

#: The task's steps: pick up the red block, return home, place it on the green block, return
#: home. The true task boundaries a segmentation should recover are where these change.
STEPS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("pick_red", ("reach_red", "descend_red", "grasp", "lift_red")),
    ("home", ("home_1",)),
    ("place_green", ("reach_green", "descend_green", "release", "lift_green")),
    ("home", ("home_2",)),
)
#: The demonstrations' four arrangements (red, green centres); the 5th repeats the 1st faster.
DEMO_LAYOUTS = (
    ((0.45, 0.15), (0.55, -0.12)),
    ((0.60, 0.05), (0.42, -0.15)),
    ((0.40, 0.20), (0.60, -0.05)),
    ((0.55, 0.10), (0.45, -0.20)),
)
#: The 5 fixed novel arrangements (none equal to a demonstration's).
NOVEL_LAYOUTS = (
    ((0.50, 0.05), (0.62, -0.18)),
    ((0.38, 0.18), (0.52, -0.02)),
    ((0.62, 0.05), (0.40, -0.15)),
    ((0.45, -0.20), (0.58, 0.18)),
    ((0.55, -0.02), (0.40, 0.20)),
)


class PickPlace(BlockTask):
    """Put the red block on the green block (see the module docstring)."""

    name = "pick-place"
    blocks = (RED, GREEN)
    steps = STEPS

    def moves(self, config: Configuration) -> list[Move]:
        return [
            *pick(RED, "red"),
            home("home_1", 1.0),
            *put_down(GREEN.name, (GREEN.size + RED.size) / 2, "green"),
            home("home_2", 0.0),
        ]

    def check(self, run: Run) -> Check:
        """The red block on the green block's top face for the hold window, the arm home when
        the commands end (:func:`~demoskill.sim.blocks.stacked`)."""
        return stacked(run, [(RED, GREEN)])

    def demonstration_configurations(self) -> list[Configuration]:
        """The paper's protocol: 5 demonstration configurations, the 5th the 1st at 1.5× speed.

        The red block is always to the robot's left of the green one (larger y), at varying
        places: an AR skill is a direction of motion, so reaching left and reaching right are
        two skills and a demonstration set that mixes them shares fewer skills across
        demonstrations (docs/segmentation.md measures both). The novel scenes, fixed and
        random, have no such restriction; :meth:`random_demonstration_configurations` draws
        the demonstrations without it too.
        """
        configs = [self.arrangement(c, f"demo{i + 1}") for i, c in enumerate(DEMO_LAYOUTS)]
        return [*configs, self.arrangement(DEMO_LAYOUTS[0], "demo5", speed=1.5)]

    def random_demonstration_configurations(self, seed: SeedLike = None) -> list[Configuration]:
        """5 demonstration configurations in any arrangement: the first 4 drawn like the
        random novel scenes (:meth:`random_configurations`, no restriction on which block is
        where), named ``demo1``...``demo4``, and the 5th the 1st at 1.5× speed, as in
        :meth:`demonstration_configurations`. The same seed, the same configurations."""
        drawn = self.random_configurations(4, seed)
        configs = [
            self.configuration(c.placements, 1.0, f"demo{i + 1}") for i, c in enumerate(drawn)
        ]
        return [*configs, self.configuration(configs[0].placements, 1.5, "demo5")]

    def novel_configurations(self) -> list[Configuration]:
        return [self.arrangement(c, f"novel{i + 1}") for i, c in enumerate(NOVEL_LAYOUTS)]

    def random_configurations(
        self, n: int, seed: SeedLike = None, red_left_of_green: bool = False
    ) -> list[Configuration]:
        """Random arrangements (:meth:`BlockTask.random_configurations`); with
        ``red_left_of_green``, only those with the red centre at the larger y (the arrangement
        of :meth:`demonstration_configurations`)."""

        def left(centres: dict[str, Any]) -> bool:
            return centres[RED.name][1] > centres[GREEN.name][1]

        return super().random_configurations(n, seed, left if red_left_of_green else None)

"""The MuJoCo simulation (the ``[sim]`` extra): the pick-and-place scene with the Franka Panda
(:mod:`~demoskill.sim.scene`), configurations, the scripted demonstrator, execution and the
success check (:mod:`~demoskill.sim.pickplace`), and offscreen rendering
(:mod:`~demoskill.sim.render`). Import those modules directly; this package imports nothing
heavy.
"""

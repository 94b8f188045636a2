"""The MuJoCo simulation (the ``[sim]`` extra): simulated tasks for the Franka Panda.

:mod:`~demoskill.sim.task` is the framework (a task's objects, configurations, scripted
demonstrator, recording and success check; one ``execute``); :mod:`~demoskill.sim.scene` the
table every task shares with the robot (:mod:`demoskill.robot.panda_model`) on it;
:mod:`~demoskill.sim.motion` the demonstrator's minimum-jerk moves; :mod:`~demoskill.sim.render`
the offscreen renderer. The tasks: :mod:`~demoskill.sim.pickplace`, :mod:`~demoskill.sim.stack`,
:mod:`~demoskill.sim.whiteboard`, by name in :mod:`~demoskill.sim.tasks`. Import those modules
directly; this package imports nothing heavy.
"""

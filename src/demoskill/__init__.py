"""demoskill: learn and generalise multi-step robot tasks from unstructured demonstrations.

An implementation of Niekum et al. (2012), "Learning and Generalization of Complex Tasks from
Unstructured Demonstrations": BP-AR-HMM segmentation (:mod:`demoskill.segment`), coordinate-frame
detection (:mod:`demoskill.frames`), Dynamic Movement Primitives (:mod:`demoskill.dmp`), task
replay (:mod:`demoskill.replay`), a persistent skill library (:mod:`demoskill.library`) and the
paper's experiments in a MuJoCo simulation (:mod:`demoskill.sim`, :mod:`demoskill.experiments`).

Quaternions are x y z w everywhere; times in seconds; arrays ``(n_steps, n_dims)``.
"""

from demoskill.demo import CARTESIAN_CHANNELS, Demonstration, ObjectPose, Scene
from demoskill.exceptions import DemoskillError

__version__ = "0.1.0"

__all__ = [
    "CARTESIAN_CHANNELS",
    "Demonstration",
    "DemoskillError",
    "ObjectPose",
    "Scene",
    "__version__",
]

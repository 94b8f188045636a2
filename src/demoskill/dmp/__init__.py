"""Dynamic Movement Primitives: the skill controllers of Niekum et al. (2012), section II-B.

- :class:`DMP`: the paper's discrete DMP over several dimensions with a shared phase; Fourier
  (default) or normalised RBF basis; fitted from one or several segments.
- :class:`QuaternionDMP`: orientation on SO(3) with the logarithmic map (Ude et al. 2014).
- :class:`PoseDMP`: position + orientation (quaternion or the paper's component-wise mode) +
  gripper, in the layout x y z qx qy qz qw gripper.
- :class:`Trajectory`: what ``plan`` returns; :class:`DMPWarning`: degenerate cases.

See ``docs/dmp.md`` and ``../shared/reference/dmp.md``.
"""

from demoskill.dmp.degenerate import DMPWarning
from demoskill.dmp.dmp import DMP
from demoskill.dmp.pose import PoseDMP
from demoskill.dmp.quaternion import ComponentwiseQuaternionDMP, QuaternionDMP
from demoskill.dmp.trajectory import Trajectory

__all__ = [
    "DMP",
    "ComponentwiseQuaternionDMP",
    "DMPWarning",
    "PoseDMP",
    "QuaternionDMP",
    "Trajectory",
]

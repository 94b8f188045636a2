"""Dynamic Movement Primitives: the skill controllers of Niekum et al. (2012), section II-B.

- :class:`DMP`: the paper's discrete DMP over several dimensions with a shared phase; Fourier
  (default) or normalised RBF basis; fitted from one or several segments.
- :class:`LogQuaternionDMP`: orientation as the paper's DMP on the rotation vector relative to
  the goal (Koutras and Doulgeri 2019; Abu-Dakka and Kyrki 2020); :class:`QuaternionDMP`:
  Ude et al. (2014) on SO(3); :class:`ComponentwiseQuaternionDMP`: the paper's per component.
- :class:`PoseDMP`: position + orientation + gripper, in the layout x y z qx qy qz qw gripper.
- :class:`Trajectory`: what ``plan`` returns; :class:`DMPWarning`: degenerate cases.
- :func:`min_segment_rows`: the fewest rows a segment needs for a DMP (shorter ones are
  warned about once at ``fit``; merge them into a neighbour).

See ``docs/dmp.md`` and ``../shared/reference/dmp.md``.
"""

from demoskill.dmp.degenerate import MIN_SEGMENT_ROWS, DMPWarning, min_segment_rows
from demoskill.dmp.dmp import DMP
from demoskill.dmp.log_quaternion import LogQuaternionDMP
from demoskill.dmp.pose import PoseDMP
from demoskill.dmp.quaternion import ComponentwiseQuaternionDMP, QuaternionDMP
from demoskill.dmp.trajectory import Trajectory

__all__ = [
    "DMP",
    "MIN_SEGMENT_ROWS",
    "ComponentwiseQuaternionDMP",
    "DMPWarning",
    "LogQuaternionDMP",
    "PoseDMP",
    "QuaternionDMP",
    "Trajectory",
    "min_segment_rows",
]

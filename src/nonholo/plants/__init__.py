"""Plants other than nonholo's ideal-constraint simulator: a MuJoCo robot (the optional extra ``nonholo[mujoco]``).

:class:`MujocoPlant` runs any nonholo real-time controller against a MuJoCo model of a two-wheel robot
(the shipped :data:`DEFAULT_MODEL`, or your own MJCF with a :class:`MujocoMapping`) and returns a
:class:`MujocoResult`, the :class:`~nonholo.results.SimulationResult` of the ideal simulator with the
measured contact force, slip and wheel loads.  Importing this package does not import mujoco; building a
plant does, and raises :class:`MissingMujocoError` (an ImportError) naming the extra when it is missing.
See docs/mujoco.md.
"""

from .mujoco_parameters import EffectiveParameters
from .mujoco_plant import DEFAULT_MODEL, EXTRA, MissingMujocoError, MujocoMapping, MujocoPlant, import_mujoco
from .mujoco_result import SLIP_THRESHOLD, MujocoResult

__all__ = [
    "MujocoPlant",
    "MujocoMapping",
    "MujocoResult",
    "EffectiveParameters",
    "MissingMujocoError",
    "import_mujoco",
    "DEFAULT_MODEL",
    "EXTRA",
    "SLIP_THRESHOLD",
]

"""Physics core of superhelix_ros: pure numpy/scipy, no ROS imports.

Superhelix kinematics (model.md §2), Johnson's SBT by a Legendre Galerkin method and RFT
(§3), lab-frame kinematics and averages (§4), species presets (§6).
"""

from .convergence import convergence_report
from .errors import GaitError, ResolutionError, SpeciesError, SuperhelixError
from .gait import Gait
from .geometry import RigidHelix, StraightRod, Superhelix
from .kinematics import Pose
from .resistance import helix_resistance
from .resolution import Resolution, default_resolution, definiteness_limit
from .rft import RftSolver
from .sbt import SbtSolver
from .species import SPECIES, get_species, preset, species_names
from .swimming import Swimmer, SwimmerState, SwimResult, integrate, make_solver, swim
from .units import Scales

__all__ = [
    "Gait", "Superhelix", "StraightRod", "RigidHelix", "SbtSolver", "RftSolver", "Resolution",
    "default_resolution", "definiteness_limit", "swim", "make_solver", "integrate", "Swimmer",
    "SwimmerState", "SwimResult", "Pose", "preset", "species_names", "get_species", "SPECIES",
    "helix_resistance", "convergence_report", "Scales", "SuperhelixError", "GaitError",
    "ResolutionError", "SpeciesError",
]

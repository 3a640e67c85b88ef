"""smpc_rs: sliding-mode predictive control (SMPC) for discrete-time uncertain
nonlinear SISO systems in normal form with internal dynamics, with a Rust core.

Equation numbers refer to the seed paper (sliding-mode prediction tracking
control for discrete-time uncertain nonlinear systems with internal dynamics,
Control Theory & Applications 29(12), 2012).
"""

from . import analysis, disturbance, estimation, exceptions, models, uncertainty
from ._controllers import SMPC
from ._core import BatchLaw, BoundLaw
from ._core import __version__ as __version__
from ._montecarlo import MonteCarloResult, SweepResult, monte_carlo, sweep
from ._simulate import SimulationResult, simulate
from .baselines import BoundaryLayerSMC, ReachingLawSMC
from .exceptions import (
    ArgumentTypeError,
    ConcurrentUseError,
    ExpressionError,
    InternalError,
    MismatchError,
    ParameterError,
    SmpcError,
    SmpcWarning,
    UnknownKeyError,
)
from .surface import surface_from_poles
from .tuning import TuneResult, tune

__all__ = [
    "SMPC",
    "BatchLaw",
    "BoundLaw",
    "ArgumentTypeError",
    "ConcurrentUseError",
    "ExpressionError",
    "InternalError",
    "MismatchError",
    "ParameterError",
    "SmpcError",
    "UnknownKeyError",
    "SmpcWarning",
    "exceptions",
    "analysis",
    "BoundaryLayerSMC",
    "ReachingLawSMC",
    "MonteCarloResult",
    "SimulationResult",
    "SweepResult",
    "disturbance",
    "estimation",
    "models",
    "monte_carlo",
    "simulate",
    "surface_from_poles",
    "sweep",
    "TuneResult",
    "tune",
    "uncertainty",
    "__version__",
]

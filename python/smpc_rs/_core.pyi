"""Type stubs for the compiled core (``src/python``)."""

from collections.abc import Sequence
from typing import Any, Callable, Optional, Union, final

import numpy as np
import numpy.typing as npt
from typing_extensions import Self, disjoint_base

from .disturbance import Disturbance
from .uncertainty import Uncertainty

__all__ = [
    "__version__",
    "PLANT_KINDS",
    "PLANT_PARAMS",
    "DIVERGENCE_REASONS",
    "BATCH",
    "METRIC_NAMES",
    "MAX_STEPS",
    "STEPS_ALLOWED",
    "CONTROLLER_KINDS",
    "SMPC_RANGES",
    "Plant",
    "SMPC",
    "ReachingLawSMC",
    "BoundLaw",
    "BatchLaw",
    "EKF",
    "check_expression",
    "simulate",
    "monte_carlo",
    "trajectory_metrics",
    "reserve",
    "study_bytes_per_run",
    "closest_names",
]

__version__: str
DIVERGENCE_REASONS: list[str]
BATCH: int
METRIC_NAMES: list[str]
MAX_STEPS: int
STEPS_ALLOWED: str
CONTROLLER_KINDS: list[str]
SMPC_RANGES: dict[str, tuple[float, float, bool, bool, str]]

PLANT_KINDS: list[str]
PLANT_PARAMS: dict[str, list[tuple[str, float, str]]]

@final
class Plant:
    """A built-in plant in normal form (1), by kind name and parameters."""

    def __new__(cls, kind: str, params: Optional[dict[str, float]] = ...) -> Plant: ...
    @staticmethod
    def expression(
        r: int,
        eta_dim: int,
        f: str,
        g: str,
        p: list[str],
        dgain: str,
        params: list[tuple[str, float]],
        lets: list[str] = ...,
    ) -> Plant: ...
    @property
    def kind(self) -> str: ...
    @staticmethod
    def python(
        r: int,
        eta_dim: int,
        f: Callable[..., float],
        g: Callable[..., float],
        p: Optional[Callable[..., Any]],
        dgain: Any,
        params: list[tuple[str, float]],
    ) -> Plant: ...
    @staticmethod
    def state_space(
        states: list[str],
        lets: list[str],
        dynamics: list[str],
        intermediates: list[str],
        linearised: bool,
        coordinates: list[str],
        f: str,
        g: str,
        dgain: str,
        method: str,
        ts: float,
        substeps: int,
        uses_d: bool,
        params: list[tuple[str, float]],
    ) -> Plant: ...
    def xi_from_state(self, x: list[float]) -> list[float]: ...
    def dynamics(self, x: list[float], u: float, d: float) -> list[float]: ...
    @property
    def sources(self) -> list[str]: ...
    @property
    def r(self) -> int: ...
    @property
    def eta_dim(self) -> int: ...
    @property
    def disturbance_gain(self) -> float: ...
    @property
    def params(self) -> dict[str, float]: ...
    def with_params(self, params: dict[str, float]) -> Plant: ...
    def drift_gain(
        self,
        xi: Union[Sequence[float], npt.ArrayLike],
        eta: Union[Sequence[float], npt.ArrayLike],
        at: Optional[float] = ...,
    ) -> tuple[float, float]: ...
    def internal(
        self, xi: Union[Sequence[float], npt.ArrayLike], eta: Union[Sequence[float], npt.ArrayLike]
    ) -> list[float]: ...

@disjoint_base
class SMPC:
    """The paper's sliding-mode predictive controller, eqs. (6)-(14)."""

    def __new__(
        cls,
        lam: Union[Sequence[float], npt.ArrayLike],
        gamma: float = 0.5,
        sigma: float = 0.5,
        weight: float = 0.0,
        u_min: Optional[float] = None,
        u_max: Optional[float] = None,
        du_max: Optional[float] = None,
        du_min: Optional[float] = None,
        u_prev0: float = 0.0,
        horizon: int = 1,
        rate_weight: float = 0.0,
        integral_gain: float = 0.0,
    ) -> Self: ...
    @property
    def lam(self) -> list[float]: ...
    @property
    def r(self) -> int: ...
    @property
    def gamma(self) -> float: ...
    @property
    def sigma(self) -> float: ...
    @property
    def weight(self) -> float: ...
    @property
    def u_min(self) -> Optional[float]: ...
    @property
    def u_max(self) -> Optional[float]: ...
    @property
    def du_max(self) -> Optional[float]: ...
    @property
    def du_min(self) -> Optional[float]: ...
    @property
    def u_prev0(self) -> float: ...
    @property
    def horizon(self) -> int: ...
    @property
    def rate_weight(self) -> float: ...
    @property
    def integral_gain(self) -> float: ...
    def surface_roots(self) -> list[tuple[float, float]]: ...
    def bind(self, model: Any, batch: Optional[int] = None, estimator: Any = None) -> Any: ...
    @property
    def params(self) -> dict[str, Any]: ...

@disjoint_base
class ReachingLawSMC:
    """Discrete SMC with Gao's reaching law, optionally with a boundary layer ``phi``."""

    def __new__(
        cls,
        lam: Union[Sequence[float], npt.ArrayLike],
        q: float,
        eps: float,
        ts: float,
        u_min: Optional[float] = None,
        u_max: Optional[float] = None,
        phi: Optional[float] = None,
        du_max: Optional[float] = None,
        du_min: Optional[float] = None,
        u_prev0: float = 0.0,
    ) -> Self: ...
    @property
    def lam(self) -> list[float]: ...
    @property
    def r(self) -> int: ...
    @property
    def q(self) -> float: ...
    @property
    def eps(self) -> float: ...
    @property
    def ts(self) -> float: ...
    @property
    def phi(self) -> Optional[float]: ...
    @property
    def u_min(self) -> Optional[float]: ...
    @property
    def u_max(self) -> Optional[float]: ...
    @property
    def du_max(self) -> Optional[float]: ...
    @property
    def du_min(self) -> Optional[float]: ...
    @property
    def u_prev0(self) -> float: ...
    def surface_roots(self) -> list[tuple[float, float]]: ...
    def bind(self, model: Any, batch: Optional[int] = None, estimator: Any = None) -> Any: ...
    @property
    def params(self) -> dict[str, Any]: ...

@final
class EKF:
    """An extended Kalman filter over one plant (matrices row-major over the estimate)."""

    def __new__(
        cls,
        model: Plant,
        process_noise: list[float],
        measurement_noise: list[float],
        x0: Optional[Union[Sequence[float], npt.ArrayLike]],
        d0: float,
        p0: Optional[list[float]],
        disturbance: bool,
        measured: list[int],
    ) -> EKF: ...
    def step(self, y: Union[float, Union[Sequence[float], npt.ArrayLike]], u: Optional[float]) -> None: ...
    def reset(self) -> None: ...
    def transition_at(
        self, z: Union[Sequence[float], npt.ArrayLike], d: float, u: float
    ) -> tuple[list[float], list[list[float]]]: ...
    def measurement_at(self, z: Union[Sequence[float], npt.ArrayLike]) -> tuple[list[float], list[list[float]]]: ...
    @property
    def state(self) -> list[float]: ...
    @property
    def disturbance(self) -> Optional[float]: ...
    @property
    def covariance(self) -> list[list[float]]: ...
    @property
    def gain(self) -> list[list[float]]: ...

@final
class BoundLaw:
    """A controller bound to its nominal model, stepped one sample at a time (by one
    thread at a time: another's call meanwhile raises ``ConcurrentUseError``; reads are
    safe from any thread)."""

    def step(
        self,
        xi: Sequence[float],
        eta: Optional[Sequence[float]] = None,
        reference: Union[float, Sequence[float], None] = None,
    ) -> float: ...
    @property
    def last(self) -> Optional[dict[str, float]]: ...
    @property
    def k(self) -> int: ...
    def reset(self) -> None: ...
    @property
    def state(self) -> dict[str, Any]: ...
    def set_state(self, state: dict[str, Any]) -> None: ...
    @property
    def controller(self) -> Any: ...
    @property
    def model(self) -> Any: ...
    @property
    def r(self) -> int: ...
    @property
    def eta_dim(self) -> int: ...
    @property
    def estimate(self) -> Optional[dict[str, Any]]: ...
    @property
    def estimator(self) -> Any: ...

@final
class BatchLaw:
    """``batch`` loops of one controller and model in lock-step (stepped by one thread at
    a time, read from any)."""

    def step(
        self,
        xi: npt.ArrayLike,
        eta: Optional[npt.ArrayLike] = None,
        reference: Union[float, npt.ArrayLike, None] = None,
    ) -> npt.NDArray[np.float64]: ...
    @property
    def last(self) -> Optional[dict[str, npt.NDArray[np.float64]]]: ...
    @property
    def k(self) -> int: ...
    @property
    def batch(self) -> int: ...
    def reset(self) -> None: ...
    @property
    def state(self) -> dict[str, Any]: ...
    def set_state(self, state: dict[str, Any]) -> None: ...
    @property
    def controller(self) -> Any: ...
    @property
    def model(self) -> Any: ...
    @property
    def r(self) -> int: ...
    @property
    def eta_dim(self) -> int: ...
    @property
    def estimate(self) -> Optional[dict[str, Any]]: ...
    @property
    def estimator(self) -> Any: ...

def simulate(
    plant: Plant,
    controller: Union[SMPC, ReachingLawSMC],
    steps: int,
    reference: Union[float, npt.NDArray[np.float64]],
    disturbance: Union[float, npt.NDArray[np.float64]],
    x0: npt.NDArray[np.float64],
    eta0: Optional[npt.NDArray[np.float64]],
    model: Optional[Plant],
    divergence_threshold: float,
    estimator: Optional[EKF],
    measurement_noise: float,
    seed: int,
) -> dict[str, object]: ...
def monte_carlo(
    *,
    plant: Plant,
    controller: Union[SMPC, ReachingLawSMC],
    steps: int,
    runs: int,
    reference: Union[float, npt.NDArray[np.float64]],
    x0: list[float],
    eta0: list[float],
    disturbance: Disturbance,
    uncertainty: list[tuple[str, Uncertainty]],
    measurement_noise: float,
    x0_spread: list[float],
    eta0_spread: list[float],
    seed: int,
    first_run: int,
    threads: Optional[int],
    transient: int,
    divergence_threshold: float,
    record: list[int],
    hf_cutoff: float,
    settling_band: Optional[float] = None,
    settling_band_abs: Optional[float] = None,
    model: Optional[Plant] = None,
    estimator: Optional[EKF] = None,
    progress: Optional[Callable[[int], object]] = None,
    check_only: bool = False,
) -> dict[str, Any]: ...
def trajectory_metrics(
    y: npt.NDArray[np.float64],
    y_ref: npt.NDArray[np.float64],
    s: npt.NDArray[np.float64],
    u: npt.NDArray[np.float64],
    eta: npt.NDArray[np.float64],
    eta_dim: int,
    transient: int,
    hf_cutoff: float,
    settling_band: Optional[float],
    settling_band_abs: Optional[float],
    ts: float,
    d: Optional[npt.NDArray[np.float64]] = None,
    y_hat: Optional[npt.NDArray[np.float64]] = None,
    d_hat: Optional[npt.NDArray[np.float64]] = None,
) -> dict[str, npt.NDArray[np.float64]]: ...
def check_expression(name: str, source: str, names: list[str]) -> None: ...
def reserve(parts: list[tuple[str, int, int]]) -> None: ...
def study_bytes_per_run(plant: Plant) -> int: ...
def closest_names(given: str, names: list[str]) -> list[str]: ...

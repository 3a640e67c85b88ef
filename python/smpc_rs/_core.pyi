"""Type stubs for the compiled core (``src/python``)."""

from typing import Optional, Union, final

import numpy as np
import numpy.typing as npt

__all__ = ["PLANT_KINDS", "Plant", "SMPC", "default_params", "simulate"]

PLANT_KINDS: list[str]

@final
class Plant:
    """A built-in plant in normal form (1), by kind name and parameters."""

    def __new__(cls, kind: str, params: dict[str, float] = ...) -> "Plant": ...
    @property
    def kind(self) -> str: ...
    @property
    def r(self) -> int: ...
    @property
    def eta_dim(self) -> int: ...
    @property
    def disturbance_gain(self) -> float: ...
    @property
    def params(self) -> dict[str, float]: ...
    def with_params(self, params: dict[str, float]) -> "Plant": ...
    def drift_gain(self, xi: list[float], eta: list[float]) -> tuple[float, float]: ...
    def internal(self, xi: list[float], eta: list[float]) -> list[float]: ...

@final
class SMPC:
    """The paper's sliding-mode predictive controller, eqs. (6)-(14)."""

    def __new__(
        cls,
        lam: list[float],
        gamma: float = 0.5,
        sigma: float = 0.5,
        weight: float = 0.0,
        u_min: Optional[float] = None,
        u_max: Optional[float] = None,
    ) -> "SMPC": ...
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
    def surface_roots(self) -> list[tuple[float, float]]: ...

def simulate(
    plant: Plant,
    controller: SMPC,
    steps: int,
    reference: Union[float, npt.NDArray[np.float64]],
    disturbance: Union[float, npt.NDArray[np.float64]],
    x0: npt.NDArray[np.float64],
    eta0: Optional[npt.NDArray[np.float64]] = None,
    model: Optional[Plant] = None,
) -> dict[str, object]: ...
def default_params(kind: str) -> dict[str, float]: ...

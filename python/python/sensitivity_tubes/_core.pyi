# Type stubs of the native module (python/src/lib.rs); `python -m mypy.stubtest sensitivity_tubes`
# checks them against the built module.
from collections.abc import Callable, Sequence
from typing import Any, Optional, Union, final

import numpy as np
import numpy.typing as npt
from typing_extensions import disjoint_base

__all__ = [
    "Arm",
    "ArmProblem",
    "MassProblem",
    "MonteCarloReport",
    "Plan",
    "Problem",
    "clopper_pearson",
]

def clopper_pearson(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]: ...

_Array = npt.NDArray[np.float64]

@final
class Arm:
    @staticmethod
    def from_urdf(
        path: str,
        root: Optional[str] = None,
        tip: Optional[str] = None,
        armature: Optional[Sequence[float]] = None,
        friction: Optional[tuple[float, float]] = None,
    ) -> Arm: ...
    @property
    def name(self) -> str: ...
    @property
    def dof(self) -> int: ...
    @property
    def root(self) -> str: ...
    @property
    def tip(self) -> str: ...
    @property
    def joints(self) -> list[str]: ...
    @property
    def masses(self) -> _Array: ...
    @property
    def effort_limits(self) -> _Array: ...
    @property
    def position_limits(self) -> tuple[_Array, _Array]: ...
    @property
    def velocity_limits(self) -> _Array: ...

@disjoint_base
class Problem:
    @property
    def n_parameters(self) -> int: ...
    @property
    def nominal(self) -> _Array: ...
    @property
    def half_widths(self) -> _Array: ...
    @property
    def limits(self) -> _Array: ...
    @property
    def ts(self) -> float: ...
    @property
    def tf(self) -> float: ...
    def plan(
        self,
        *,
        seed: int = 0,
        threads: int = 0,
        samples: Optional[int] = None,
        iterations: Optional[int] = None,
        sigma0: Optional[float] = None,
        path: str = "auto",
        time_budget: Optional[float] = None,
        progress: Optional[Callable[[int, dict[str, float]], Any]] = None,
    ) -> Plan: ...
    def plan_of(self, control_points: Sequence[Sequence[float]]) -> Plan: ...
    def certify(
        self, plan: Plan, *, seed: int = 0, second_order: bool = False, threads: int = 0
    ) -> Plan: ...
    def validate(
        self,
        plan: Plan,
        *,
        draws: Optional[int] = None,
        seed: int = 0,
        vertices: Optional[bool] = None,
        saturate: bool = False,
        keep: int = 10,
        threads: int = 0,
    ) -> MonteCarloReport: ...
    def summary(self, plan: Plan, report: MonteCarloReport) -> dict[str, Any]: ...
    def record(self, path: str, plan: Plan, report: Optional[MonteCarloReport] = None) -> str: ...

@final
class ArmProblem(Problem):
    def __new__(
        cls,
        arm: Arm,
        *,
        link_masses: float = 0.2,
        payload_mass: float = 0.0,
        payload_mass_delta: float = 0.0,
        payload_com: tuple[float, float, float] = ...,
        payload_com_delta: Sequence[float] = ...,
        payload_cylinder: tuple[float, float] = ...,
        friction_delta: tuple[float, float] = ...,
        friction_per_joint: bool = False,
        q0: Optional[Sequence[float]] = None,
        qf: Optional[Sequence[float]] = None,
        tf: Optional[float] = None,
        ts: float = 0.005,
        integrator: str = "euler",
        limit: Union[str, float, Sequence[float], None] = None,
        joint_limits: bool = False,
        objective: str = "kernel",
    ) -> ArmProblem: ...
    @property
    def parameters(self) -> list[str]: ...
    @property
    def guess(self) -> dict[str, float]: ...

@final
class MassProblem(Problem):
    def __new__(
        cls,
        *,
        control_points: int = 9,
        integrator: str = "euler",
        obstacles: Optional[float] = None,
        k: float = 50.0,
        uncertainty: str = "box",
        sigma: float = 0.1,
        confidence: float = 0.95,
        joint: bool = False,
    ) -> MassProblem: ...

@final
class Plan:
    @property
    def cost(self) -> float: ...
    @property
    def feasible(self) -> bool: ...
    @property
    def violation(self) -> float: ...
    @property
    def margin(self) -> Optional[float]: ...
    @property
    def margins(self) -> list[tuple[str, Optional[float]]]: ...
    @property
    def bound(self) -> float: ...
    @property
    def iterations(self) -> int: ...
    @property
    def rollouts(self) -> int: ...
    @property
    def wall_s(self) -> float: ...
    @property
    def stop(self) -> str: ...
    @property
    def path(self) -> str: ...
    @property
    def coefficients(self) -> Optional[_Array]: ...
    @property
    def control_points(self) -> _Array: ...
    @property
    def certification(self) -> Optional[dict[str, Any]]: ...
    def rollout(self) -> dict[str, _Array]: ...
    def sample(self, dt: Optional[float] = None) -> dict[str, Any]: ...

@final
class MonteCarloReport:
    @property
    def draws(self) -> int: ...
    @property
    def vertices(self) -> int: ...
    @property
    def diverged(self) -> int: ...
    @property
    def limit_violations(self) -> int: ...
    @property
    def worst_limit_excess(self) -> float: ...
    @property
    def max_abs_u(self) -> float: ...
    @property
    def max_abs_u_per_input(self) -> _Array: ...
    @property
    def peaks(self) -> _Array: ...
    @property
    def limits(self) -> _Array: ...
    @property
    def outside(self) -> list[tuple[str, float]]: ...
    @property
    def second_order(self) -> Optional[dict[str, Any]]: ...
    def to_dict(self) -> dict[str, Any]: ...
    def table(self) -> str: ...

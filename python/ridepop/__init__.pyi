import os
from typing import Any, Callable, Mapping, Optional, Sequence, Union

import numpy as np

__version__: str
PARAMETERS: list[str]
METRICS: list[str]

class EvaluationError(RuntimeError):
    """A backend failed partway through `evaluate`; `partial` holds the finished rows."""

    partial: Any

def evaluate(
    designs: Any,
    *,
    speeds_kmh: Optional[Union[float, Sequence[float]]] = ...,
    road_seeds: Optional[Union[int, Sequence[int]]] = ...,
    road: Optional[str] = ...,
    road_class: Optional[str] = ...,
    road_profile: Optional[tuple[np.ndarray, np.ndarray]] = ...,
    duration: Optional[float] = ...,
    dt: Optional[float] = ...,
    linear: bool = ...,
    backend: str = ...,
    config: Optional[Union[str, os.PathLike[str]]] = ...,
    as_frame: bool = ...,
    precision: Optional[str] = ...,
) -> Any: ...
def road(
    road: Optional[str] = ...,
    *,
    road_class: Optional[str] = ...,
    seed: int = ...,
    length: float = ...,
    dx: float = ...,
    config: Optional[Union[str, os.PathLike[str]]] = ...,
) -> tuple[np.ndarray, np.ndarray]: ...
def paper_problem(config: Optional[Union[str, os.PathLike]] = None) -> dict[str, Any]: ...
def simulate(
    design: Mapping[str, float],
    *,
    speed_kmh: Optional[float] = ...,
    road_seed: Optional[int] = ...,
    road: Optional[str] = ...,
    road_class: Optional[str] = ...,
    duration: Optional[float] = ...,
    dt: Optional[float] = ...,
    linear: bool = ...,
    config: Optional[str] = ...,
) -> dict[str, Any]: ...
def optimize(
    *,
    algorithm: str = ...,
    pop: int = ...,
    generations: int = ...,
    seed: int = ...,
    speeds_kmh: Optional[Union[float, Sequence[float]]] = ...,
    road_seeds: Optional[Union[int, Sequence[int]]] = ...,
    road: Optional[str] = ...,
    road_class: Optional[str] = ...,
    duration: Optional[float] = ...,
    dt: Optional[float] = ...,
    linear: bool = ...,
    backend: str = ...,
    config: Optional[str] = ...,
    partitions: Optional[Union[int, Sequence[int]]] = ...,
    archive: int = ...,
    inertia: float = ...,
    precision: Optional[str] = ...,
    initial: Optional[Any] = ...,
    callback: Optional[Callable[[dict[str, Any]], Optional[bool]]] = ...,
) -> dict[str, Any]: ...
def problem(
    name: str,
    *,
    algorithm: str = ...,
    pop: int = ...,
    generations: int = ...,
    seed: int = ...,
    objectives: Optional[int] = ...,
    partitions: Optional[Union[int, Sequence[int]]] = ...,
    archive: int = ...,
    inertia: float = ...,
    initial: Optional[Any] = ...,
    callback: Optional[Callable[[dict[str, Any]], Optional[bool]]] = ...,
) -> dict[str, Any]: ...

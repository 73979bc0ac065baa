import os
from typing import Any, Mapping, Optional, Sequence, Union

import numpy as np

__version__: str
PARAMETERS: list[str]
METRICS: list[str]

def evaluate(
    designs: Any,
    *,
    speeds_kmh: Union[float, Sequence[float]] = ...,
    road_seeds: Union[int, Sequence[int]] = ...,
    road: str = ...,
    road_class: str = ...,
    road_profile: Optional[tuple[np.ndarray, np.ndarray]] = ...,
    duration: float = ...,
    dt: float = ...,
    linear: bool = ...,
    backend: str = ...,
    config: Optional[Union[str, os.PathLike[str]]] = ...,
    as_frame: bool = ...,
) -> Any: ...
def road(
    road: str = ...,
    *,
    road_class: str = ...,
    seed: int = ...,
    length: float = ...,
    dx: float = ...,
    config: Optional[Union[str, os.PathLike[str]]] = ...,
) -> tuple[np.ndarray, np.ndarray]: ...
def paper_problem() -> dict[str, Any]: ...
def simulate(
    design: dict[str, float],
    *,
    speed_kmh: float = ...,
    road_seed: int = ...,
    road: str = ...,
    road_class: str = ...,
    duration: float = ...,
    dt: float = ...,
    linear: bool = ...,
    config: Optional[str] = ...,
) -> dict[str, Any]: ...
def optimize(
    *,
    algorithm: str = ...,
    pop: int = ...,
    generations: int = ...,
    seed: int = ...,
    speeds_kmh: Sequence[float] = ...,
    road_seeds: Sequence[int] = ...,
    road: str = ...,
    road_class: str = ...,
    duration: float = ...,
    dt: float = ...,
    linear: bool = ...,
    backend: str = ...,
    config: Optional[str] = ...,
    partitions: Optional[Sequence[int]] = ...,
    archive: int = ...,
) -> dict[str, Any]: ...
def problem(
    name: str,
    *,
    algorithm: str = ...,
    pop: int = ...,
    generations: int = ...,
    seed: int = ...,
    objectives: Optional[int] = ...,
    partitions: Optional[Sequence[int]] = ...,
    archive: int = ...,
) -> dict[str, Any]: ...

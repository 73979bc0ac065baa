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

# Type stubs of the Rust extension module `charanim._core` (crate rust/charanim-py).
# Kept honest by `python -m mypy.stubtest charanim._core`.

__version__: str

# --- charanim.deform (rust/charanim-py/src/deform.rs) ---
from typing import final

import numpy as np
from numpy.typing import NDArray

@final
class Deformer:
    def __new__(
        cls,
        rest_vertices: NDArray[np.float64],
        triangles: NDArray[np.int64],
        handle_indices: NDArray[np.int64],
        handle_weight: float | None = None,
    ) -> Deformer: ...
    def solve(
        self,
        handle_positions: NDArray[np.float64],
        target_triangles: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]: ...
    def solve_many(
        self,
        handle_positions: NDArray[np.float64],
        targets: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]: ...
    def intermediate(self, handle_positions: NDArray[np.float64]) -> NDArray[np.float64]: ...
    @property
    def n_vertices(self) -> int: ...
    @property
    def n_triangles(self) -> int: ...
    @property
    def handle_indices(self) -> NDArray[np.int64]: ...
    @property
    def handle_weight(self) -> float | None: ...

# --- charanim.mesh (rust/charanim-py/src/triangulate.rs) ---

def triangulate(
    outline: list[NDArray[np.float64]],
    holes: list[NDArray[np.float64]],
    points: NDArray[np.float64],
    segments: NDArray[np.int64],
    min_angle_deg: float,
    max_area: float | None,
    max_vertices: int | None,
) -> tuple[
    NDArray[np.float64], NDArray[np.int64], NDArray[np.int64], list[NDArray[np.int64]], bool
]: ...
def triangulate_layers(
    layers: list[
        tuple[
            list[NDArray[np.float64]],
            list[NDArray[np.float64]],
            NDArray[np.float64],
            NDArray[np.int64],
        ]
    ],
    min_angle_deg: float,
    max_area: float | None,
    max_vertices: int | None,
) -> tuple[
    tuple[
        NDArray[np.float64],
        NDArray[np.int64],
        NDArray[np.int64],
        NDArray[np.int64],
        NDArray[np.int64],
    ],
    list[NDArray[np.int64]],
    list[list[NDArray[np.int64]]],
    bool,
    int,
    bool,
]: ...
def mesh_vertex_layers(
    vertices: NDArray[np.float64],
    triangles: NDArray[np.int64],
    triangle_layer: NDArray[np.int64],
    n_layers: int,
) -> tuple[NDArray[np.int64], NDArray[np.int64]]: ...

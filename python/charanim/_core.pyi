# Type stubs of the Rust extension module `charanim._core` (crate rust/charanim-py).
# Kept honest by `python -m mypy.stubtest charanim._core`.

from typing import final

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "Deformer",
    "Renderer",
    "Untangler",
    "__version__",
    "mesh_vertex_layers",
    "triangulate",
    "triangulate_layers",
]

__version__: str

# --- charanim.deform (rust/charanim-py/src/deform.rs) ---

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

@final
class Untangler:
    def __new__(
        cls,
        rest_vertices: NDArray[np.float64],
        triangles: NDArray[np.int64],
        fixed: NDArray[np.int64],
        trigger: float = 1e-3,
        margin: float = 0.05,
        max_sweeps: int = 60,
    ) -> Untangler: ...
    def apply_many(
        self, vertices: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.int64]]: ...
    @property
    def n_vertices(self) -> int: ...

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

# --- charanim.render (rust/charanim-py/src/render.rs) ---

@final
class Renderer:
    def __new__(
        cls,
        width: int,
        height: int,
        textures: list[NDArray[np.uint8]],
        background_color: tuple[int, int, int, int] | None = None,
        background_image: NDArray[np.uint8] | None = None,
        backend: str = "auto",
    ) -> Renderer: ...
    def render(
        self,
        layers: list[
            tuple[
                int,
                NDArray[np.float32],
                NDArray[np.float32],
                NDArray[np.uint32],
                NDArray[np.float32] | None,
            ]
        ],
    ) -> NDArray[np.uint8]: ...
    def render_yuv420p(
        self,
        layers: list[
            tuple[
                int,
                NDArray[np.float32],
                NDArray[np.float32],
                NDArray[np.uint32],
                NDArray[np.float32] | None,
            ]
        ],
    ) -> NDArray[np.uint8]: ...
    @property
    def backend(self) -> str: ...
    @property
    def adapter_info(self) -> str: ...
    @property
    def fallback_reason(self) -> str | None: ...
    @property
    def width(self) -> int: ...
    @property
    def height(self) -> int: ...

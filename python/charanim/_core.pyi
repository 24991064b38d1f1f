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

# Type stubs of the Rust extension module `charanim._core` (crate rust/charanim-py).
# Kept honest by `python -m mypy.stubtest charanim._core`.

__version__: str

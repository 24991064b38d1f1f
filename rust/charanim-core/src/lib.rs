//! charanim's engine, free of any Python: the data types and algorithms that the
//! `charanim._core` extension module (crate `charanim-py`) exposes.
//!
//! The flow follows Hornung, Dekkers & Kobbelt (2007): templates are triangulated
//! (`triangulate`), stored as layered meshes (`mesh`) and deformed per frame by the
//! prefactored ARAP / ASAP solver (`deform`).

pub mod deform;
pub mod error;
pub mod mesh;
pub mod triangulate;

pub use error::{CoreError, Result};

/// The crate version, reported by `charanim._core.__version__`.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

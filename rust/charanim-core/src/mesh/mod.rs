//! The layered, non-manifold triangle mesh of a shape template (paper §6).
//!
//! A template is several *layers* (foremost arm, body and front leg, ...), each its own
//! triangulated region; layers are joined by *shared vertices*: a vertex on a boundary that
//! two layers share appears once and belongs to both. Triangles carry the id of their layer;
//! each vertex knows the layers whose triangles use it (stored CSR-style). The deformer and
//! the renderer both take this one type.
//!
//! Orientation: every triangle `[a, b, c]` has positive signed area
//! `(b - a) × (c - a) > 0` in the coordinates it is stored in. With x to the right and
//! y up this is counter-clockwise; in image coordinates (y down) the same triangles look
//! clockwise on screen.

use std::collections::BTreeMap;

use crate::error::{CoreError, Result};

/// Twice the signed area of triangle `(a, b, c)`: `(b - a) × (c - a)`.
///
/// Positive when the triangle is counter-clockwise in a y-up frame.
#[inline]
pub fn signed_area2(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

/// A layered triangle mesh: vertices, triangles, per-triangle layer ids, per-vertex layer
/// lists and optional per-vertex scalar attributes.
///
/// Built by [`LayeredMesh::new`], which checks every invariant, so a value of this type is
/// always consistent: indices in range, triangles non-degenerate and positively oriented,
/// every vertex used by at least one triangle, attributes one value per vertex.
#[derive(Debug, Clone, PartialEq)]
pub struct LayeredMesh {
    vertices: Vec<[f64; 2]>,
    triangles: Vec<[usize; 3]>,
    triangle_layer: Vec<usize>,
    n_layers: usize,
    vertex_layer_offsets: Vec<usize>,
    vertex_layer_ids: Vec<usize>,
    attributes: BTreeMap<String, Vec<f64>>,
}

impl LayeredMesh {
    /// Check and assemble a layered mesh.
    ///
    /// `triangle_layer[t]` is the layer of triangle `t`, in `0..n_layers`. The per-vertex
    /// layer lists are derived from the triangles. Errors name the offending element:
    /// [`CoreError::InvalidInput`] for lengths, indices and non-finite coordinates,
    /// [`CoreError::Geometry`] for degenerate or clockwise triangles and unused vertices.
    pub fn new(
        vertices: Vec<[f64; 2]>,
        triangles: Vec<[usize; 3]>,
        triangle_layer: Vec<usize>,
        n_layers: usize,
    ) -> Result<Self> {
        let nv = vertices.len();
        if let Some(i) = vertices
            .iter()
            .position(|p| !(p[0].is_finite() && p[1].is_finite()))
        {
            return Err(CoreError::InvalidInput(format!(
                "vertices[{i}] is not finite: {:?}",
                vertices[i]
            )));
        }
        if triangle_layer.len() != triangles.len() {
            return Err(CoreError::InvalidInput(format!(
                "triangle_layer has {} entries but there are {} triangles",
                triangle_layer.len(),
                triangles.len()
            )));
        }
        if n_layers == 0 && !triangles.is_empty() {
            return Err(CoreError::InvalidInput(
                "n_layers must be at least 1".into(),
            ));
        }
        for (t, tri) in triangles.iter().enumerate() {
            if let Some(&v) = tri.iter().find(|&&v| v >= nv) {
                return Err(CoreError::InvalidInput(format!(
                    "triangles[{t}] refers to vertex {v} but there are {nv} vertices"
                )));
            }
            if tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2] {
                return Err(CoreError::InvalidInput(format!(
                    "triangles[{t}] repeats a vertex: {tri:?}"
                )));
            }
            if triangle_layer[t] >= n_layers {
                return Err(CoreError::InvalidInput(format!(
                    "triangle_layer[{t}] = {} is not below n_layers = {n_layers}",
                    triangle_layer[t]
                )));
            }
            let a2 = signed_area2(vertices[tri[0]], vertices[tri[1]], vertices[tri[2]]);
            if a2.is_nan() || a2 <= 0.0 {
                return Err(CoreError::Geometry(format!(
                    "triangles[{t}] = {tri:?} has non-positive signed area {} \
                     (triangles must satisfy (b-a)x(c-a) > 0)",
                    0.5 * a2
                )));
            }
        }
        // CSR of the layers using each vertex: mark (vertex, layer) pairs, then compact.
        let mut seen = vec![false; nv * n_layers.max(1)];
        for (tri, &l) in triangles.iter().zip(&triangle_layer) {
            for &v in tri {
                seen[v * n_layers + l] = true;
            }
        }
        let mut offsets = Vec::with_capacity(nv + 1);
        let mut ids = Vec::new();
        offsets.push(0);
        for v in 0..nv {
            for l in 0..n_layers {
                if seen[v * n_layers + l] {
                    ids.push(l);
                }
            }
            if ids.len() == *offsets.last().unwrap_or(&0) {
                return Err(CoreError::Geometry(format!(
                    "vertex {v} is used by no triangle"
                )));
            }
            offsets.push(ids.len());
        }
        Ok(Self {
            vertices,
            triangles,
            triangle_layer,
            n_layers,
            vertex_layer_offsets: offsets,
            vertex_layer_ids: ids,
            attributes: BTreeMap::new(),
        })
    }

    /// A mesh with one layer (layer 0) holding every triangle.
    pub fn single_layer(vertices: Vec<[f64; 2]>, triangles: Vec<[usize; 3]>) -> Result<Self> {
        let n = triangles.len();
        Self::new(vertices, triangles, vec![0; n], 1)
    }

    /// Attach (or replace) a per-vertex scalar attribute, e.g. a depth or an inflation height.
    pub fn set_attribute(&mut self, name: &str, values: Vec<f64>) -> Result<()> {
        if values.len() != self.vertices.len() {
            return Err(CoreError::InvalidInput(format!(
                "attribute {name:?} has {} values but the mesh has {} vertices",
                values.len(),
                self.vertices.len()
            )));
        }
        self.attributes.insert(name.to_owned(), values);
        Ok(())
    }

    /// Vertex positions, `#V` rows of `[x, y]`.
    pub fn vertices(&self) -> &[[f64; 2]] {
        &self.vertices
    }

    /// Triangles, `#T` rows of vertex indices, each with positive signed area.
    pub fn triangles(&self) -> &[[usize; 3]] {
        &self.triangles
    }

    /// The layer of each triangle.
    pub fn triangle_layer(&self) -> &[usize] {
        &self.triangle_layer
    }

    /// Number of layers (some may hold no triangle).
    pub fn n_layers(&self) -> usize {
        self.n_layers
    }

    /// Number of vertices.
    pub fn num_vertices(&self) -> usize {
        self.vertices.len()
    }

    /// Number of triangles.
    pub fn num_triangles(&self) -> usize {
        self.triangles.len()
    }

    /// CSR offsets of the per-vertex layer lists (`#V + 1` entries): the layers of vertex
    /// `v` are `vertex_layer_ids()[offsets[v]..offsets[v + 1]]`, ascending.
    pub fn vertex_layer_offsets(&self) -> &[usize] {
        &self.vertex_layer_offsets
    }

    /// CSR values of the per-vertex layer lists (see [`Self::vertex_layer_offsets`]).
    pub fn vertex_layer_ids(&self) -> &[usize] {
        &self.vertex_layer_ids
    }

    /// The layers whose triangles use vertex `v`, ascending. More than one for a shared
    /// (stitched) vertex.
    pub fn vertex_layers(&self, v: usize) -> &[usize] {
        &self.vertex_layer_ids[self.vertex_layer_offsets[v]..self.vertex_layer_offsets[v + 1]]
    }

    /// The per-vertex scalar attributes by name.
    pub fn attributes(&self) -> &BTreeMap<String, Vec<f64>> {
        &self.attributes
    }

    /// One per-vertex attribute, if present.
    pub fn attribute(&self, name: &str) -> Option<&[f64]> {
        self.attributes.get(name).map(Vec::as_slice)
    }

    /// Indices of the triangles of layer `layer`.
    pub fn layer_triangles(&self, layer: usize) -> impl Iterator<Item = usize> + '_ {
        self.triangle_layer
            .iter()
            .enumerate()
            .filter(move |(_, &l)| l == layer)
            .map(|(t, _)| t)
    }

    /// Total area of the triangles of layer `layer`.
    pub fn layer_area(&self, layer: usize) -> f64 {
        self.layer_triangles(layer)
            .map(|t| {
                let [a, b, c] = self.triangles[t];
                0.5 * signed_area2(self.vertices[a], self.vertices[b], self.vertices[c])
            })
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_squares() -> LayeredMesh {
        // Two unit squares side by side sharing the edge x = 1.
        let v = vec![
            [0.0, 0.0],
            [1.0, 0.0],
            [1.0, 1.0],
            [0.0, 1.0],
            [2.0, 0.0],
            [2.0, 1.0],
        ];
        let t = vec![[0, 1, 2], [0, 2, 3], [1, 4, 5], [1, 5, 2]];
        LayeredMesh::new(v, t, vec![0, 0, 1, 1], 2).unwrap()
    }

    #[test]
    fn vertex_layers_are_derived_from_triangles() {
        let m = two_squares();
        assert_eq!(m.vertex_layers(0), &[0]);
        assert_eq!(m.vertex_layers(1), &[0, 1]);
        assert_eq!(m.vertex_layers(2), &[0, 1]);
        assert_eq!(m.vertex_layers(4), &[1]);
        assert_eq!(m.layer_triangles(1).collect::<Vec<_>>(), vec![2, 3]);
        assert!((m.layer_area(0) - 1.0).abs() < 1e-15);
    }

    #[test]
    fn rejects_bad_meshes() {
        let v = vec![[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [5.0, 5.0]];
        let err = LayeredMesh::single_layer(v.clone(), vec![[0, 2, 1]]).unwrap_err();
        assert!(matches!(err, CoreError::Geometry(m) if m.contains("non-positive")));
        let err = LayeredMesh::single_layer(v.clone(), vec![[0, 1, 2]]).unwrap_err();
        assert_eq!(
            err,
            CoreError::Geometry("vertex 3 is used by no triangle".into())
        );
        let err = LayeredMesh::new(v.clone(), vec![[0, 1, 7]], vec![0], 1).unwrap_err();
        assert!(matches!(err, CoreError::InvalidInput(m) if m.contains("vertex 7")));
        let err = LayeredMesh::new(v[..3].to_vec(), vec![[0, 1, 2]], vec![3], 2).unwrap_err();
        assert!(matches!(err, CoreError::InvalidInput(m) if m.contains("n_layers")));
    }

    #[test]
    fn attributes_have_one_value_per_vertex() {
        let mut m = two_squares();
        m.set_attribute("depth", vec![0.0; 6]).unwrap();
        assert_eq!(m.attribute("depth").unwrap().len(), 6);
        assert!(m.set_attribute("depth", vec![0.0; 5]).is_err());
    }
}

//! Input checks that run before spade sees anything: spade panics on intersecting
//! constraints, and a clear message naming the input beats any panic.
//!
//! Repair: exact duplicate consecutive points of a ring (including a closing point equal
//! to the first) are dropped; both input indices then map to the same output vertex.
//! Everything else that is wrong is an error.

use std::collections::HashMap;

use super::predicates::{orient, within_box};
use super::{RefineOptions, Region};
use crate::error::{CoreError, Result};

/// Which ring list a ring comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum RingKind {
    Outline,
    Hole,
}

impl RingKind {
    fn name(self) -> &'static str {
        match self {
            RingKind::Outline => "outline",
            RingKind::Hole => "holes",
        }
    }
}

/// One ring after dropping duplicate consecutive points.
#[derive(Debug, Clone)]
pub(crate) struct Ring {
    pub kind: RingKind,
    pub index: usize,
    /// First prepared vertex of the ring; the ring's vertices are `start..start + len`.
    pub start: usize,
    pub len: usize,
    /// Original (within-ring) point index of each kept vertex.
    pub orig: Vec<usize>,
}

/// A region in the form spade takes, with what is needed to name inputs in messages.
#[derive(Debug, Clone)]
pub(crate) struct Prepared {
    /// Distinct vertices: ring vertices (outline rings, then holes), then `points`.
    pub pts: Vec<[f64; 2]>,
    /// Constraint edges: every ring edge (ring by ring), then the segments.
    pub edges: Vec<[usize; 2]>,
    pub n_ring_edges: usize,
    pub rings: Vec<Ring>,
    /// Prepared index of the first of the free `points`.
    pub points_start: usize,
    /// For every input point (outline rings, holes, points, as given) its prepared vertex.
    pub input_index: Vec<usize>,
}

impl Prepared {
    fn ring_of_vertex(&self, v: usize) -> Option<&Ring> {
        self.rings
            .iter()
            .find(|r| v >= r.start && v < r.start + r.len)
    }

    fn describe_vertex(&self, v: usize) -> String {
        match self.ring_of_vertex(v) {
            Some(r) => format!("{}[{}][{}]", r.kind.name(), r.index, r.orig[v - r.start]),
            None => format!("points[{}]", v - self.points_start),
        }
    }

    fn describe_edge(&self, e: usize) -> String {
        if e < self.n_ring_edges {
            let [a, b] = self.edges[e];
            let r = self.ring_of_vertex(a).expect("ring edge has a ring");
            format!(
                "{}[{}] edge {}-{}",
                r.kind.name(),
                r.index,
                r.orig[a - r.start],
                r.orig[b - r.start]
            )
        } else {
            format!("segments[{}]", e - self.n_ring_edges)
        }
    }

    fn ring_name(r: &Ring) -> String {
        format!("{}[{}]", r.kind.name(), r.index)
    }

    fn ring_pts(&self, r: &Ring) -> &[[f64; 2]] {
        &self.pts[r.start..r.start + r.len]
    }
}

fn check_finite(what: &str, i: usize, p: [f64; 2]) -> Result<()> {
    if !(p[0].is_finite() && p[1].is_finite()) {
        return Err(CoreError::InvalidInput(format!(
            "{what}[{i}] is not finite: {p:?}"
        )));
    }
    if spade::validate_coordinate(p[0]).is_err() || spade::validate_coordinate(p[1]).is_err() {
        return Err(CoreError::InvalidInput(format!(
            "{what}[{i}] = {p:?} is outside the coordinate range spade supports \
             (|x| <= {:e}, zero or |x| >= {:e})",
            spade::MAX_ALLOWED_VALUE,
            spade::MIN_ALLOWED_VALUE
        )));
    }
    Ok(())
}

/// Check the refinement options.
pub(crate) fn check_options(options: &RefineOptions) -> Result<()> {
    let a = options.min_angle_deg;
    if !(a.is_finite() && (0.0..=35.0).contains(&a)) {
        return Err(CoreError::InvalidInput(format!(
            "min_angle_deg must be between 0 and 35 degrees (refinement does not terminate \
             for larger bounds), got {a}"
        )));
    }
    if let Some(m) = options.max_area {
        if !(m.is_finite() && m > 0.0) {
            return Err(CoreError::InvalidInput(format!(
                "max_area must be positive and finite, got {m}"
            )));
        }
    }
    Ok(())
}

/// Check a region and bring it into the form spade takes.
pub(crate) fn prepare(region: &Region) -> Result<Prepared> {
    if region.outline.is_empty() {
        return Err(CoreError::InvalidInput("outline has no polygon".into()));
    }
    let mut pts: Vec<[f64; 2]> = Vec::new();
    let mut edges: Vec<[usize; 2]> = Vec::new();
    let mut rings = Vec::new();
    let mut input_index = Vec::new();
    let ring_lists = [
        (RingKind::Outline, &region.outline),
        (RingKind::Hole, &region.holes),
    ];
    for (kind, list) in ring_lists {
        for (ri, ring) in list.iter().enumerate() {
            let name = format!("{}[{ri}]", kind.name());
            for (i, &p) in ring.iter().enumerate() {
                check_finite(&name, i, p)?;
            }
            let start = pts.len();
            let mut orig = Vec::with_capacity(ring.len());
            for (i, &p) in ring.iter().enumerate() {
                if orig.is_empty() || pts[pts.len() - 1] != p {
                    pts.push(p);
                    orig.push(i);
                }
                input_index.push(pts.len() - 1);
            }
            // A closing point equal to the first is a duplicate too.
            if orig.len() > 1 && pts[start] == pts[pts.len() - 1] {
                pts.pop();
                orig.pop();
                let n_in = input_index.len();
                input_index[n_in - 1] = start;
            }
            let len = orig.len();
            if len < 3 {
                return Err(CoreError::Geometry(format!(
                    "{name} has {len} distinct points; a polygon needs at least 3"
                )));
            }
            let rp = &pts[start..];
            if (2..len).all(|k| orient(rp[0], rp[1], rp[k]) == 0) {
                return Err(CoreError::Geometry(format!(
                    "{name} has zero area (all its points are collinear)"
                )));
            }
            for k in 0..len {
                edges.push([start + k, start + (k + 1) % len]);
            }
            rings.push(Ring {
                kind,
                index: ri,
                start,
                len,
                orig,
            });
        }
    }
    let n_ring_edges = edges.len();
    let points_start = pts.len();
    for (i, &p) in region.points.iter().enumerate() {
        check_finite("points", i, p)?;
        input_index.push(pts.len());
        pts.push(p);
    }
    let n_points = region.points.len();
    let mut seen_segments = HashMap::new();
    for (s, &[a, b]) in region.segments.iter().enumerate() {
        if a >= n_points || b >= n_points {
            return Err(CoreError::InvalidInput(format!(
                "segments[{s}] = [{a}, {b}] refers to a point that does not exist \
                 (there are {n_points} points)"
            )));
        }
        if a == b {
            return Err(CoreError::InvalidInput(format!(
                "segments[{s}] = [{a}, {b}] joins a point to itself"
            )));
        }
        if let Some(t) = seen_segments.insert((a.min(b), a.max(b)), s) {
            return Err(CoreError::InvalidInput(format!(
                "segments[{s}] repeats segments[{t}]"
            )));
        }
        edges.push([points_start + a, points_start + b]);
    }
    let prep = Prepared {
        pts,
        edges,
        n_ring_edges,
        rings,
        points_start,
        input_index,
    };
    check_coincident(&prep)?;
    check_intersections(&prep)?;
    check_containment(&prep)?;
    Ok(prep)
}

/// Key of a position for exact comparison (`-0.0` and `0.0` are the same place).
pub(crate) fn position_key(p: [f64; 2]) -> (u64, u64) {
    ((p[0] + 0.0).to_bits(), (p[1] + 0.0).to_bits())
}

fn check_coincident(prep: &Prepared) -> Result<()> {
    let mut at: HashMap<(u64, u64), usize> = HashMap::with_capacity(prep.pts.len());
    for (v, &p) in prep.pts.iter().enumerate() {
        if let Some(u) = at.insert(position_key(p), v) {
            let (ru, rv) = (prep.ring_of_vertex(u), prep.ring_of_vertex(v));
            let msg = match (ru, rv) {
                (Some(a), Some(b)) if a.kind == b.kind && a.index == b.index => format!(
                    "{} intersects itself: {} and {} are the same point {p:?}",
                    Prepared::ring_name(a),
                    prep.describe_vertex(u),
                    prep.describe_vertex(v)
                ),
                _ => format!(
                    "{} and {} are the same point {p:?}",
                    prep.describe_vertex(u),
                    prep.describe_vertex(v)
                ),
            };
            return Err(CoreError::Geometry(msg));
        }
    }
    Ok(())
}

/// An edge, or a single point (for `a == b`), in the sweep.
struct Item {
    a: usize,
    b: usize,
    /// Edge index, or `usize::MAX` for a point.
    edge: usize,
    lo: [f64; 2],
    hi: [f64; 2],
}

#[derive(Debug, Clone, Copy)]
enum Contact {
    Cross,
    Touch,
    Overlap,
}

fn edge_contact(prep: &Prepared, e: &Item, f: &Item) -> Option<Contact> {
    let p = &prep.pts;
    let shared: Vec<usize> = [e.a, e.b]
        .into_iter()
        .filter(|v| *v == f.a || *v == f.b)
        .collect();
    match shared.len() {
        2 => Some(Contact::Overlap),
        1 => {
            let c = shared[0];
            let u = if e.a == c { e.b } else { e.a };
            let w = if f.a == c { f.b } else { f.a };
            let (pc, pu, pw) = (p[c], p[u], p[w]);
            let dot = (pu[0] - pc[0]) * (pw[0] - pc[0]) + (pu[1] - pc[1]) * (pw[1] - pc[1]);
            (orient(pc, pu, pw) == 0 && dot > 0.0).then_some(Contact::Overlap)
        }
        _ => {
            let (a, b, c, d) = (p[e.a], p[e.b], p[f.a], p[f.b]);
            let (o1, o2) = (orient(a, b, c), orient(a, b, d));
            let (o3, o4) = (orient(c, d, a), orient(c, d, b));
            if o1 * o2 < 0 && o3 * o4 < 0 {
                return Some(Contact::Cross);
            }
            let collinear_overlap = o1 == 0 && o2 == 0;
            let touch = (o1 == 0 && within_box(a, b, c))
                || (o2 == 0 && within_box(a, b, d))
                || (o3 == 0 && within_box(c, d, a))
                || (o4 == 0 && within_box(c, d, b));
            match (touch, collinear_overlap) {
                (true, true) => Some(Contact::Overlap),
                (true, false) => Some(Contact::Touch),
                _ => None,
            }
        }
    }
}

fn check_intersections(prep: &Prepared) -> Result<()> {
    let mut items: Vec<Item> = Vec::with_capacity(prep.edges.len() + prep.pts.len());
    let bbox = |a: [f64; 2], b: [f64; 2]| {
        (
            [a[0].min(b[0]), a[1].min(b[1])],
            [a[0].max(b[0]), a[1].max(b[1])],
        )
    };
    for (e, &[a, b]) in prep.edges.iter().enumerate() {
        let (lo, hi) = bbox(prep.pts[a], prep.pts[b]);
        items.push(Item {
            a,
            b,
            edge: e,
            lo,
            hi,
        });
    }
    for v in prep.points_start..prep.pts.len() {
        let p = prep.pts[v];
        items.push(Item {
            a: v,
            b: v,
            edge: usize::MAX,
            lo: p,
            hi: p,
        });
    }
    items.sort_by(|x, y| x.lo[0].total_cmp(&y.lo[0]));
    for i in 0..items.len() {
        let e = &items[i];
        for f in &items[i + 1..] {
            if f.lo[0] > e.hi[0] {
                break;
            }
            if f.lo[1] > e.hi[1] || f.hi[1] < e.lo[1] {
                continue;
            }
            let (e, f) = if e.edge == usize::MAX { (f, e) } else { (e, f) };
            if e.edge == usize::MAX {
                continue; // two points: distinct by check_coincident
            }
            if f.edge == usize::MAX {
                let v = f.a;
                if v == e.a || v == e.b {
                    continue;
                }
                let p = &prep.pts;
                if orient(p[e.a], p[e.b], p[v]) == 0 && within_box(p[e.a], p[e.b], p[v]) {
                    return Err(CoreError::Geometry(format!(
                        "{} lies on {}",
                        prep.describe_vertex(v),
                        prep.describe_edge(e.edge)
                    )));
                }
                continue;
            }
            if let Some(contact) = edge_contact(prep, e, f) {
                return Err(intersection_error(prep, e.edge, f.edge, contact));
            }
        }
    }
    Ok(())
}

fn intersection_error(prep: &Prepared, e: usize, f: usize, contact: Contact) -> CoreError {
    let (e, f) = (e.min(f), e.max(f));
    let verb = match contact {
        Contact::Cross => "cross",
        Contact::Touch => "touch",
        Contact::Overlap => "overlap",
    };
    let ring_of = |e: usize| {
        (e < prep.n_ring_edges)
            .then(|| prep.ring_of_vertex(prep.edges[e][0]))
            .flatten()
    };
    let msg = match (ring_of(e), ring_of(f)) {
        (Some(a), Some(b)) if a.kind == b.kind && a.index == b.index => format!(
            "{} intersects itself: {} and {} {verb}",
            Prepared::ring_name(a),
            prep.describe_edge(e),
            prep.describe_edge(f)
        ),
        _ => format!(
            "{} and {} {verb}",
            prep.describe_edge(e),
            prep.describe_edge(f)
        ),
    };
    CoreError::Geometry(msg)
}

/// Even-odd test of `p` against a ring; `p` must not lie on the ring (checked before).
pub(crate) fn inside_ring(ring: &[[f64; 2]], p: [f64; 2]) -> bool {
    let mut inside = false;
    let n = ring.len();
    for i in 0..n {
        let (a, b) = (ring[i], ring[(i + 1) % n]);
        if (a[1] <= p[1]) != (b[1] <= p[1]) {
            // The edge straddles the horizontal line through p; is p left of it?
            let o = orient(a, b, p);
            if (b[1] > a[1] && o > 0) || (b[1] < a[1] && o < 0) {
                inside = !inside;
            }
        }
    }
    inside
}

fn check_containment(prep: &Prepared) -> Result<()> {
    let outlines: Vec<&Ring> = prep
        .rings
        .iter()
        .filter(|r| r.kind == RingKind::Outline)
        .collect();
    let holes: Vec<&Ring> = prep
        .rings
        .iter()
        .filter(|r| r.kind == RingKind::Hole)
        .collect();
    for a in &outlines {
        let p = prep.pts[a.start];
        if let Some(b) = outlines
            .iter()
            .find(|b| b.index != a.index && inside_ring(prep.ring_pts(b), p))
        {
            return Err(CoreError::Geometry(format!(
                "outline[{}] lies inside outline[{}]; nested polygons are not supported \
                 (give inner boundaries as holes)",
                a.index, b.index
            )));
        }
    }
    for h in &holes {
        let p = prep.pts[h.start];
        if !outlines.iter().any(|o| inside_ring(prep.ring_pts(o), p)) {
            return Err(CoreError::Geometry(format!(
                "holes[{}] is not inside the outline",
                h.index
            )));
        }
        if let Some(k) = holes
            .iter()
            .find(|k| k.index != h.index && inside_ring(prep.ring_pts(k), p))
        {
            return Err(CoreError::Geometry(format!(
                "holes[{}] lies inside holes[{}]; nested holes are not supported",
                h.index, k.index
            )));
        }
    }
    for v in prep.points_start..prep.pts.len() {
        let p = prep.pts[v];
        let i = v - prep.points_start;
        if !outlines.iter().any(|o| inside_ring(prep.ring_pts(o), p)) {
            return Err(CoreError::Geometry(format!(
                "points[{i}] = {p:?} lies outside the outline"
            )));
        }
        if let Some(h) = holes.iter().find(|h| inside_ring(prep.ring_pts(h), p)) {
            return Err(CoreError::Geometry(format!(
                "points[{i}] = {p:?} lies inside holes[{}]",
                h.index
            )));
        }
    }
    Ok(())
}

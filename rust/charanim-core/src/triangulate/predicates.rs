//! Exact orientation test used by the input checks, so that "do these edges touch?" has
//! one answer, agreeing with spade's own robust predicates. A floating-point filter
//! answers almost every call; near-degenerate cases fall back to exact expansion
//! arithmetic (Shewchuk 1997, "Adaptive precision floating-point arithmetic").

#[inline]
fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let x = a + b;
    let bv = x - a;
    let av = x - bv;
    (x, (a - av) + (b - bv))
}

#[inline]
fn two_product(a: f64, b: f64) -> (f64, f64) {
    let x = a * b;
    (x, a.mul_add(b, -x))
}

/// Add `b` to the non-overlapping expansion `e` (increasing magnitude), exactly.
fn grow_expansion(e: &mut Vec<f64>, b: f64) {
    let mut q = b;
    let mut out = Vec::with_capacity(e.len() + 1);
    for &ei in e.iter() {
        let (s, h) = two_sum(q, ei);
        if h != 0.0 {
            out.push(h);
        }
        q = s;
    }
    out.push(q);
    *e = out;
}

/// Sign of `(b - a) × (c - a)`: `1` when `a, b, c` turn counter-clockwise (y up),
/// `-1` clockwise, `0` exactly collinear.
pub(crate) fn orient(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> i8 {
    let left = (a[0] - c[0]) * (b[1] - c[1]);
    let right = (a[1] - c[1]) * (b[0] - c[0]);
    let det = left - right;
    // Shewchuk's ccwerrboundA.
    let bound = 3.330_669_073_875_471_6e-16 * (left.abs() + right.abs());
    if det > bound {
        return 1;
    }
    if -det > bound {
        return -1;
    }
    exact_sign(a, b, c)
}

fn exact_sign(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> i8 {
    // Each difference is exact as a two-term expansion; the products of two two-term
    // expansions are exact as eight terms; their exact sum decides the sign.
    let d = |p: f64, q: f64| two_sum(p, -q);
    let (acx1, acx0) = d(a[0], c[0]);
    let (bcy1, bcy0) = d(b[1], c[1]);
    let (acy1, acy0) = d(a[1], c[1]);
    let (bcx1, bcx0) = d(b[0], c[0]);
    let mut e = Vec::with_capacity(20);
    for (x, y, sign) in [
        (acx1, bcy1, 1.0),
        (acx1, bcy0, 1.0),
        (acx0, bcy1, 1.0),
        (acx0, bcy0, 1.0),
        (acy1, bcx1, -1.0),
        (acy1, bcx0, -1.0),
        (acy0, bcx1, -1.0),
        (acy0, bcx0, -1.0),
    ] {
        let (p1, p0) = two_product(x, y);
        grow_expansion(&mut e, sign * p0);
        grow_expansion(&mut e, sign * p1);
    }
    match e.iter().rev().find(|&&v| v != 0.0) {
        Some(&v) if v > 0.0 => 1,
        Some(_) => -1,
        None => 0,
    }
}

/// `p` lies on the closed segment `ab`, given that the three points are collinear.
#[inline]
pub(crate) fn within_box(a: [f64; 2], b: [f64; 2], p: [f64; 2]) -> bool {
    p[0] >= a[0].min(b[0])
        && p[0] <= a[0].max(b[0])
        && p[1] >= a[1].min(b[1])
        && p[1] <= a[1].max(b[1])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orientation_signs() {
        assert_eq!(orient([0.0, 0.0], [1.0, 0.0], [0.0, 1.0]), 1);
        assert_eq!(orient([0.0, 0.0], [0.0, 1.0], [1.0, 0.0]), -1);
        assert_eq!(orient([0.0, 0.0], [1.0, 1.0], [2.0, 2.0]), 0);
    }

    #[test]
    fn exact_on_near_degenerate_input() {
        // Points on the line y = x, perturbed by one ulp: the naive determinant is
        // dominated by rounding, the exact sign is not.
        let a = [0.5, 0.5];
        let b = [12.0, 12.0];
        let c = [24.0, 24.0];
        assert_eq!(orient(a, b, c), 0);
        let c_up = [24.0, f64::from_bits(24.0f64.to_bits() + 1)];
        assert_eq!(orient(a, b, c_up), 1);
        let c_dn = [24.0, f64::from_bits(24.0f64.to_bits() - 1)];
        assert_eq!(orient(a, b, c_dn), -1);
        assert_eq!(
            orient([0.1, 0.1], [0.3, 0.3], [0.7, 0.7]),
            exact_sign([0.1, 0.1], [0.3, 0.3], [0.7, 0.7])
        );
    }
}

//! Support polygons (docs/ALGORITHMS.md 2.3): the convex hull of the stance feet in the terrain
//! plane as linear inequalities, one per edge, `normal . p + offset >= 0` with `normal` the unit
//! inward normal [2-15].
//!
//! Degenerate supports are part of the design:
//!
//! - three or four feet that are not collinear: their convex hull ([`SupportKind::Polygon`]),
//!   shrunk toward its centre by `margin` (each edge moves inward by exactly `margin`). A polygon
//!   too small for the margin shrinks by at most 90 % of its inradius instead (the largest
//!   margin that keeps a polygon with positive area), so it never vanishes;
//! - feet that are collinear (two feet, or three or four on one line; within
//!   [`GEOMETRY_TOLERANCE`]): a thin rectangle around the segment between the two extreme
//!   feet, half width `line_half_width`, extended by `line_half_width` beyond each end
//!   ([`SupportKind::Line`]);
//! - one foot, or several coincident ones: a regular `point_sides`-gon of circumradius
//!   `point_radius` centred on the foot, first vertex in +x ([`SupportKind::Point`]);
//! - no foot: [`SupportKind::Flight`], no vertices, no edges, contains nothing.
//!
//! The margin is applied to real polygons only, not to lines and points. Vertices are
//! counter-clockwise; `edges[i]` is the edge from `vertices[i]` to `vertices[i + 1]` (cyclic).

use nalgebra::Vector2;

/// Points closer than this (metres) are coincident; feet within this distance of a line are
/// collinear.
pub const GEOMETRY_TOLERANCE: f64 = 1e-9;
/// Most sides a point support may have (larger `point_sides` are clamped).
pub const MAX_POINT_SIDES: usize = 256;
/// A polygon never shrinks by more than this fraction of its inradius.
pub const MAX_MARGIN_FRACTION_OF_INRADIUS: f64 = 0.9;

/// What kind of support a polygon stands for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SupportKind {
    /// Three or more feet, not collinear.
    Polygon,
    /// Two feet, or collinear feet: a thin rectangle around the segment.
    Line,
    /// One foot: a small regular polygon around it.
    Point,
    /// No foot on the ground.
    Flight,
}

/// One edge as a half-plane: `normal . p + offset >= 0` inside; `normal` unit and inward.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Edge {
    pub normal: Vector2<f64>,
    pub offset: f64,
}

impl Edge {
    /// The signed distance of `p` from the edge's line, positive inside.
    pub fn value(&self, p: &Vector2<f64>) -> f64 {
        self.normal.dot(p) + self.offset
    }
}

/// Sizes used to turn feet into a support polygon.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PolygonOptions {
    /// Safety margin shrinking a real polygon toward its centre, metres (default 0.02).
    pub margin: f64,
    /// Half width of the rectangle around a two-foot line, metres (default 0.0025).
    pub line_half_width: f64,
    /// Circumradius of the polygon around a single foot, metres (default 0.05).
    pub point_radius: f64,
    /// Number of sides of the polygon around a single foot (default 8, range 3..=256).
    pub point_sides: usize,
}

impl Default for PolygonOptions {
    fn default() -> Self {
        PolygonOptions {
            margin: 0.02,
            line_half_width: 0.0025,
            point_radius: 0.05,
            point_sides: 8,
        }
    }
}

impl PolygonOptions {
    /// Checks: margin finite and `>= 0`; half width and radius finite and `> 0`; sides in
    /// `3..=MAX_POINT_SIDES`.
    pub fn validate(&self) -> Result<(), super::GaitError> {
        let bad = |name, value, expected| {
            Err(super::GaitError::InvalidOption {
                name,
                value,
                expected,
            })
        };
        if !self.margin.is_finite() || self.margin < 0.0 {
            return bad("margin", self.margin, "a finite length >= 0 m");
        }
        if !self.line_half_width.is_finite() || self.line_half_width <= 0.0 {
            return bad(
                "line_half_width",
                self.line_half_width,
                "a finite length > 0 m",
            );
        }
        if !self.point_radius.is_finite() || self.point_radius <= 0.0 {
            return bad("point_radius", self.point_radius, "a finite length > 0 m");
        }
        if !(3..=MAX_POINT_SIDES).contains(&self.point_sides) {
            return bad(
                "point_sides",
                self.point_sides as f64,
                "an integer from 3 to 256",
            );
        }
        Ok(())
    }

    /// The options with every invalid value replaced: a bad margin by 0, a bad half width or
    /// radius by its default, the number of sides clamped into `3..=MAX_POINT_SIDES`.
    pub fn sanitized(&self) -> PolygonOptions {
        let d = PolygonOptions::default();
        let pos = |x: f64, dflt: f64| if x.is_finite() && x > 0.0 { x } else { dflt };
        PolygonOptions {
            margin: if self.margin.is_finite() && self.margin > 0.0 {
                self.margin
            } else {
                0.0
            },
            line_half_width: pos(self.line_half_width, d.line_half_width),
            point_radius: pos(self.point_radius, d.point_radius),
            point_sides: self.point_sides.clamp(3, MAX_POINT_SIDES),
        }
    }
}

/// A convex support region as counter-clockwise vertices and inward half-planes.
#[derive(Clone, Debug, PartialEq)]
pub struct SupportPolygon {
    pub kind: SupportKind,
    /// Counter-clockwise vertices.
    pub vertices: Vec<Vector2<f64>>,
    /// `edges[i]` runs from `vertices[i]` to `vertices[(i + 1) % n]`.
    pub edges: Vec<Edge>,
}

fn cross(o: &Vector2<f64>, a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
    (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x)
}

/// Convex hull, counter-clockwise, without duplicate or collinear vertices (monotone chain).
fn convex_hull(points: &mut [Vector2<f64>]) -> Vec<Vector2<f64>> {
    points.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    if points.len() < 2 {
        // Each chain's closing pop would leave a single foot with an empty hull.
        return points.to_vec();
    }
    let mut hull: Vec<Vector2<f64>> = Vec::with_capacity(points.len() + 1);
    let turns_left = |o: &Vector2<f64>, a: &Vector2<f64>, b: &Vector2<f64>| {
        let tol = 1e-12 * (a - o).norm() * (b - o).norm();
        cross(o, a, b) > tol
    };
    let n = points.len();
    for pass in 0..2 {
        let floor = hull.len();
        for k in 0..n {
            let p = &points[if pass == 0 { k } else { n - 1 - k }];
            while hull.len() >= floor + 2 {
                let m = hull.len();
                if turns_left(&hull[m - 2], &hull[m - 1], p) {
                    break;
                }
                hull.pop();
            }
            hull.push(*p);
        }
        hull.pop(); // the last point of each chain starts the other
    }
    hull
}

/// Half-planes of a counter-clockwise convex polygon, `edges[i]` from `v[i]` to `v[i+1]`.
fn edges_from_ccw(v: &[Vector2<f64>]) -> Vec<Edge> {
    let n = v.len();
    (0..n)
        .map(|i| {
            let d = v[(i + 1) % n] - v[i];
            let len = d.norm();
            let normal = if len > 0.0 {
                Vector2::new(-d.y, d.x) / len
            } else {
                Vector2::zeros()
            };
            Edge {
                normal,
                offset: -normal.dot(&v[i]),
            }
        })
        .collect()
}

fn shoelace(v: &[Vector2<f64>]) -> f64 {
    shoelace_by(v.len(), |i| v[i])
}

fn shoelace_by(n: usize, at: impl Fn(usize) -> Vector2<f64>) -> f64 {
    if n < 3 {
        return 0.0;
    }
    let o = at(0);
    let mut a = 0.0;
    for i in 1..n - 1 {
        a += cross(&o, &at(i), &at(i + 1));
    }
    0.5 * a
}

/// The polygon `(vertices, edges)` with every edge moved inward by `m`, or `None` when that
/// leaves no polygon with three distinct vertices. Edges keep their exact normals and get
/// offsets reduced by exactly `m`; edges that disappear are dropped.
fn shrink(
    vertices: &[Vector2<f64>],
    edges: &[Edge],
    m: f64,
) -> Option<(Vec<Vector2<f64>>, Vec<Edge>)> {
    // Each vertex carries the label of the (shifted) half-plane of the edge leaving it.
    let mut poly: Vec<(Vector2<f64>, usize)> =
        vertices.iter().copied().zip(0..edges.len()).collect();
    let mut next: Vec<(Vector2<f64>, usize)> = Vec::with_capacity(poly.len() + edges.len());
    for (h, e) in edges.iter().enumerate() {
        let f = |p: &Vector2<f64>| e.value(p) - m;
        next.clear();
        let n = poly.len();
        for i in 0..n {
            let (p, lp) = poly[i];
            let (q, _) = poly[(i + 1) % n];
            let (fp, fq) = (f(&p), f(&q));
            let p_in = fp >= 0.0;
            let q_in = fq >= 0.0;
            if p_in {
                next.push((p, lp));
            }
            if p_in != q_in {
                let t = fp / (fp - fq);
                let x = p + (q - p) * t;
                // Leaving: the boundary continues along the clip line; entering: along p's edge.
                next.push((x, if p_in { h } else { lp }));
            }
        }
        std::mem::swap(&mut poly, &mut next);
        if poly.len() < 3 {
            return None;
        }
    }
    // Remove vertices that coincide with their successor (their edge has no length).
    let mut i = 0;
    while poly.len() >= 3 && i < poly.len() {
        let j = (i + 1) % poly.len();
        if (poly[j].0 - poly[i].0).norm() <= GEOMETRY_TOLERANCE {
            poly.remove(i);
        } else {
            i += 1;
        }
    }
    if poly.len() < 3 || shoelace_by(poly.len(), |i| poly[i].0) <= 0.0 {
        return None;
    }
    let verts = poly.iter().map(|x| x.0).collect();
    let edges = poly
        .iter()
        .map(|&(_, l)| Edge {
            normal: edges[l].normal,
            offset: edges[l].offset - m,
        })
        .collect();
    Some((verts, edges))
}

impl SupportPolygon {
    /// The flight "polygon": no vertices, no edges, contains nothing.
    pub fn flight() -> SupportPolygon {
        SupportPolygon {
            kind: SupportKind::Flight,
            vertices: Vec::new(),
            edges: Vec::new(),
        }
    }

    /// The support polygon of the feet `points` (terrain-plane coordinates, metres); see the
    /// module docs for the degenerate cases. Non-finite points are ignored; invalid options are
    /// replaced as by [`PolygonOptions::sanitized`]. Never panics.
    pub fn from_feet(points: &[Vector2<f64>], options: &PolygonOptions) -> SupportPolygon {
        let opt = options.sanitized();
        let mut pts: Vec<Vector2<f64>> = points
            .iter()
            .filter(|p| p.x.is_finite() && p.y.is_finite())
            .copied()
            .collect();
        if pts.is_empty() {
            return SupportPolygon::flight();
        }
        let hull = convex_hull(&mut pts);

        // Diameter pair of the hull.
        let (mut a, mut b, mut diam) = (hull[0], hull[0], 0.0);
        for (i, p) in hull.iter().enumerate() {
            for q in &hull[i + 1..] {
                let d = (q - p).norm();
                if d > diam {
                    (a, b, diam) = (*p, *q, d);
                }
            }
        }
        if diam <= GEOMETRY_TOLERANCE {
            let c = pts.iter().sum::<Vector2<f64>>() / pts.len() as f64;
            return SupportPolygon::point(c, opt.point_radius, opt.point_sides);
        }
        let thickness = hull
            .iter()
            .map(|v| cross(&a, &b, v).abs() / diam)
            .fold(0.0, f64::max);
        if thickness <= GEOMETRY_TOLERANCE || hull.len() < 3 {
            return SupportPolygon::line(a, b, opt.line_half_width);
        }

        let edges = edges_from_ccw(&hull);
        let m = opt.margin;
        if m > 0.0 {
            let trial = m / MAX_MARGIN_FRACTION_OF_INRADIUS;
            let m_eff = if shrink(&hull, &edges, trial).is_some() {
                m
            } else {
                // Bisection for the inradius: the largest shrink that leaves a polygon.
                let (mut lo, mut hi) = (0.0, trial);
                for _ in 0..64 {
                    let mid = 0.5 * (lo + hi);
                    if shrink(&hull, &edges, mid).is_some() {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                MAX_MARGIN_FRACTION_OF_INRADIUS * lo
            };
            if m_eff > 0.0 {
                if let Some((vertices, edges)) = shrink(&hull, &edges, m_eff) {
                    return SupportPolygon {
                        kind: SupportKind::Polygon,
                        vertices,
                        edges,
                    };
                }
            }
        }
        SupportPolygon {
            kind: SupportKind::Polygon,
            vertices: hull,
            edges,
        }
    }

    /// The thin rectangle around the segment `a`-`b`: half width `h`, extended by `h` at both
    /// ends.
    fn line(a: Vector2<f64>, b: Vector2<f64>, h: f64) -> SupportPolygon {
        let d = b - a;
        let u = d / d.norm();
        let w = Vector2::new(-u.y, u.x);
        let vertices = vec![
            a - u * h - w * h,
            b + u * h - w * h,
            b + u * h + w * h,
            a - u * h + w * h,
        ];
        let edges = edges_from_ccw(&vertices);
        SupportPolygon {
            kind: SupportKind::Line,
            vertices,
            edges,
        }
    }

    /// The regular `n`-gon of circumradius `r` around `c`, first vertex in the +x direction.
    fn point(c: Vector2<f64>, r: f64, n: usize) -> SupportPolygon {
        let vertices: Vec<Vector2<f64>> = (0..n)
            .map(|i| {
                let th = std::f64::consts::TAU * i as f64 / n as f64;
                c + Vector2::new(th.cos(), th.sin()) * r
            })
            .collect();
        let edges = edges_from_ccw(&vertices);
        SupportPolygon {
            kind: SupportKind::Point,
            vertices,
            edges,
        }
    }

    /// Whether this is a flight phase (no support).
    pub fn is_flight(&self) -> bool {
        self.kind == SupportKind::Flight
    }

    /// Whether `p` lies in the (closed) polygon. False for flight and for non-finite `p`.
    pub fn contains(&self, p: &Vector2<f64>) -> bool {
        self.signed_distance(p) >= 0.0
    }

    /// `min_i (normal_i . p + offset_i)`: positive inside, where it is the Euclidean distance to
    /// the boundary; negative outside, where its magnitude is at most the Euclidean distance.
    /// `-inf` for flight and for non-finite `p`.
    pub fn signed_distance(&self, p: &Vector2<f64>) -> f64 {
        if self.edges.is_empty() || !p.x.is_finite() || !p.y.is_finite() {
            return f64::NEG_INFINITY;
        }
        self.edges
            .iter()
            .map(|e| e.value(p))
            .fold(f64::INFINITY, f64::min)
    }

    /// Area in square metres (0 for flight).
    pub fn area(&self) -> f64 {
        shoelace(&self.vertices).abs()
    }

    /// Area centroid (for a line the segment's midpoint, for a point the foot); `None` for
    /// flight.
    pub fn centroid(&self) -> Option<Vector2<f64>> {
        let v = &self.vertices;
        if v.is_empty() {
            return None;
        }
        let mean = v.iter().sum::<Vector2<f64>>() / v.len() as f64;
        let a = shoelace(v);
        if a.abs() <= 1e-18 || !a.is_finite() {
            return Some(mean);
        }
        // Relative to the mean, for accuracy far from the origin.
        let n = v.len();
        let mut c = Vector2::zeros();
        for i in 0..n {
            let p = v[i] - mean;
            let q = v[(i + 1) % n] - mean;
            let k = p.x * q.y - q.x * p.y;
            c += (p + q) * k;
        }
        Some(mean + c / (6.0 * a))
    }

    /// Whether the two closed convex regions intersect (touching counts, within
    /// [`GEOMETRY_TOLERANCE`]), by the separating axis theorem on both polygons' edge normals.
    /// A flight support overlaps nothing.
    pub fn overlaps(&self, other: &SupportPolygon) -> bool {
        if self.is_flight() || other.is_flight() || self.edges.is_empty() || other.edges.is_empty()
        {
            return false;
        }
        let separates = |edges: &[Edge], verts: &[Vector2<f64>]| {
            edges.iter().any(|e| {
                verts
                    .iter()
                    .map(|v| e.value(v))
                    .fold(f64::NEG_INFINITY, f64::max)
                    < -GEOMETRY_TOLERANCE
            })
        };
        !separates(&self.edges, &other.vertices) && !separates(&other.edges, &self.vertices)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64) -> Vector2<f64> {
        Vector2::new(x, y)
    }

    #[test]
    fn hull_drops_interior_duplicate_and_collinear_points() {
        let mut pts = vec![
            v(1.0, 1.0),
            v(0.0, 0.0),
            v(0.5, 0.5),
            v(1.0, 0.0),
            v(0.0, 1.0),
            v(0.0, 0.0),
            v(0.5, 0.0),
        ];
        let h = convex_hull(&mut pts);
        assert_eq!(h, vec![v(0.0, 0.0), v(1.0, 0.0), v(1.0, 1.0), v(0.0, 1.0)]);
    }

    #[test]
    fn shrink_keeps_exact_normals() {
        let sq = vec![v(0.0, 0.0), v(1.0, 0.0), v(1.0, 1.0), v(0.0, 1.0)];
        let e = edges_from_ccw(&sq);
        let (vs, es) = shrink(&sq, &e, 0.1).expect("fits");
        assert_eq!(vs.len(), 4);
        for (a, b) in es.iter().zip(e.iter()) {
            assert_eq!(a.normal, b.normal);
            assert!((a.offset - (b.offset - 0.1)).abs() < 1e-15);
        }
        assert!(shrink(&sq, &e, 0.6).is_none());
    }

    #[test]
    fn tiny_triangle_keeps_positive_area() {
        let p = SupportPolygon::from_feet(
            &[v(0.0, 0.0), v(0.03, 0.0), v(0.0, 0.03)],
            &PolygonOptions::default(),
        );
        assert_eq!(p.kind, SupportKind::Polygon);
        assert!(p.area() > 0.0);
        assert!(p.area() < 0.03 * 0.03 / 2.0);
    }
}

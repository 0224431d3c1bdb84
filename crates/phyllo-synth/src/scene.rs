//! Scenes: objects placed in the world, a light, and a bounding-volume hierarchy for rays.
//!
//! World frame: X east, Y north, Z up, millimetres (DESIGN.md §3).

use nalgebra::{Isometry3, Point3, Vector3};
use serde::{Deserialize, Serialize};

use crate::shape::Shape;
use crate::texture::{Albedo, Texture};

/// What an object is, for the ground-truth table.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Kind {
    /// A leaf or leaflet.
    Leaf,
    /// A leaf disc or paper disc.
    Disc,
    /// A chessboard target.
    Chessboard,
    /// The horizontal reference plate.
    Reference,
    /// Ground, background, plate body, water.
    Background,
}

/// An object: a shape with a texture, placed by `world_from_object`.
#[derive(Clone, Debug, PartialEq)]
pub struct Object {
    /// Label in the label map (1..=65535; 0 is "nothing").
    pub id: u16,
    /// Name in the ground-truth table.
    pub name: String,
    /// Role.
    pub kind: Kind,
    /// Geometry in the object's frame.
    pub shape: Shape,
    /// Appearance, bound to the surface coordinates.
    pub texture: Texture,
    /// Pose of the object frame in the world.
    pub world_from_object: Isometry3<f64>,
}

/// Directional light plus ambient light.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Light {
    /// Direction toward the light, world frame (need not be unit).
    pub toward_light: [f64; 3],
    /// Share of the light that is ambient, on [0, 1].
    pub ambient: f64,
    /// Whether objects cast shadows.
    pub shadows: bool,
}

impl Default for Light {
    fn default() -> Self {
        Self {
            toward_light: [0.3, -0.4, 1.0],
            ambient: 0.35,
            shadows: true,
        }
    }
}

/// A scene: objects, light, and the colour where rays escape.
#[derive(Clone, Debug)]
pub struct Scene {
    /// The objects.
    pub objects: Vec<Object>,
    /// The light.
    pub light: Light,
    /// Albedo where a ray hits nothing.
    pub background: Albedo,
    bvh: Bvh,
    /// Per object: `object_from_world` and tight local bounds, for cheap rejection.
    local: Vec<(Isometry3<f64>, Aabb)>,
}

/// A world-space hit.
#[derive(Clone, Copy, Debug)]
pub struct Hit {
    /// Ray parameter.
    pub t: f64,
    /// Index of the object in [`Scene::objects`].
    pub object: usize,
    /// Surface coordinates (mm).
    pub uv: [f64; 2],
    /// Front normal, world frame (unit).
    pub normal_world: Vector3<f64>,
}

#[derive(Clone, Copy, Debug)]
struct Aabb {
    lo: [f64; 3],
    hi: [f64; 3],
}

impl Aabb {
    fn union(a: &Aabb, b: &Aabb) -> Aabb {
        Aabb {
            lo: std::array::from_fn(|k| a.lo[k].min(b.lo[k])),
            hi: std::array::from_fn(|k| a.hi[k].max(b.hi[k])),
        }
    }

    /// Slab test: does the ray meet the box before `t_max`?
    fn hit(&self, o: &[f64; 3], inv_d: &[f64; 3], t_max: f64) -> bool {
        self.entry(o, inv_d, t_max).is_some()
    }

    /// Slab test: the ray parameter where it enters the box, if before `t_max`.
    fn entry(&self, o: &[f64; 3], inv_d: &[f64; 3], t_max: f64) -> Option<f64> {
        let (mut t0, mut t1) = (0.0f64, t_max);
        for k in 0..3 {
            let (a, b) = (
                (self.lo[k] - o[k]) * inv_d[k],
                (self.hi[k] - o[k]) * inv_d[k],
            );
            let (a, b) = if a <= b { (a, b) } else { (b, a) };
            // NaN (0 · inf for a ray in the slab plane) counts as inside the slab.
            if a.is_finite() || a == f64::INFINITY {
                t0 = t0.max(a);
            }
            if b.is_finite() || b == f64::NEG_INFINITY {
                t1 = t1.min(b);
            }
            if t0 > t1 {
                return None;
            }
        }
        Some(t0)
    }
}

#[derive(Clone, Debug)]
enum Node {
    Leaf {
        bounds: Aabb,
        objects: Vec<usize>,
    },
    Inner {
        bounds: Aabb,
        left: Box<Node>,
        right: Box<Node>,
    },
}

impl Node {
    fn bounds(&self) -> &Aabb {
        match self {
            Node::Leaf { bounds, .. } | Node::Inner { bounds, .. } => bounds,
        }
    }
}

/// Objects per BVH leaf.
const BVH_LEAF_SIZE: usize = 4;

#[derive(Clone, Debug)]
struct Bvh {
    root: Option<Node>,
    /// Objects far larger than the rest (ground, background walls): tested on every ray
    /// rather than inflating every box of the tree.
    large: Vec<usize>,
}

/// The object's local bounds, padded a little so the slab test never meets a
/// zero-thickness box (a flat shape) edge-on.
fn padded_local_bounds(o: &Object) -> Aabb {
    let (lo, hi) = o.shape.local_bounds();
    let pad = 1e-6
        * (1.0
            + lo.iter()
                .chain(hi.iter())
                .fold(0.0f64, |m, v| m.max(v.abs())));
    Aabb {
        lo: lo.map(|v| v - pad),
        hi: hi.map(|v| v + pad),
    }
}

fn world_bounds(o: &Object) -> Aabb {
    let Aabb { lo, hi } = padded_local_bounds(o);
    let mut b = Aabb {
        lo: [f64::INFINITY; 3],
        hi: [f64::NEG_INFINITY; 3],
    };
    for i in 0..8 {
        let c = Point3::new(
            if i & 1 == 0 { lo[0] } else { hi[0] },
            if i & 2 == 0 { lo[1] } else { hi[1] },
            if i & 4 == 0 { lo[2] } else { hi[2] },
        );
        let w = o.world_from_object * c;
        for k in 0..3 {
            b.lo[k] = b.lo[k].min(w[k]);
            b.hi[k] = b.hi[k].max(w[k]);
        }
    }
    b
}

/// An object counts as large when its box is more than ten times the median object's.
fn all_large(size: f64, median: f64) -> bool {
    size > 10.0 * median
}

fn build(items: &mut [(usize, Aabb)]) -> Node {
    let bounds = items
        .iter()
        .skip(1)
        .fold(items[0].1, |acc, (_, b)| Aabb::union(&acc, b));
    if items.len() <= BVH_LEAF_SIZE {
        return Node::Leaf {
            bounds,
            objects: items.iter().map(|(i, _)| *i).collect(),
        };
    }
    let extent: [f64; 3] = std::array::from_fn(|k| bounds.hi[k] - bounds.lo[k]);
    let axis = (0..3)
        .max_by(|&a, &b| extent[a].total_cmp(&extent[b]))
        .unwrap_or(0);
    items.sort_by(|a, b| (a.1.lo[axis] + a.1.hi[axis]).total_cmp(&(b.1.lo[axis] + b.1.hi[axis])));
    let mid = items.len() / 2;
    let (l, r) = items.split_at_mut(mid);
    Node::Inner {
        bounds,
        left: Box::new(build(l)),
        right: Box::new(build(r)),
    }
}

impl Scene {
    /// A scene; builds the bounding-volume hierarchy.
    pub fn new(objects: Vec<Object>, light: Light, background: Albedo) -> Self {
        let all: Vec<(usize, Aabb)> = objects
            .iter()
            .enumerate()
            .map(|(i, o)| (i, world_bounds(o)))
            .collect();
        let size = |b: &Aabb| {
            (0..3)
                .map(|k| (b.hi[k] - b.lo[k]).powi(2))
                .sum::<f64>()
                .sqrt()
        };
        let mut sizes: Vec<f64> = all.iter().map(|(_, b)| size(b)).collect();
        sizes.sort_by(f64::total_cmp);
        let median = sizes.get(sizes.len() / 2).copied().unwrap_or(0.0);
        let (large, mut items): (Vec<_>, Vec<_>) = all
            .into_iter()
            .partition(|(_, b)| all_large(size(b), median));
        let large = large.into_iter().map(|(i, _)| i).collect();
        let root = (!items.is_empty()).then(|| build(&mut items));
        let local = objects
            .iter()
            .map(|o| (o.world_from_object.inverse(), padded_local_bounds(o)))
            .collect();
        Self {
            objects,
            light,
            background,
            bvh: Bvh { root, large },
            local,
        }
    }

    /// Nearest hit of the world ray `o + t·d` with `T_MIN < t < t_max`.
    pub fn trace(&self, o: &Point3<f64>, d: &Vector3<f64>, t_max: f64) -> Option<Hit> {
        self.walk(o, d, t_max, false)
    }

    /// Whether anything lies on the ray `o + t·d` with `T_MIN < t < t_max` (shadow rays:
    /// stops at the first hit).
    pub fn occluded(&self, o: &Point3<f64>, d: &Vector3<f64>, t_max: f64) -> bool {
        self.walk(o, d, t_max, true).is_some()
    }

    /// Tests object `i`; on a hit nearer than `limit` updates `limit` and `best`.
    fn test(
        &self,
        i: usize,
        o: &Point3<f64>,
        d: &Vector3<f64>,
        limit: &mut f64,
        best: &mut Option<Hit>,
    ) -> bool {
        let (object_from_world, bounds) = &self.local[i];
        let lo = object_from_world * o;
        let ld = object_from_world.rotation * d;
        let (loa, lda) = ([lo.x, lo.y, lo.z], [ld.x, ld.y, ld.z]);
        if !bounds.hit(&loa, &[1.0 / lda[0], 1.0 / lda[1], 1.0 / lda[2]], *limit) {
            return false;
        }
        let obj = &self.objects[i];
        match obj.shape.intersect(loa, lda) {
            Some(h) if h.t < *limit => {
                *limit = h.t;
                let n = obj.world_from_object.rotation
                    * Vector3::new(h.normal[0], h.normal[1], h.normal[2]);
                *best = Some(Hit {
                    t: h.t,
                    object: i,
                    uv: h.uv,
                    normal_world: n,
                });
                true
            }
            _ => false,
        }
    }

    fn walk(&self, o: &Point3<f64>, d: &Vector3<f64>, t_max: f64, any: bool) -> Option<Hit> {
        let oa = [o.x, o.y, o.z];
        let inv = [1.0 / d.x, 1.0 / d.y, 1.0 / d.z];
        let mut best: Option<Hit> = None;
        let mut limit = t_max;
        for &i in &self.bvh.large {
            if self.test(i, o, d, &mut limit, &mut best) && any {
                return best;
            }
        }
        let Some(root) = self.bvh.root.as_ref() else {
            return best;
        };
        // A fixed stack of (node, entry t): the tree of a few thousand objects is far
        // shallower than this.
        let mut stack: [(Option<&Node>, f64); 64] = [(None, 0.0); 64];
        stack[0] = (Some(root), 0.0);
        let mut top = 1;
        while top > 0 {
            top -= 1;
            let (Some(node), entry) = stack[top] else {
                continue;
            };
            if entry > limit {
                continue;
            }
            match node {
                Node::Inner { left, right, .. } => {
                    let el = left.bounds().entry(&oa, &inv, limit);
                    let er = right.bounds().entry(&oa, &inv, limit);
                    // Push the farther child first so the nearer one is visited first.
                    let (l, r): (&Node, &Node) = (left, right);
                    let order = match (el, er) {
                        (Some(a), Some(b)) if a < b => [(r, er), (l, el)],
                        _ => [(l, el), (r, er)],
                    };
                    for (n, e) in order {
                        if let Some(e) = e
                            && top < stack.len()
                        {
                            stack[top] = (Some(n), e);
                            top += 1;
                        }
                    }
                }
                Node::Leaf { objects, .. } => {
                    for &i in objects {
                        if self.test(i, o, d, &mut limit, &mut best) && any {
                            return best;
                        }
                    }
                }
            }
        }
        best
    }
}

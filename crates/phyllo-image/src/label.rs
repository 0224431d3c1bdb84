//! Connected-component labelling of masks.
//!
//! Two raster passes with a union–find table of provisional labels (Rosenfeld & Pfaltz 1966). Labels are 1, 2, … in the raster order of each component's first
//! pixel (top to bottom, left to right), so the same mask always gives the same labels;
//! 0 is background.

use crate::image::{Image, Mask, Rect};

/// Which neighbours connect two foreground pixels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum Connectivity {
    /// Left, right, up, down.
    Four,
    /// The four, plus the diagonals.
    #[default]
    Eight,
}

/// One connected component.
#[derive(Clone, Debug, PartialEq)]
pub struct Component {
    /// Its label in [`Labels::image`].
    pub label: u32,
    /// Number of pixels.
    pub area_px: usize,
    /// Smallest rectangle holding it.
    pub bbox: Rect,
    /// Mean pixel position `(x, y)` in pixel coordinates.
    pub centroid_px: (f64, f64),
}

/// The result of [`label_components`].
#[derive(Clone, Debug, PartialEq)]
pub struct Labels {
    /// Label per pixel, 0 for background.
    pub image: Image<u32>,
    /// One entry per label, `components[i].label == i + 1`.
    pub components: Vec<Component>,
}

fn find(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let p = parent[i as usize];
        parent[i as usize] = parent[p as usize];
        i = p;
    }
    i
}

fn union(parent: &mut [u32], a: u32, b: u32) -> u32 {
    let (ra, rb) = (find(parent, a), find(parent, b));
    let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
    parent[hi as usize] = lo;
    lo
}

/// Labels the connected components of the foreground of `mask`.
pub fn label_components(mask: &Mask, connectivity: Connectivity) -> Labels {
    let (w, h) = mask.size();
    let mut lab = Image::new(w, h, 0u32);
    let mut parent: Vec<u32> = vec![0];
    for y in 0..h {
        for x in 0..w {
            if !mask[(x, y)] {
                continue;
            }
            let mut neighbours = [0u32; 4];
            let mut n = 0;
            let mut push = |v: u32| {
                if v != 0 {
                    neighbours[n] = v;
                    n += 1;
                }
            };
            if x > 0 {
                push(lab[(x - 1, y)]);
            }
            if y > 0 {
                push(lab[(x, y - 1)]);
                if connectivity == Connectivity::Eight {
                    if x > 0 {
                        push(lab[(x - 1, y - 1)]);
                    }
                    if x + 1 < w {
                        push(lab[(x + 1, y - 1)]);
                    }
                }
            }
            lab[(x, y)] = if n == 0 {
                let l = parent.len() as u32;
                parent.push(l);
                l
            } else {
                let mut root = neighbours[0];
                for &v in &neighbours[1..n] {
                    root = union(&mut parent, root, v);
                }
                find(&mut parent, root)
            };
        }
    }
    // Second pass: final labels in raster order of first appearance, and statistics.
    let mut final_label = vec![0u32; parent.len()];
    let mut components: Vec<Component> = Vec::new();
    let mut sums: Vec<(f64, f64)> = Vec::new();
    let mut extents: Vec<(usize, usize, usize, usize)> = Vec::new();
    for y in 0..h {
        for x in 0..w {
            let l = lab[(x, y)];
            if l == 0 {
                continue;
            }
            let root = find(&mut parent, l) as usize;
            if final_label[root] == 0 {
                components.push(Component {
                    label: components.len() as u32 + 1,
                    area_px: 0,
                    bbox: Rect::new(x, y, 1, 1),
                    centroid_px: (0.0, 0.0),
                });
                sums.push((0.0, 0.0));
                extents.push((x, y, x, y));
                final_label[root] = components.len() as u32;
            }
            let f = final_label[root];
            lab[(x, y)] = f;
            let i = f as usize - 1;
            components[i].area_px += 1;
            sums[i].0 += x as f64;
            sums[i].1 += y as f64;
            let e = &mut extents[i];
            *e = (e.0.min(x), e.1.min(y), e.2.max(x), e.3.max(y));
        }
    }
    for ((c, s), e) in components.iter_mut().zip(&sums).zip(&extents) {
        c.centroid_px = (s.0 / c.area_px as f64, s.1 / c.area_px as f64);
        c.bbox = Rect::new(e.0, e.1, e.2 - e.0 + 1, e.3 - e.1 + 1);
    }
    Labels {
        image: lab,
        components,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::random_mask;
    use proptest::prelude::*;

    /// Flood fill in raster order: the deliberately simple reference.
    fn naive(mask: &Mask, conn: Connectivity) -> Image<u32> {
        let (w, h) = mask.size();
        let mut lab = Image::new(w, h, 0u32);
        let mut next = 0;
        for y in 0..h {
            for x in 0..w {
                if !mask[(x, y)] || lab[(x, y)] != 0 {
                    continue;
                }
                next += 1;
                let mut stack = vec![(x, y)];
                lab[(x, y)] = next;
                while let Some((cx, cy)) = stack.pop() {
                    for dy in -1isize..=1 {
                        for dx in -1isize..=1 {
                            if (dx == 0 && dy == 0)
                                || (conn == Connectivity::Four && dx != 0 && dy != 0)
                            {
                                continue;
                            }
                            let (nx, ny) = (cx as isize + dx, cy as isize + dy);
                            if (0..w as isize).contains(&nx) && (0..h as isize).contains(&ny) {
                                let (nx, ny) = (nx as usize, ny as usize);
                                if mask[(nx, ny)] && lab[(nx, ny)] == 0 {
                                    lab[(nx, ny)] = next;
                                    stack.push((nx, ny));
                                }
                            }
                        }
                    }
                }
            }
        }
        lab
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(96))]
        #[test]
        fn matches_flood_fill(w in 1usize..50, h in 1usize..50, seed in 0u64.., p in 0.2f32..0.8, four in any::<bool>()) {
            let conn = if four { Connectivity::Four } else { Connectivity::Eight };
            let m = random_mask(w, h, seed, p);
            let l = label_components(&m, conn);
            prop_assert_eq!(&l.image, &naive(&m, conn));
            let total: usize = l.components.iter().map(|c| c.area_px).sum();
            prop_assert_eq!(total, m.count());
        }
    }

    #[test]
    fn statistics_of_a_rectangle() {
        let m = Mask::from_fn(10, 8, |x, y| (2..6).contains(&x) && (3..5).contains(&y));
        let l = label_components(&m, Connectivity::Eight);
        assert_eq!(l.components.len(), 1);
        let c = &l.components[0];
        assert_eq!(
            (c.area_px, c.bbox, c.centroid_px),
            (8, Rect::new(2, 3, 4, 2), (3.5, 3.5))
        );
    }
}

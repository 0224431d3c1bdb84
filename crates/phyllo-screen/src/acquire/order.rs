//! The order in which the acquisition visits its positions: the closed tour of least total
//! travel time for the stages' speeds and accelerations.
//!
//! A move's time is the longest of its axes' times (the axes move together), plus the
//! settling time; an axis covers `d` mm with a trapezoidal velocity profile of top speed `v`
//! and acceleration `a`: `2·√(d/a)` when `d ≤ v²/a` (it never reaches `v`), else
//! `d/v + v/a`. This time is symmetric and obeys the triangle inequality, so the tour problem
//! is a metric travelling-salesman problem:
//! - up to [`EXACT_MAX`] positions it is solved exactly by the Held–Karp dynamic programme
//!   (Held & Karp 1962; O(n²·2ⁿ));
//! - above, by nearest neighbour from every start followed by 2-opt (Croes 1958) and Or-opt
//!   (Or 1976) moves until none improves, keeping the best tour.
//!
//! The dissertation (Appendix S1) orders its positions "using Dijkstra's algorithm" to
//! minimise positioning time. Dijkstra's algorithm gives shortest paths, not tours; the
//! reading used here ([`Order::Dijkstra`]) runs it from the current position over the graph of
//! direct moves and goes to the nearest unvisited position, which for a metric travel time is
//! the nearest-neighbour rule.

use serde::{Deserialize, Serialize};

/// Positions up to this count are ordered exactly.
pub const EXACT_MAX: usize = 13;

/// One axis: its top speed and acceleration.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AxisMotion {
    /// Top speed (mm/s).
    pub speed_mm_s: f64,
    /// Acceleration and deceleration (mm/s²).
    pub accel_mm_s2: f64,
}

impl AxisMotion {
    /// The time (s) to cover `d_mm` from rest to rest.
    pub fn time_s(&self, d_mm: f64) -> f64 {
        let d = d_mm.abs();
        if d == 0.0 {
            return 0.0;
        }
        let (v, a) = (self.speed_mm_s, self.accel_mm_s2);
        if d <= v * v / a {
            2.0 * (d / a).sqrt()
        } else {
            d / v + v / a
        }
    }
}

/// The travel-time model of an X/Y stage pair.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Motion {
    /// The X axis.
    pub x: AxisMotion,
    /// The Y axis.
    pub y: AxisMotion,
    /// Settling time after each move (s).
    pub settle_s: f64,
}

impl Motion {
    /// The time (s) from `a` to `b` (mm), settling included; 0 for no move.
    pub fn time_s(&self, a: [f64; 2], b: [f64; 2]) -> f64 {
        if a == b {
            return 0.0;
        }
        self.x.time_s(b[0] - a[0]).max(self.y.time_s(b[1] - a[1])) + self.settle_s
    }

    /// The matrix of travel times between `points`.
    pub fn matrix(&self, points: &[[f64; 2]]) -> Vec<Vec<f64>> {
        points
            .iter()
            .map(|a| points.iter().map(|b| self.time_s(*a, *b)).collect())
            .collect()
    }
}

/// How the positions are ordered.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Order {
    /// The least travel time: exact up to [`EXACT_MAX`] positions, nearest neighbour plus
    /// 2-opt and Or-opt above.
    Optimal,
    /// Row by row, each row left to right (the order a table lists wells).
    Raster,
    /// Row by row, alternating direction.
    Serpentine,
    /// The dissertation's: from each position on, the nearest unvisited one by Dijkstra's
    /// shortest travel time.
    Dijkstra,
    /// As the rig file lists them.
    Listed,
}

/// The length (s) of the closed tour `tour` over `m`.
pub fn tour_time_s(m: &[Vec<f64>], tour: &[usize]) -> f64 {
    if tour.len() < 2 {
        return 0.0;
    }
    let mut t = 0.0;
    for k in 0..tour.len() {
        t += m[tour[k]][tour[(k + 1) % tour.len()]];
    }
    t
}

/// Orders `points` by `order`; the tour starts at index 0 of the result and returns to it
/// (the next cycle starts where this one started). Deterministic.
pub fn order(points: &[[f64; 2]], motion: &Motion, order: Order) -> Vec<usize> {
    let n = points.len();
    if n < 2 {
        return (0..n).collect();
    }
    let m = motion.matrix(points);
    match order {
        Order::Listed => (0..n).collect(),
        Order::Raster | Order::Serpentine => rows(points, order == Order::Serpentine),
        Order::Dijkstra => nearest_neighbour(&m, start_of(points)),
        Order::Optimal if n <= EXACT_MAX => held_karp(&m),
        Order::Optimal => heuristic(&m),
    }
}

/// The position nearest the origin (top-left): where raster and the dissertation's order start.
fn start_of(points: &[[f64; 2]]) -> usize {
    let mut best = 0;
    for (i, p) in points.iter().enumerate() {
        let q = points[best];
        if (p[1], p[0]) < (q[1], q[0]) {
            best = i;
        }
    }
    best
}

/// Rows: positions whose y is within 1 mm of each other form a row; rows by y, each by x.
fn rows(points: &[[f64; 2]], serpentine: bool) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..points.len()).collect();
    idx.sort_by(|&a, &b| points[a][1].total_cmp(&points[b][1]));
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for i in idx {
        match groups.last_mut() {
            Some(g) if (points[i][1] - points[g[0]][1]).abs() <= 1.0 => g.push(i),
            _ => groups.push(vec![i]),
        }
    }
    let mut out = Vec::with_capacity(points.len());
    for (k, mut g) in groups.into_iter().enumerate() {
        g.sort_by(|&a, &b| points[a][0].total_cmp(&points[b][0]));
        if serpentine && k % 2 == 1 {
            g.reverse();
        }
        out.extend(g);
    }
    out
}

/// From `start`, repeatedly the unvisited position of least shortest-path time (Dijkstra's
/// algorithm over the complete graph of direct moves; ties to the lower index).
fn nearest_neighbour(m: &[Vec<f64>], start: usize) -> Vec<usize> {
    let n = m.len();
    let mut visited = vec![false; n];
    let mut tour = vec![start];
    visited[start] = true;
    let mut at = start;
    for _ in 1..n {
        let dist = dijkstra(m, at);
        let next = (0..n)
            .filter(|&j| !visited[j])
            .min_by(|&a, &b| dist[a].total_cmp(&dist[b]).then(a.cmp(&b)))
            .unwrap_or(at);
        visited[next] = true;
        tour.push(next);
        at = next;
    }
    tour
}

/// Shortest travel times from `source` to every position (Dijkstra 1959, O(n²)).
fn dijkstra(m: &[Vec<f64>], source: usize) -> Vec<f64> {
    let n = m.len();
    let mut dist = vec![f64::INFINITY; n];
    let mut done = vec![false; n];
    dist[source] = 0.0;
    for _ in 0..n {
        let Some(u) = (0..n)
            .filter(|&j| !done[j])
            .min_by(|&a, &b| dist[a].total_cmp(&dist[b]))
        else {
            break;
        };
        done[u] = true;
        for v in 0..n {
            let d = dist[u] + m[u][v];
            if d < dist[v] {
                dist[v] = d;
            }
        }
    }
    dist
}

/// The least closed tour by Held–Karp; starts at 0.
fn held_karp(m: &[Vec<f64>]) -> Vec<usize> {
    let n = m.len();
    let k = n - 1; // positions 1..n, as bits 0..k
    let full = 1usize << k;
    let mut cost = vec![f64::INFINITY; full * k];
    let mut from = vec![usize::MAX; full * k];
    for j in 0..k {
        cost[(1 << j) * k + j] = m[0][j + 1];
    }
    for set in 1..full {
        for j in 0..k {
            if set & (1 << j) == 0 {
                continue;
            }
            let c = cost[set * k + j];
            if !c.is_finite() {
                continue;
            }
            for l in 0..k {
                if set & (1 << l) != 0 {
                    continue;
                }
                let next = set | (1 << l);
                let d = c + m[j + 1][l + 1];
                if d < cost[next * k + l] {
                    cost[next * k + l] = d;
                    from[next * k + l] = j;
                }
            }
        }
    }
    let last = full - 1;
    let mut end = 0;
    let mut best = f64::INFINITY;
    for j in 0..k {
        let d = cost[last * k + j] + m[j + 1][0];
        if d < best {
            best = d;
            end = j;
        }
    }
    let mut tour = Vec::with_capacity(n);
    let (mut set, mut j) = (last, end);
    while j != usize::MAX {
        tour.push(j + 1);
        let prev = from[set * k + j];
        set &= !(1 << j);
        j = prev;
    }
    tour.push(0);
    tour.reverse();
    tour
}

/// Nearest neighbour from every start, each improved by 2-opt and Or-opt; the best, rotated
/// to start at 0.
fn heuristic(m: &[Vec<f64>]) -> Vec<usize> {
    let n = m.len();
    let mut best: Vec<usize> = Vec::new();
    let mut best_t = f64::INFINITY;
    for s in 0..n {
        let mut t = nearest_neighbour(m, s);
        improve(m, &mut t);
        let len = tour_time_s(m, &t);
        if len < best_t - 1e-9 {
            best_t = len;
            best = t;
        }
    }
    let at = best.iter().position(|&i| i == 0).unwrap_or(0);
    best.rotate_left(at);
    best
}

/// 2-opt and Or-opt moves (segments of 1–3) until none shortens the tour by more than 1 µs.
fn improve(m: &[Vec<f64>], t: &mut Vec<usize>) {
    let n = t.len();
    let eps = 1e-6;
    loop {
        let mut changed = false;
        // 2-opt: reverse t[i+1..=j].
        for i in 0..n - 1 {
            for j in i + 2..n {
                if i == 0 && j == n - 1 {
                    continue;
                }
                let (a, b, c, d) = (t[i], t[i + 1], t[j], t[(j + 1) % n]);
                if m[a][c] + m[b][d] < m[a][b] + m[c][d] - eps {
                    t[i + 1..=j].reverse();
                    changed = true;
                }
            }
        }
        // Or-opt: move a segment of 1–3 positions elsewhere (either direction).
        for len in 1..=3usize.min(n - 2) {
            let mut i = 0;
            while i + len <= n {
                let seg: Vec<usize> = t[i..i + len].to_vec();
                let prev = t[(i + n - 1) % n];
                let next = t[(i + len) % n];
                let removed = m[prev][seg[0]] + m[seg[len - 1]][next] - m[prev][next];
                let rest: Vec<usize> = t[..i].iter().chain(&t[i + len..]).copied().collect();
                let r = rest.len();
                let mut found = None;
                for k in 0..r {
                    let (p, q) = (rest[k], rest[(k + 1) % r]);
                    let fwd = m[p][seg[0]] + m[seg[len - 1]][q] - m[p][q];
                    let back = m[p][seg[len - 1]] + m[seg[0]][q] - m[p][q];
                    if fwd < removed - eps {
                        found = Some((k, false));
                        break;
                    }
                    if back < removed - eps {
                        found = Some((k, true));
                        break;
                    }
                }
                if let Some((k, reversed)) = found {
                    let mut s = seg;
                    if reversed {
                        s.reverse();
                    }
                    let mut out = rest[..=k].to_vec();
                    out.extend(s);
                    out.extend(&rest[k + 1..]);
                    *t = out;
                    changed = true;
                }
                i += 1;
            }
        }
        if !changed {
            break;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn motion() -> Motion {
        let axis = AxisMotion {
            speed_mm_s: 20.0,
            accel_mm_s2: 50.0,
        };
        Motion {
            x: axis,
            y: axis,
            settle_s: 0.5,
        }
    }

    fn is_permutation(t: &[usize], n: usize) -> bool {
        let mut s = t.to_vec();
        s.sort_unstable();
        s == (0..n).collect::<Vec<_>>()
    }

    /// The trapezoid: below v²/a the axis never reaches its top speed.
    #[test]
    fn axis_time_is_the_trapezoid() {
        let a = AxisMotion {
            speed_mm_s: 20.0,
            accel_mm_s2: 50.0,
        };
        // v²/a = 8 mm: 8 mm takes 2·√(8/50) = 0.8 s, which is also 8/20 + 20/50.
        assert!((a.time_s(8.0) - 0.8).abs() < 1e-12);
        assert!((a.time_s(2.0) - 2.0 * (2.0f64 / 50.0).sqrt()).abs() < 1e-12);
        assert!((a.time_s(-100.0) - (5.0 + 0.4)).abs() < 1e-12);
        assert_eq!(a.time_s(0.0), 0.0);
    }

    /// Held–Karp equals brute force over every permutation of 8 random points.
    #[test]
    fn held_karp_is_exact() {
        let mut seed = 7u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 100.0
        };
        let pts: Vec<[f64; 2]> = (0..8).map(|_| [rnd(), rnd()]).collect();
        let m = motion().matrix(&pts);
        let hk = held_karp(&m);
        assert!(is_permutation(&hk, 8));
        let mut best = f64::INFINITY;
        let mut perm: Vec<usize> = (1..8).collect();
        permute(&mut perm, 0, &mut |p| {
            let mut t = vec![0];
            t.extend_from_slice(p);
            best = best.min(tour_time_s(&m, &t));
        });
        assert!((tour_time_s(&m, &hk) - best).abs() < 1e-9);
        // The heuristic on the same points is within 5 % of the optimum.
        let h = heuristic(&m);
        assert!(is_permutation(&h, 8));
        assert!(tour_time_s(&m, &h) <= best * 1.05);
    }

    fn permute(v: &mut Vec<usize>, k: usize, f: &mut impl FnMut(&[usize])) {
        if k == v.len() {
            f(v);
            return;
        }
        for i in k..v.len() {
            v.swap(k, i);
            permute(v, k + 1, f);
            v.swap(k, i);
        }
    }

    /// On a grid, serpentine beats raster, and the optimal tour is no longer than either.
    #[test]
    fn grid_orders() {
        let pts: Vec<[f64; 2]> = (0..4)
            .flat_map(|r| (0..6).map(move |c| [c as f64 * 19.3, r as f64 * 19.3]))
            .collect();
        let mo = motion();
        let m = mo.matrix(&pts);
        let t = |o| tour_time_s(&m, &order(&pts, &mo, o));
        let (raster, serp, opt, dij) = (
            t(Order::Raster),
            t(Order::Serpentine),
            t(Order::Optimal),
            t(Order::Dijkstra),
        );
        assert!(serp < raster, "{serp} {raster}");
        assert!(
            opt <= serp + 1e-9 && opt <= dij + 1e-9,
            "{opt} {serp} {dij}"
        );
        for o in [
            Order::Raster,
            Order::Serpentine,
            Order::Optimal,
            Order::Dijkstra,
        ] {
            assert!(is_permutation(&order(&pts, &mo, o), 24));
        }
    }
}

use super::*;

fn disk(center: P, r: f64) -> Geometry {
    Geometry::Ellipse {
        center,
        axes: [r, r],
        angle: 0.0,
    }
}

/// `min f` over a fine polar/box sample of the city (brute force).
fn brute(g: &Geometry, a: P, b: P) -> f64 {
    let (lo, hi) = order::bbox(g);
    let mut best = f64::INFINITY;
    let m = 800;
    for i in 0..=m {
        for j in 0..=m {
            let p = [
                lo[0] + (hi[0] - lo[0]) * i as f64 / m as f64,
                lo[1] + (hi[1] - lo[1]) * j as f64 / m as f64,
            ];
            if order::phi(g, p) <= 0.0 {
                best = best.min(via(a, p, b));
            }
        }
    }
    best
}

#[test]
fn best_point_matches_brute_force_on_every_shape() {
    let shapes = [
        Geometry::Ellipse {
            center: [1.0, 2.0],
            axes: [1.0, 1.0],
            angle: 0.0,
        },
        Geometry::Ellipse {
            center: [0.5, -1.0],
            axes: [2.0, 0.5],
            angle: 0.7,
        },
        Geometry::Box {
            lo: [-1.0, 0.0],
            hi: [1.0, 0.5],
        },
        Geometry::Polygon {
            vertices: vec![[0.0, 0.0], [2.0, 0.3], [1.0, 1.5]],
        },
    ];
    let ends = [
        ([-4.0, 3.0], [5.0, 4.0]),
        ([-3.0, -3.0], [-3.5, -2.0]),
        ([4.0, 0.0], [4.0, 0.0]),
        ([-2.0, 1.0], [3.0, 1.2]),
        ([0.0, 6.0], [0.1, -6.0]),
    ];
    for g in &shapes {
        for &(a, b) in &ends {
            let p = best_point(g, a, b);
            assert!(order::phi(g, p) <= 1e-9, "{g:?}: {p:?} outside");
            let f = via(a, p, b);
            let bf = brute(g, a, b);
            // The sample's optimum is feasible, so f must not exceed it
            // by more than the sampling error of the boundary.
            assert!(f <= bf + 1e-9, "{g:?} {a:?} {b:?}: {f} > sampled {bf}");
            assert!(f >= bf - 0.02, "{g:?} {a:?} {b:?}: {f} << sampled {bf}");
        }
    }
}

#[test]
fn disk_boundary_matches_a_dense_sample_of_the_circle() {
    let mut rng = Rng(17);
    let mut u = || (rng.next() >> 11) as f64 / (1u64 << 53) as f64;
    let mut checked = 0;
    for _ in 0..300 {
        let a = [8.0 * u() - 4.0, 8.0 * u() - 4.0];
        let b = [8.0 * u() - 4.0, 8.0 * u() - 4.0];
        let Some(p) = disk_boundary(a, b) else {
            continue;
        };
        // Only the case it is called for: the segment misses the disk.
        let d = [b[0] - a[0], b[1] - a[1]];
        let q = d[0] * d[0] + d[1] * d[1];
        let t = (-(a[0] * d[0] + a[1] * d[1]) / q).clamp(0.0, 1.0);
        if lerp(a, b, t)[0].hypot(lerp(a, b, t)[1]) <= 1.0 {
            continue;
        }
        checked += 1;
        assert!(
            (p[0].hypot(p[1]) - 1.0).abs() < 1e-12,
            "{p:?} off the circle"
        );
        let f = via(a, p, b);
        let m = 20000;
        let sampled = (0..m)
            .map(|k| {
                let th = std::f64::consts::TAU * k as f64 / m as f64;
                via(a, [th.cos(), th.sin()], b)
            })
            .fold(f64::INFINITY, f64::min);
        assert!(f <= sampled + 1e-12, "{a:?} {b:?}: {f} > sampled {sampled}");
        assert!(f >= sampled - 1e-6, "{a:?} {b:?}: {f} << sampled {sampled}");
    }
    assert!(checked > 100, "{checked}");
}

#[test]
fn common_point_matches_brute_force_over_disk_intersections() {
    // Lenses and triple intersections, with the segment ab missing or
    // crossing them, and a = b.
    type Case<'a> = (&'a [(P, f64)], P, P);
    let cases: [Case; 6] = [
        (
            &[([0.0, 0.0], 1.0), ([1.2, 0.0], 1.0)],
            [0.6, 3.0],
            [5.0, 2.0],
        ),
        (
            &[([0.0, 0.0], 1.0), ([1.2, 0.0], 1.0)],
            [0.6, 3.0],
            [0.6, -3.0],
        ),
        (
            &[([0.0, 0.0], 1.0), ([1.5, 0.3], 0.8)],
            [-2.0, 2.0],
            [-2.5, 1.0],
        ),
        (
            &[([0.0, 0.0], 1.0), ([1.0, 0.0], 1.0), ([0.5, 0.8], 0.9)],
            [3.0, -2.0],
            [4.0, -1.0],
        ),
        (
            &[([0.0, 0.0], 2.0), ([0.5, 0.0], 0.5)],
            [3.0, 3.0],
            [3.0, 3.0],
        ),
        (
            &[([0.0, 0.0], 1.0), ([0.3, 0.1], 2.0)],
            [-3.0, 0.5],
            [0.0, 4.0],
        ),
    ];
    for (disks, a, b) in cases {
        let q = common_point(disks, a, b).expect("non-empty intersection");
        for &(c, r) in disks {
            assert!(dist(q, c) <= r * (1.0 + 1e-12), "{q:?} outside {c:?} {r}");
        }
        let m = 1500;
        let mut best = f64::INFINITY;
        for i in 0..=m {
            for j in 0..=m {
                let p = [
                    -2.0 + 4.0 * i as f64 / m as f64,
                    -2.0 + 4.0 * j as f64 / m as f64,
                ];
                if disks.iter().all(|&(c, r)| dist(p, c) <= r) {
                    best = best.min(via(a, p, b));
                }
            }
        }
        let got = via(a, q, b);
        assert!(got <= best + 1e-12, "{got} > brute {best}");
        assert!(got >= best - 6e-3, "{got} far below brute {best}");
    }
    assert!(common_point(
        &[([0.0, 0.0], 1.0), ([3.0, 0.0], 1.0)],
        [0.0, 2.0],
        [3.0, 2.0]
    )
    .is_none());
}

#[test]
fn coordinate_descent_moves_runs_of_coincident_waypoints_together() {
    // Three overlapping disks visited in a row from a depot far to the
    // left: started at a common point on the far side, single updates
    // are stuck there (each waypoint is held by its neighbours); the
    // run update reaches the cone program's optimum.
    let spec = [([10.0, 0.0], 1.5), ([11.0, 0.5], 1.5), ([10.5, -0.8], 1.5)];
    let cities = spec.iter().map(|&(c, r)| disk(c, r)).collect();
    let inst = Instance::new([0.0, 0.0], [0.0, 1.0], cities);
    let exact = optimize_waypoints(&inst, &[0, 1, 2]).length;
    let mut s = State::new(&inst, vec![0, 1, 2]);
    let far = [11.2, 0.0];
    for &(c, r) in &spec {
        assert!(dist(far, c) < r);
    }
    s.wp = vec![far; 3];
    let stuck = s.length();
    for p in 0..3 {
        assert_eq!(s.solve_at(p), 0.0, "single update at {p} moved");
    }
    s.reopt_full();
    assert!(stuck - exact > 1.0, "{stuck} vs {exact}");
    // (The cone program is solved to ~1e-8.)
    assert!(
        (s.length() - exact).abs() < 1e-8 * exact,
        "{} vs {exact}",
        s.length()
    );
}

#[test]
fn turning_points_are_the_waypoints_the_tour_bends_at() {
    // Depot (0,0) → (10,0) → (10,10) → back: a triangle. Disks on its
    // legs ride along; the three far disks' waypoints are the corners.
    let d = disk;
    let cities = vec![
        d([5.0, 0.5], 1.0),   // rides on the first leg
        d([11.0, 0.0], 1.0),  // corner (10, 0)
        d([10.5, 5.0], 1.0),  // rides on the second leg
        d([10.0, 11.0], 1.0), // corner (10, 10)
        d([5.0, 5.5], 1.0),   // rides on the way back
    ];
    let inst = Instance::new([0.0, 0.0], [0.0, 0.0], cities);
    let mut s = State::new(&inst, vec![0, 1, 2, 3, 4]);
    s.reopt_full();
    let f = Fast::new(s);
    assert_eq!(f.turning(), vec![1, 3]);
    // A zigzag of 10 corners with a rider between each pair: kicks (at
    // turning points or at random) keep a permutation, the position
    // table and every waypoint in its city.
    let mut cities = Vec::new();
    for i in 0..10 {
        let corner = [3.0 * i as f64, 5.0 * (i % 2) as f64];
        cities.push(d(corner, 0.5));
        let next = [3.0 * (i + 1) as f64, 5.0 * ((i + 1) % 2) as f64];
        cities.push(d(lerp(corner, next, 0.5), 0.5));
    }
    let n = cities.len();
    let inst = Instance::new([0.0, -3.0], [30.0, -3.0], cities);
    let mut s = State::new(&inst, (0..n).collect());
    s.reopt_full();
    let mut f = Fast::new(s);
    assert!(f.turning().len() >= 8, "{:?}", f.turning());
    let mut rng = Rng(7);
    for _ in 0..200 {
        f.kick(&mut rng);
        let mut seq = f.s.seq.clone();
        seq.sort_unstable();
        assert_eq!(seq, (0..n).collect::<Vec<_>>());
        for (k, (&c, &w)) in f.s.seq.iter().zip(&f.s.wp).enumerate() {
            assert!(order::phi(&inst.cities[c], w) <= 1e-12);
            assert_eq!(f.pos[c], k);
        }
    }
}

#[test]
fn exact_waypoints_reach_the_common_point_of_overlapping_cities() {
    // Every city contains (9, 0), the point of the smallest one nearest
    // the depot, so the closed tour's optimum is 2·9 = 18 whatever the
    // order (a rotated ellipse and a box among them).
    let d = disk;
    let cities = vec![
        d([10.0, 1.0], 2.0),
        d([10.0, 0.0], 1.0),
        Geometry::Box {
            lo: [8.5, -0.5],
            hi: [9.5, 0.5],
        },
        d([10.0, -1.0], 2.0),
        Geometry::Ellipse {
            center: [9.0, 2.0],
            axes: [3.0, 0.5],
            angle: std::f64::consts::FRAC_PI_2,
        },
    ];
    // The length over each order, every waypoint in its city.
    let lengths = |inst: &Instance, orders: &[[usize; 5]]| -> Vec<f64> {
        orders
            .iter()
            .map(|order| {
                let t = optimize_waypoints(inst, order);
                for (&c, &w) in t.order.iter().zip(&t.waypoints) {
                    let phi = order::phi(&inst.cities[c], w);
                    assert!(phi <= 1e-12, "{c}: {w:?} phi {phi:e}");
                }
                t.length
            })
            .collect()
    };
    let inst = Instance::new([0.0, 0.0], [0.0, 0.0], cities.clone());
    for l in lengths(&inst, &[[0, 1, 2, 3, 4], [4, 3, 2, 1, 0], [2, 0, 4, 1, 3]]) {
        assert!((l - 18.0).abs() < 1e-7, "{l}");
    }
    // Start off the origin (it enters the cone rows as a constant):
    // the route through the common point (9, 0) is |(12, −4)| + 9, an
    // upper bound of the optimum.
    let inst = Instance::new([-3.0, 4.0], [0.0, 0.0], cities);
    let want = (12.0f64 * 12.0 + 16.0).sqrt() + 9.0;
    for l in lengths(&inst, &[[0, 1, 2, 3, 4], [2, 0, 4, 1, 3]]) {
        assert!(l <= want + 1e-7, "{l} vs {want}");
    }
}

#[test]
fn waypoints_of_a_fixed_order_are_coordinatewise_optimal() {
    // Three unit disks on a line and one off it; the straight walk
    // through the line touches each disk.
    let d = disk;
    let cities = vec![
        d([2.0, 0.5], 1.0),
        d([4.0, -0.5], 1.0),
        d([6.0, 3.0], 1.0),
        d([8.0, 0.0], 0.5),
    ];
    let inst = Instance::new([0.0, 0.0], [10.0, 0.0], cities);
    let t = optimize_waypoints(&inst, &[0, 1, 2, 3]);
    // Exact: the detour to the third disk is a reflection problem; at
    // least check optimality of each waypoint against its neighbours.
    for k in 0..4 {
        let a = if k == 0 {
            inst.start
        } else {
            t.waypoints[k - 1]
        };
        let b = if k == 3 { inst.end } else { t.waypoints[k + 1] };
        let q = best_point(&inst.cities[t.order[k]], a, b);
        assert!(via(a, q, b) >= via(a, t.waypoints[k], b) - 1e-9);
    }
    // Shorter than through the centres, longer than the straight line.
    let centres: Vec<P> = (0..4).map(|k| order::center(&inst.cities[k])).collect();
    assert!(t.length < tour_length(&inst, &[0, 1, 2, 3], &centres) - 1.0);
    assert!(t.length > 10.0);
}

#[test]
fn neighbour_lengths_bound_the_optimum_and_see_the_changed_visits() {
    // Twelve disks on a perturbed ring: every 2-opt and single-visit
    // neighbour of a tour gets a length between its optimal waypoints'
    // and the length with the base's waypoints left where they were.
    let cities: Vec<Geometry> = (0..12)
        .map(|k| {
            let a = k as f64 * std::f64::consts::TAU / 12.0;
            let r = 5.0 + if k % 3 == 0 { 0.8 } else { -0.4 };
            disk([r * a.cos(), r * a.sin()], 0.3 + 0.05 * (k % 4) as f64)
        })
        .collect();
    let inst = Instance::new([6.5, 0.0], [6.5, 0.0], cities);
    let order: Vec<usize> = vec![0, 1, 2, 3, 5, 4, 6, 7, 8, 10, 9, 11];
    let base = optimize_waypoints(&inst, &order);
    let moves = crate::strategy::moves::neighbours(&order);
    let got = neighbour_lengths(&inst, &base, &moves, Metric::Euclidean);
    assert_eq!(got.len(), moves.len());
    let mut strictly_better_than_frozen = 0;
    for (o, &l) in moves.iter().zip(&got) {
        let opt = optimize_waypoints(&inst, o).length;
        let wp: Vec<P> = o
            .iter()
            .map(|c| base.waypoints[order.iter().position(|x| x == c).unwrap()])
            .collect();
        let frozen = tour_length(&inst, o, &wp);
        assert!(l >= opt - 1e-9, "{o:?}: {l} below the optimum {opt}");
        assert!(l <= frozen + 1e-12, "{o:?}: {l} above the frozen {frozen}");
        if l < frozen - 1e-6 {
            strictly_better_than_frozen += 1;
        }
    }
    // The re-placed visits matter on most neighbours.
    assert!(strictly_better_than_frozen > moves.len() / 2);
    // Undoing one of the base order's two swapped pairs shortens it, and
    // the ranking sees that.
    let fixed = vec![0, 1, 2, 3, 5, 4, 6, 7, 8, 9, 10, 11];
    let k = moves.iter().position(|o| *o == fixed).unwrap();
    assert!(got[k] < base.length - 0.1);
}

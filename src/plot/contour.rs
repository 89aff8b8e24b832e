//! Contour lines by marching squares on a regular grid (linear interpolation
//! along the cell edges; a saddle is resolved by the cell's mean value).

/// One contour segment, its two ends in the grid's (x, y) coordinates.
pub type Segment = [(f64, f64); 2];

/// The segments of the `level` contour of `z`, `z[i][j]` the value at
/// (`x[j]`, `y[i]`). A value at or above the level is inside.
pub fn segments(z: &[Vec<f64>], x: &[f64], y: &[f64], level: f64) -> Vec<Segment> {
    let mut out = Vec::new();
    for i in 0..y.len().saturating_sub(1) {
        for j in 0..x.len().saturating_sub(1) {
            // corners counter-clockwise from the lower left
            let c = [(i, j), (i, j + 1), (i + 1, j + 1), (i + 1, j)];
            let at = |k: usize| (x[c[k].1], y[c[k].0], z[c[k].0][c[k].1]);
            cell(&[at(0), at(1), at(2), at(3)], level, &mut out);
        }
    }
    out
}

/// Edge k joins corners k and k + 1 (mod 4); corner k touches edges k - 1 and k.
fn cell(corners: &[(f64, f64, f64); 4], level: f64, out: &mut Vec<Segment>) {
    let inside = corners.map(|c| c.2 >= level);
    let crossing = |e: usize| {
        let (a, b) = (corners[e], corners[(e + 1) % 4]);
        let t = (level - a.2) / (b.2 - a.2);
        (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1))
    };
    let crossed: Vec<usize> = (0..4).filter(|&e| inside[e] != inside[(e + 1) % 4]).collect();
    match crossed.len() {
        2 => out.push([crossing(crossed[0]), crossing(crossed[1])]),
        4 => {
            // a saddle: the corners on the other side from the centre are cut off
            let centre_inside = corners.iter().map(|c| c.2).sum::<f64>() / 4.0 >= level;
            for k in (0..4).filter(|&k| inside[k] != centre_inside) {
                out.push([crossing((k + 3) % 4), crossing(k)]);
            }
        }
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_plane_gives_a_straight_contour_where_it_crosses_the_level() {
        // z = x on x = 0, 10, 20, 30 and y = 0, 5, 10: the 12.5 contour is x = 12.5
        let (x, y) = ([0.0, 10.0, 20.0, 30.0], [0.0, 5.0, 10.0]);
        let z: Vec<Vec<f64>> = y.iter().map(|_| x.to_vec()).collect();
        let segs = segments(&z, &x, &y, 12.5);
        assert_eq!(segs.len(), 2, "one per cell row");
        for s in &segs {
            for (px, _) in s {
                assert!((px - 12.5).abs() < 1e-12, "{segs:?}");
            }
        }
        assert!(segments(&z, &x, &y, 40.0).is_empty());
    }

    #[test]
    fn a_saddle_is_cut_by_the_centre_value() {
        let (x, y) = ([0.0, 1.0], [0.0, 1.0]);
        // corners (0,0) and (1,1) high; mean 0.55 >= 0.5: the low corners are cut off
        let z = vec![vec![1.0, 0.1], vec![0.1, 1.0]];
        let segs = segments(&z, &x, &y, 0.5);
        assert_eq!(segs.len(), 2);
        // around (1, 0): on the bottom edge 0.5/0.9 of the way from 1.0 to 0.1, on the right 0.4/0.9
        let lower_right = [(0.5 / 0.9, 0.0), (1.0, 0.4 / 0.9)];
        let near = |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).abs() < 1e-12 && (a.1 - b.1).abs() < 1e-12;
        assert!(
            segs.iter()
                .any(|s| s.iter().all(|p| lower_right.iter().any(|q| near(*p, *q)))),
            "{segs:?}"
        );
    }
}

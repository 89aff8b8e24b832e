//! The world's coastlines for the availability map: Natural Earth 1:110m land
//! boundaries (public domain), converted once from the npm package `world-atlas`
//! by `tools/coastline_from_world_atlas.py` (provenance in the file's header).

/// The embedded file: `#` header lines, then one polyline a line, `lon,lat` pairs in degrees.
const COASTLINE_110M: &str = include_str!("coastline_110m.txt");

/// The coastline polylines, (lon, lat) in degrees.
pub fn polylines() -> Vec<Vec<(f64, f64)>> {
    COASTLINE_110M
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| l.split_whitespace().filter_map(pair).collect())
        .collect()
}

fn pair(s: &str) -> Option<(f64, f64)> {
    let (lon, lat) = s.split_once(',')?;
    Some((lon.parse().ok()?, lat.parse().ok()?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_coastline_parses_whole() {
        let lines = polylines();
        let data_lines = COASTLINE_110M.lines().filter(|l| !l.starts_with('#')).count();
        assert_eq!(lines.len(), data_lines);
        let points: usize = lines.iter().map(Vec::len).sum();
        let pairs = COASTLINE_110M
            .lines()
            .filter(|l| !l.starts_with('#'))
            .map(|l| l.split_whitespace().count())
            .sum::<usize>();
        assert_eq!(points, pairs, "every pair parsed");
        assert!(lines
            .iter()
            .flatten()
            .all(|(lon, lat)| lon.abs() <= 180.0 && lat.abs() <= 90.0));
        // Great Britain's south coast passes within a degree of 50.5 N 0 E
        let near = |&(lon, lat): &(f64, f64)| (lon - 0.0f64).abs() < 1.5 && (lat - 50.7f64).abs() < 0.5;
        assert!(lines.iter().flatten().any(near));
    }
}

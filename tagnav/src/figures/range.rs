//! Tag-only error against range, and the *useful range* of a localizer.
//!
//! Every frame's tag-only pose is one sample: its position error against the true pose at
//! the frame's time, and its range, the horizontal distance from the true camera
//! (`map_from_base_true * base_from_camera`) to the nearest tag the pose used (the map's
//! tag centre). Samples fall in bins of [`BIN_M`] by range. A bin is *useful* when at least
//! [`USEFUL_SHARE`] of its samples are within [`USEFUL_ERROR_M`]; the useful range is the
//! upper edge of the last bin of the unbroken run of useful bins from the nearest one
//! (a bin with fewer than [`MIN_SAMPLES`] samples neither breaks nor extends the run).
//!
//! The thesis put its useful range at about 1.8 m (9 cm tags, large arena): past it the
//! tag localization "exceeded its effective working range". The share and error are the
//! issue's wording ("tag-only position error under 5 cm"), read as 90 % of the frames so
//! that a rare flipped pose does not decide a bin alone, and a bin of a handful of frames
//! does not either.

use tagnav_core::{PoseMeasurement, Se2, Se3, TagMap};

/// Width of a range bin (m).
pub const BIN_M: f64 = 0.5;
/// Error a useful fix stays within (m): the 5 cm.
pub const USEFUL_ERROR_M: f64 = 0.05;
/// Share of a bin's fixes that must be within [`USEFUL_ERROR_M`].
pub const USEFUL_SHARE: f64 = 0.9;
/// The looser reading, also reported: the median fix within [`USEFUL_ERROR_M`].
pub const MEDIAN_SHARE: f64 = 0.5;
/// Fewest samples for a bin to count.
pub const MIN_SAMPLES: usize = 20;

/// One tag-only fix: its range to the nearest used tag (m) and its position error (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeSample {
    /// Horizontal distance from the true camera to the nearest used tag (m).
    pub range_m: f64,
    /// Distance of the fix's position from the true position (m).
    pub error_m: f64,
}

/// The sample of one fix, or `None` when it used no tag the map has.
pub fn sample(
    map: &TagMap,
    base_from_camera: &Se3,
    truth: &Se2,
    fix: &PoseMeasurement,
) -> Option<RangeSample> {
    let c = base_from_camera.translation;
    let camera = truth.transform_point(&nalgebra::Point2::new(c.x, c.y));
    // A measurement names its tags by id; the worlds hold one family each.
    let range_m = fix
        .tags_used
        .iter()
        .filter_map(|id| map.tags().iter().find(|t| t.id == *id))
        .map(|t| {
            let p = t.map_from_tag.translation;
            (p.x - camera.x).hypot(p.y - camera.y)
        })
        .min_by(f64::total_cmp)?;
    let error_m = (fix.map_from_base.x - truth.x).hypot(fix.map_from_base.y - truth.y);
    Some(RangeSample { range_m, error_m })
}

/// One bin's figures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeBin {
    /// Lower edge (m); the bin is `[from_m, from_m + BIN_M)`.
    pub from_m: f64,
    /// Samples in the bin.
    pub n: usize,
    /// Median error (m).
    pub median_m: f64,
    /// 90th-percentile error (m).
    pub p90_m: f64,
    /// Share of the samples within [`USEFUL_ERROR_M`].
    pub within: f64,
}

/// The samples binned by range, nearest first, empty bins left out.
pub fn bins(samples: &[RangeSample]) -> Vec<RangeBin> {
    let mut by_bin: std::collections::BTreeMap<i64, Vec<f64>> = Default::default();
    for s in samples {
        if s.range_m.is_finite() && s.error_m.is_finite() {
            let k = (s.range_m / BIN_M).floor() as i64;
            by_bin.entry(k).or_default().push(s.error_m);
        }
    }
    by_bin
        .into_iter()
        .map(|(k, mut e)| {
            e.sort_by(f64::total_cmp);
            let at = |q: f64| e[((q * (e.len() - 1) as f64).round() as usize).min(e.len() - 1)];
            RangeBin {
                from_m: k as f64 * BIN_M,
                n: e.len(),
                median_m: at(0.5),
                p90_m: at(0.9),
                within: e.iter().filter(|x| **x <= USEFUL_ERROR_M).count() as f64 / e.len() as f64,
            }
        })
        .collect()
}

/// The useful range (m) of binned samples (see the module docs) when a useful bin has
/// `share` of its fixes within [`USEFUL_ERROR_M`] ([`USEFUL_SHARE`], or [`MEDIAN_SHARE`]);
/// `None` when the nearest counted bin is already not useful, or no bin counts.
pub fn useful_range_m(bins: &[RangeBin], share: f64) -> Option<f64> {
    let mut reach = None;
    for b in bins.iter().filter(|b| b.n >= MIN_SAMPLES) {
        if b.within < share {
            break;
        }
        reach = Some(b.from_m + BIN_M);
    }
    reach
}

/// A Markdown table of two localizers' bins (`tagnav`, `thesis`): per range bin, the
/// samples, the median and 90th-percentile error (cm) and the share within 5 cm.
pub fn markdown(ours: &[RangeBin], theirs: &[RangeBin]) -> String {
    markdown_of(&[("tagnav", ours), ("thesis", theirs)])
}

/// [`markdown`] for any named columns of bins, in order.
pub fn markdown_of(columns: &[(&str, &[RangeBin])]) -> String {
    let mut s = String::from("| range to the nearest used tag |");
    for (name, _) in columns {
        s += &format!(" {name}: fixes, median / p90 (cm), within 5 cm |");
    }
    s += "\n|---|";
    s += &"---|".repeat(columns.len());
    s += "\n";
    let mut edges: Vec<f64> = columns
        .iter()
        .flat_map(|(_, v)| v.iter().map(|b| b.from_m))
        .collect();
    edges.sort_by(f64::total_cmp);
    edges.dedup();
    let cell = |v: &[RangeBin], from: f64| {
        v.iter()
            .find(|b| b.from_m == from)
            .map_or("-".to_string(), |b| {
                format!(
                    "{}, {:.1} / {:.1}, {:.0} %",
                    b.n,
                    100.0 * b.median_m,
                    100.0 * b.p90_m,
                    100.0 * b.within
                )
            })
    };
    for from in edges {
        s += &format!("| {from:.1}-{:.1} m |", from + BIN_M);
        for (_, v) in columns {
            s += &format!(" {} |", cell(v, from));
        }
        s += "\n";
    }
    s
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn at(range_m: f64, error_m: f64) -> RangeSample {
        RangeSample { range_m, error_m }
    }

    #[test]
    fn the_useful_range_ends_at_the_first_bin_past_the_error_share() {
        let mut s = Vec::new();
        for i in 0..100 {
            // 0-1 m: all good; 1.0-1.5 m: 95 % good; 1.5-2.0 m: 80 % good; 2.0-2.5 m: good.
            s.push(at(0.2 + 0.005 * i as f64, 0.01));
            s.push(at(0.7, 0.02));
            s.push(at(1.2, if i < 95 { 0.03 } else { 0.3 }));
            s.push(at(1.7, if i < 80 { 0.03 } else { 0.3 }));
            s.push(at(2.2, 0.01));
        }
        let b = bins(&s);
        assert_eq!(b.len(), 5);
        assert_eq!(b[2].from_m, 1.0);
        assert!((b[2].within - 0.95).abs() < 1e-12);
        assert_eq!(useful_range_m(&b, USEFUL_SHARE), Some(1.5));
        assert_eq!(useful_range_m(&b, MEDIAN_SHARE), Some(2.5));
    }

    #[test]
    fn the_table_has_a_column_per_localizer_and_a_row_per_bin() {
        let near: Vec<RangeSample> = (0..30).map(|_| at(0.7, 0.01)).collect();
        let mut far = near.clone();
        far.extend((0..10).map(|_| at(2.2, 0.2)));
        let (a, b) = (bins(&near), bins(&far));
        let t = markdown_of(&[("one", &a), ("two", &b), ("three", &b)]);
        let lines: Vec<&str> = t.lines().collect();
        assert_eq!(lines.len(), 4, "{t}");
        assert!(lines[0].contains("| one: fixes") && lines[0].contains("| three: fixes"));
        assert_eq!(lines[1], "|---|---|---|---|");
        assert_eq!(
            lines[2],
            "| 0.5-1.0 m | 30, 1.0 / 1.0, 100 % | 30, 1.0 / 1.0, 100 % | 30, 1.0 / 1.0, 100 % |"
        );
        assert_eq!(
            lines[3],
            "| 2.0-2.5 m | - | 10, 20.0 / 20.0, 0 % | 10, 20.0 / 20.0, 0 % |"
        );
        assert_eq!(
            markdown(&a, &b),
            markdown_of(&[("tagnav", &a), ("thesis", &b)])
        );
    }

    #[test]
    fn thin_bins_neither_break_nor_extend_the_run() {
        let mut s: Vec<RangeSample> = (0..50).map(|_| at(0.3, 0.01)).collect();
        s.extend((0..5).map(|_| at(0.8, 1.0))); // a thin bad bin
        s.extend((0..50).map(|_| at(1.3, 0.01)));
        s.extend((0..5).map(|_| at(1.8, 0.01))); // a thin good bin
        assert_eq!(useful_range_m(&bins(&s), USEFUL_SHARE), Some(1.5));
        let bad_first: Vec<RangeSample> = (0..50).map(|_| at(0.3, 0.2)).collect();
        assert_eq!(useful_range_m(&bins(&bad_first), USEFUL_SHARE), None);
    }

    #[test]
    fn a_fix_is_ranged_from_the_true_camera_to_its_nearest_used_tag() {
        let yaml = "tags:\n  - {id: 1, family: tag36h11, size: 0.1, pose: {x: 3.0, y: 0.0, z: 0.3, roll: 0, pitch: 0, yaw: 0}}\n  - {id: 2, family: tag36h11, size: 0.1, pose: {x: 0.0, y: 5.0, z: 0.3, roll: 0, pitch: 0, yaw: 0}}\n";
        let map = tagnav_io::parse_tag_map(yaml, "t.yaml").unwrap();
        let mount = Se3::from_xyz_rpy(0.5, 0.0, 0.3, 0.0, 0.0, 0.0);
        let truth = Se2::new(0.0, 0.0, 0.0);
        let fix = PoseMeasurement {
            stamp: 0.0,
            map_from_base: Se2::new(0.03, 0.04, 0.0),
            covariance: nalgebra::Matrix3::identity(),
            tags_used: vec![2, 1, 9],
            tags_rejected: vec![],
            unknown_tags: 0,
            residual_rms_px: 0.1,
        };
        let s = sample(&map, &mount, &truth, &fix).unwrap();
        assert!((s.range_m - 2.5).abs() < 1e-12, "{}", s.range_m);
        assert!((s.error_m - 0.05).abs() < 1e-12);
        let unknown = PoseMeasurement {
            tags_used: vec![9],
            ..fix
        };
        assert_eq!(sample(&map, &mount, &truth, &unknown), None);
    }
}

//! Where the entries of a world file are: a second, schema-free parse of the same YAML that
//! keeps the line of each tour stop, waypoint and of the tag list, so that the checks of
//! [`super::validate`] can name the line of what they refuse.

use serde::de::IgnoredAny;
use serde::Deserialize;
use serde_saphyr::Spanned;

/// Lines (1-based) of the entries that checks refer to; empty where unknown (a world
/// built from a document rather than a file).
#[derive(Debug, Clone, Default)]
pub(crate) struct Lines {
    /// The `tags` key's value.
    pub tags: Option<u64>,
    /// Each stop of `tour`.
    pub tour: Vec<u64>,
    /// Each point of `waypoints`.
    pub waypoints: Vec<u64>,
}

/// The part of a world file whose positions are kept; everything else is ignored.
#[derive(Deserialize)]
struct Spans {
    #[serde(default)]
    tags: Option<Spanned<IgnoredAny>>,
    #[serde(default)]
    tour: Vec<Spanned<IgnoredAny>>,
    #[serde(default)]
    waypoints: Vec<Spanned<IgnoredAny>>,
}

impl Lines {
    /// The lines of `text` (a world that already parsed; empty if this parse fails).
    pub(crate) fn of(text: &str) -> Lines {
        let Ok(spans) = serde_saphyr::from_str::<Spans>(text) else {
            return Lines::default();
        };
        let line = |s: &Spanned<IgnoredAny>| s.referenced.line();
        Lines {
            tags: spans.tags.as_ref().map(line),
            tour: spans.tour.iter().map(line).collect(),
            waypoints: spans.waypoints.iter().map(line).collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_of_the_entries() {
        let l = Lines::of("name: t\ntags: []\ntour:\n  - {x: 1, y: 2}\n  - {x: 3, y: 4}\nwaypoints: [[1, 2],\n  [3, 4]]\n");
        assert_eq!(l.tags, Some(2));
        assert_eq!(l.tour, vec![4, 5]);
        assert_eq!(l.waypoints, vec![6, 7]);
    }
}

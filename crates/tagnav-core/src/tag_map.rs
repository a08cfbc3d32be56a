//! The tag map: every tag's family, id, size and pose in the map frame.

use crate::geometry::Se3;
use crate::{CoreError, Result, TagFamilyKind};
use nalgebra::Point3;
use std::collections::HashMap;

/// One tag of the map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MappedTag {
    /// Family.
    pub family: TagFamilyKind,
    /// Id in the family.
    pub id: u32,
    /// Black border edge length (m).
    pub size: f64,
    /// Pose of the tag frame (see the crate docs: z out of the face) in the map.
    pub map_from_tag: Se3,
    /// Standard deviation of the surveyed tag position (m), if known.
    pub position_sigma: Option<f64>,
}

impl MappedTag {
    /// The four corners in the map frame, in detection order (bottom-left, bottom-right,
    /// top-right, top-left).
    pub fn corners_in_map(&self) -> [Point3<f64>; 4] {
        tag_corners(self.size).map(|p| self.map_from_tag.transform_point(&p))
    }
}

/// The corners of a tag of black border edge `size` in its own frame, detection order.
pub fn tag_corners(size: f64) -> [Point3<f64>; 4] {
    let h = size / 2.0;
    [
        Point3::new(-h, -h, 0.0),
        Point3::new(h, -h, 0.0),
        Point3::new(h, h, 0.0),
        Point3::new(-h, h, 0.0),
    ]
}

/// All tags of a map, looked up by (family, id).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TagMap {
    tags: Vec<MappedTag>,
    index: HashMap<(TagFamilyKind, u32), usize>,
}

impl TagMap {
    /// A validated map: no duplicate (family, id), sizes positive, poses finite.
    pub fn new(tags: Vec<MappedTag>) -> Result<Self> {
        let mut index = HashMap::new();
        for (i, t) in tags.iter().enumerate() {
            if !(t.size.is_finite() && t.size > 0.0) {
                return Err(CoreError::InvalidParameter {
                    name: "size",
                    value: t.size,
                    reason: "tag size must be positive and finite",
                });
            }
            let tr = t.map_from_tag.translation;
            let q = t.map_from_tag.rotation.quaternion;
            if !(tr.iter().all(|v| v.is_finite()) && q.coords.iter().all(|v| v.is_finite())) {
                return Err(CoreError::InvalidParameter {
                    name: "pose",
                    value: f64::NAN,
                    reason: "tag pose must be finite",
                });
            }
            if let Some(s) = t.position_sigma {
                if !(s.is_finite() && s >= 0.0) {
                    return Err(CoreError::InvalidParameter {
                        name: "position_sigma",
                        value: s,
                        reason: "must be non-negative and finite",
                    });
                }
            }
            if index.insert((t.family, t.id), i).is_some() {
                return Err(CoreError::DuplicateTag {
                    family: t.family.to_string(),
                    id: t.id,
                });
            }
        }
        Ok(Self { tags, index })
    }
    /// The tag with this family and id.
    pub fn get(&self, family: TagFamilyKind, id: u32) -> Option<&MappedTag> {
        self.index.get(&(family, id)).map(|&i| &self.tags[i])
    }
    /// All tags in file order.
    pub fn tags(&self) -> &[MappedTag] {
        &self.tags
    }
    /// Number of tags.
    pub fn len(&self) -> usize {
        self.tags.len()
    }
    /// True when there are no tags.
    pub fn is_empty(&self) -> bool {
        self.tags.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tag(id: u32, size: f64) -> MappedTag {
        MappedTag {
            family: TagFamilyKind::Tag36h11,
            id,
            size,
            map_from_tag: Se3::identity(),
            position_sigma: None,
        }
    }

    #[test]
    fn refuses_duplicates_and_bad_sizes() {
        assert!(matches!(
            TagMap::new(vec![tag(1, 0.1), tag(1, 0.1)]),
            Err(CoreError::DuplicateTag { id: 1, .. })
        ));
        assert!(TagMap::new(vec![tag(1, 0.0)]).is_err());
        let m = TagMap::new(vec![tag(1, 0.1), tag(2, 0.2)]);
        assert!(
            matches!(m, Ok(ref m) if m.get(TagFamilyKind::Tag36h11, 2).map(|t| t.size) == Some(0.2))
        );
    }
}

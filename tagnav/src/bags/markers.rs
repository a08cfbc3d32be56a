//! The tag map as RViz markers: a thin plate the size of each tag's black border, at its
//! pose, and its id as text in front of it.

use super::channels::header;
use super::MAP_FRAME;
use nalgebra::{Point3, Vector3 as V3};
use tagnav_core::{Se3, TagMap};
use tagnav_io::ros::convert::se3_to_pose;
use tagnav_io::ros::msg::{ColorRGBA, Marker, MarkerArray, Vector3};

/// Thickness of a tag's plate (m): thin enough to sit on its wall, thick enough to see.
const PLATE_THICKNESS_M: f64 = 0.004;
/// How far the id text stands in front of the tag face (m).
const TEXT_OFFSET_M: f64 = 0.03;

/// The markers of a tag map at `t` (s): namespace `tags` (plates) and `tag_ids` (text),
/// the marker id of both the index of the tag in the map.
pub fn tag_map_markers(map: &TagMap, t: f64) -> MarkerArray {
    let mut markers = Vec::with_capacity(2 * map.len());
    for (i, tag) in map.tags().iter().enumerate() {
        let id = i32::try_from(i).unwrap_or(i32::MAX);
        markers.push(Marker {
            header: header(t, MAP_FRAME),
            ns: "tags".into(),
            id,
            r#type: Marker::CUBE,
            action: Marker::ADD,
            pose: se3_to_pose(&tag.map_from_tag),
            scale: Vector3 {
                x: tag.size,
                y: tag.size,
                z: PLATE_THICKNESS_M,
            },
            color: ColorRGBA {
                r: 0.1,
                g: 0.1,
                b: 0.1,
                a: 1.0,
            },
            ..Marker::default()
        });
        // z is out of the tag's face (tagnav's tag frame)
        let front = tag
            .map_from_tag
            .transform_point(&Point3::new(0.0, 0.0, TEXT_OFFSET_M));
        markers.push(Marker {
            header: header(t, MAP_FRAME),
            ns: "tag_ids".into(),
            id,
            r#type: Marker::TEXT_VIEW_FACING,
            action: Marker::ADD,
            pose: se3_to_pose(&Se3::new(
                tagnav_core::So3::identity(),
                V3::new(front.x, front.y, front.z),
            )),
            scale: Vector3 {
                x: 0.0,
                y: 0.0,
                z: 0.5 * tag.size,
            },
            color: ColorRGBA {
                r: 1.0,
                g: 0.55,
                b: 0.0,
                a: 1.0,
            },
            text: format!("{} {}", tag.family.name(), tag.id),
            ..Marker::default()
        });
    }
    MarkerArray { markers }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tagnav_core::{MappedTag, TagFamilyKind};

    #[test]
    fn a_plate_and_a_label_per_tag() {
        let map = TagMap::new(vec![MappedTag {
            family: TagFamilyKind::Tag36h11,
            id: 7,
            size: 0.09,
            map_from_tag: Se3::from_xyz_rpy(1.0, 2.0, 0.3, 0.0, 0.0, 0.5),
            position_sigma: None,
        }])
        .unwrap();
        let m = tag_map_markers(&map, 3.0);
        assert_eq!(m.markers.len(), 2);
        let plate = &m.markers[0];
        assert_eq!((plate.r#type, plate.scale.x), (Marker::CUBE, 0.09));
        assert_eq!(plate.pose.position.x, 1.0);
        let label = &m.markers[1];
        assert!(label.text.ends_with(" 7"), "{}", label.text);
        // the label stands in front of the face: 3 cm along the tag's z
        let d = (label.pose.position.z - 0.3).abs()
            + ((label.pose.position.x - 1.0).powi(2) + (label.pose.position.y - 2.0).powi(2))
                .sqrt();
        assert!(d > 0.02, "label at the plate");
    }
}

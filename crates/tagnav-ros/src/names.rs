//! ROS 2 names on DDS.
//!
//! A node's topic name resolves as in rcl (REP-144 / the ROS 2 "Topic and Service name
//! mapping to DDS" design): an absolute name (`/tf`) stays as it is, a relative one
//! (`camera/image_raw`) is put under the namespace (`/robot1` -> `/robot1/camera/image_raw`),
//! `~` is not used here. The DDS topic is `rt` + the resolved name, and the DDS type of
//! `pkg/msg/Type` is `pkg::msg::dds_::Type_`.

use crate::RosError;

/// The fully qualified name of `name` in `namespace` (`""` or `"/"`: the root).
pub fn resolve_name(namespace: &str, name: &str) -> Result<String, RosError> {
    let bad = |reason: &str| RosError::Name {
        name: name.to_string(),
        reason: reason.to_string(),
    };
    check_tokens(name).map_err(|r| bad(&r))?;
    check_tokens(namespace).map_err(|r| RosError::Name {
        name: namespace.to_string(),
        reason: format!("namespace: {r}"),
    })?;
    if name.is_empty() || name == "/" {
        return Err(bad("empty"));
    }
    if name.starts_with('/') {
        return Ok(name.trim_end_matches('/').to_string());
    }
    let ns = namespace.trim_matches('/');
    Ok(if ns.is_empty() {
        format!("/{}", name.trim_end_matches('/'))
    } else {
        format!("/{ns}/{}", name.trim_end_matches('/'))
    })
}

/// Each `/`-separated token: letters, digits and `_`, not starting with a digit, no `//`.
fn check_tokens(s: &str) -> Result<(), String> {
    let inner = s.trim_start_matches('/').trim_end_matches('/');
    if inner.is_empty() {
        return Ok(());
    }
    for token in inner.split('/') {
        if token.is_empty() {
            return Err("repeated '/'".into());
        }
        if token.starts_with(|c: char| c.is_ascii_digit()) {
            return Err(format!("token {token:?} starts with a digit"));
        }
        if let Some(c) = token
            .chars()
            .find(|c| !(c.is_ascii_alphanumeric() || *c == '_'))
        {
            return Err(format!(
                "character {c:?} (letters, digits, '_' and '/' only)"
            ));
        }
    }
    Ok(())
}

/// The DDS topic of a resolved ROS topic name: `rt/robot1/odom` for `/robot1/odom`.
pub fn dds_topic_name(resolved: &str) -> String {
    format!("rt{resolved}")
}

/// The DDS type of a ROS type: `sensor_msgs::msg::dds_::Image_` for `sensor_msgs/msg/Image`.
pub fn dds_type_name(ros_type: &str) -> Result<String, RosError> {
    let parts: Vec<&str> = ros_type.split('/').collect();
    match parts.as_slice() {
        [pkg, kind, name] if !pkg.is_empty() && !name.is_empty() => {
            Ok(format!("{pkg}::{kind}::dds_::{name}_"))
        }
        _ => Err(RosError::Name {
            name: ros_type.to_string(),
            reason: "a ROS type is package/msg/Type".into(),
        }),
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn names_resolve_as_rcl_does() {
        assert_eq!(resolve_name("", "odom").unwrap(), "/odom");
        assert_eq!(resolve_name("/", "odom").unwrap(), "/odom");
        assert_eq!(
            resolve_name("/robot1", "camera/image_raw").unwrap(),
            "/robot1/camera/image_raw"
        );
        assert_eq!(resolve_name("robot1/", "odom").unwrap(), "/robot1/odom");
        assert_eq!(resolve_name("/robot1", "/tf").unwrap(), "/tf");
        assert!(resolve_name("", "").is_err());
        assert!(resolve_name("", "a//b").is_err());
        assert!(resolve_name("", "cam-1").is_err());
        assert!(resolve_name("", "1cam").is_err());
        assert!(resolve_name("bad ns", "odom").is_err());
    }

    #[test]
    fn dds_names_follow_the_rmw_mapping() {
        assert_eq!(dds_topic_name("/tf"), "rt/tf");
        assert_eq!(
            dds_type_name("sensor_msgs/msg/Image").unwrap(),
            "sensor_msgs::msg::dds_::Image_"
        );
        assert_eq!(
            dds_type_name("tf2_msgs/msg/TFMessage").unwrap(),
            "tf2_msgs::msg::dds_::TFMessage_"
        );
        assert!(dds_type_name("Image").is_err());
    }
}

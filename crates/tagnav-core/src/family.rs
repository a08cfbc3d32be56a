//! AprilTag families: names (this file); code tables, bit layouts and bitmap rendering are
//! added by `tagnav-vision`'s owner in this module so that the simulator can render tags
//! without depending on the detector.

use crate::CoreError;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// The AprilTag 3 families tagnav knows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum TagFamilyKind {
    #[serde(rename = "tag16h5")]
    Tag16h5,
    #[serde(rename = "tag25h9")]
    Tag25h9,
    #[serde(rename = "tag36h10")]
    Tag36h10,
    #[serde(rename = "tag36h11")]
    Tag36h11,
    #[serde(rename = "tagCircle21h7")]
    TagCircle21h7,
    #[serde(rename = "tagStandard41h12")]
    TagStandard41h12,
    #[serde(rename = "tagStandard52h13")]
    TagStandard52h13,
}

impl TagFamilyKind {
    /// Every family, in a fixed order.
    pub const ALL: [TagFamilyKind; 7] = [
        Self::Tag16h5,
        Self::Tag25h9,
        Self::Tag36h10,
        Self::Tag36h11,
        Self::TagCircle21h7,
        Self::TagStandard41h12,
        Self::TagStandard52h13,
    ];
    /// The name AprilTag 3 uses (`tag36h11`, `tagStandard41h12`, ...).
    pub fn name(&self) -> &'static str {
        match self {
            Self::Tag16h5 => "tag16h5",
            Self::Tag25h9 => "tag25h9",
            Self::Tag36h10 => "tag36h10",
            Self::Tag36h11 => "tag36h11",
            Self::TagCircle21h7 => "tagCircle21h7",
            Self::TagStandard41h12 => "tagStandard41h12",
            Self::TagStandard52h13 => "tagStandard52h13",
        }
    }
}

impl fmt::Display for TagFamilyKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for TagFamilyKind {
    type Err = CoreError;
    /// Accepts AprilTag 3's names and its aliases `tag41h12`, `tag52h13`, `tag21h7`.
    fn from_str(s: &str) -> Result<Self, CoreError> {
        Ok(match s {
            "tag16h5" => Self::Tag16h5,
            "tag25h9" => Self::Tag25h9,
            "tag36h10" => Self::Tag36h10,
            "tag36h11" => Self::Tag36h11,
            "tagCircle21h7" | "tag21h7" => Self::TagCircle21h7,
            "tagStandard41h12" | "tag41h12" => Self::TagStandard41h12,
            "tagStandard52h13" | "tag52h13" => Self::TagStandard52h13,
            _ => return Err(CoreError::UnknownFamily(s.to_string())),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for f in TagFamilyKind::ALL {
            assert_eq!(f.name().parse::<TagFamilyKind>(), Ok(f));
        }
        assert!("tag99h1".parse::<TagFamilyKind>().is_err());
    }
}

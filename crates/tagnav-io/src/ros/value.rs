//! A message's fields as a generic tree ([`RosValue`]): for dumping a message whose type
//! the caller does not know statically, and for tests that compare with other tools.

use super::CdrField;

/// One field's value.
#[derive(Debug, Clone, PartialEq)]
pub enum RosValue {
    /// `bool`.
    Bool(bool),
    /// Unsigned integers (`uint8` .. `uint32`).
    UInt(u64),
    /// Signed integers (`int32`).
    Int(i64),
    /// `float32`.
    F32(f32),
    /// `float64`.
    F64(f64),
    /// `string`.
    Text(String),
    /// `uint8[]`.
    Bytes(Vec<u8>),
    /// Any other sequence or fixed array.
    List(Vec<RosValue>),
    /// A nested message: field names and values in ROS order.
    Struct(Vec<(&'static str, RosValue)>),
}

/// Values that can be shown as a [`RosValue`] (every [`CdrField`]).
pub trait ToRosValue: CdrField {
    /// The value as a tree.
    fn to_ros_value(&self) -> RosValue;
}

macro_rules! scalar {
    ($($t:ty => $v:ident),*) => {$(
        impl ToRosValue for $t {
            fn to_ros_value(&self) -> RosValue {
                RosValue::$v((*self).into())
            }
        }
    )*};
}

scalar!(bool => Bool, u8 => UInt, u16 => UInt, u32 => UInt, i32 => Int, f32 => F32, f64 => F64);

impl ToRosValue for String {
    fn to_ros_value(&self) -> RosValue {
        RosValue::Text(self.clone())
    }
}

impl ToRosValue for Vec<u8> {
    fn to_ros_value(&self) -> RosValue {
        RosValue::Bytes(self.clone())
    }
}

macro_rules! seq_value {
    ($($t:ty),*) => {$(
        impl ToRosValue for Vec<$t> {
            fn to_ros_value(&self) -> RosValue {
                RosValue::List(self.iter().map(ToRosValue::to_ros_value).collect())
            }
        }
    )*};
}

seq_value!(bool, u16, u32, i32, f32, f64, String);

impl<T: ToRosValue + Copy + Default, const N: usize> ToRosValue for [T; N] {
    fn to_ros_value(&self) -> RosValue {
        RosValue::List(self.iter().map(ToRosValue::to_ros_value).collect())
    }
}

/// A field's ROS name from its Rust identifier (`r#type` is `type`).
pub fn field_name(ident: &'static str) -> &'static str {
    ident.strip_prefix("r#").unwrap_or(ident)
}

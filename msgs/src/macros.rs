//! `ros_message!`: declares a wire struct and derives its ROS description from the same tokens.

/// Declares a message struct, field for field with its `.msg` file.
///
/// ```ignore
/// ros_message! {
///     /// doc
///     #[derive(Default)]
///     pub struct Point in "geometry_msgs"/"msg", definition = include_str!("...") {
///         pub x: f64,
///     }
///     consts { pub const FOO: u8 = 1; }
/// }
/// ```
/// Serde attributes on fields pass through (`#[serde(with = "serde_bytes")]` for `uint8[]`).
/// Every struct takes `#[serde(default)]` so YAML may leave fields out, as `ros2 topic pub` allows,
/// and `deny_unknown_fields` so a misspelt field is an error rather than silently dropped.
macro_rules! ros_message {
    (
        $(#[$meta:meta])*
        pub struct $name:ident in $pkg:literal / $kind:literal, definition = $def:expr, {
            $( $(#[$fmeta:meta])* pub $field:ident : $ty:ty ),* $(,)?
        }
        $( consts { $( $(#[$cmeta:meta])* pub const $cname:ident : $cty:ty = $cval:expr ; )* } )?
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
        #[cfg_attr(test, derive(proptest_derive::Arbitrary))]
        #[serde(default, deny_unknown_fields)]
        pub struct $name {
            $( $(#[$fmeta])* pub $field: $ty, )*
        }

        $(
        impl $name {
            $( $(#[$cmeta])* pub const $cname: $cty = $cval; )*
        }
        )?

        #[cfg(feature = "ros2-client")]
        impl ros2_client::Message for $name {}

        impl $crate::RosType for $name {
            fn ros_type() -> ::std::string::String {
                concat!($pkg, "/", stringify!($name)).to_string()
            }
            fn collect_message_types(out: &mut Vec<$crate::MessageType>) {
                let me = $crate::MessageType {
                    type_name: <$name as $crate::RosMessage>::TYPE_NAME,
                    definition: <$name as $crate::RosMessage>::definition(),
                    fields: <$name as $crate::RosMessage>::fields,
                };
                if out.contains(&me) {
                    return;
                }
                out.push(me);
                $( <$ty as $crate::RosType>::collect_message_types(out); )*
            }
        }

        impl $crate::RosMessage for $name {
            const TYPE_NAME: &'static str = concat!($pkg, "/", $kind, "/", stringify!($name));
            const PACKAGE: &'static str = $pkg;
            const KIND: &'static str = $kind;
            const NAME: &'static str = stringify!($name);
            fn fields() -> Vec<$crate::FieldSpec> {
                vec![ $( $crate::FieldSpec {
                    name: stringify!($field).to_string(),
                    ros_type: <$ty as $crate::RosType>::ros_type(),
                } ),* ]
            }
            fn constants() -> Vec<$crate::ConstantSpec> {
                #[allow(unused_mut)]
                let mut v = Vec::new();
                $( $( v.push($crate::ConstantSpec {
                    name: stringify!($cname).to_string(),
                    ros_type: <$cty as $crate::RosType>::ros_type(),
                    value: stringify!($cval).to_string(),
                }); )* )?
                v
            }
            fn definition() -> &'static str {
                $def
            }
        }
    };
}

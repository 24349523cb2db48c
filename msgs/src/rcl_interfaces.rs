//! rcl_interfaces: Log, the payload of `/rosout` (so the CLI can echo it and bags can hold it).

use crate::builtin_interfaces::Time;

ros_message! {
    /// `byte` constants in the `.msg`; CDR lays out `byte` and `uint8` identically.
    #[derive(Default)]
    pub struct Log in "rcl_interfaces"/"msg",
        definition = include_str!("../interfaces/rcl_interfaces/msg/Log.msg"), {
        pub stamp: Time,
        pub level: u8,
        pub name: String,
        pub msg: String,
        pub file: String,
        pub function: String,
        pub line: u32,
    }
    consts {
        pub const DEBUG: u8 = 10;
        pub const INFO: u8 = 20;
        pub const WARN: u8 = 30;
        pub const ERROR: u8 = 40;
        pub const FATAL: u8 = 50;
    }
}

//! builtin_interfaces: Time and Duration.

ros_message! {
    /// A point in time: seconds and nanoseconds since the epoch (or the simulation start).
    #[derive(Default, Copy, Eq, Hash, PartialOrd, Ord)]
    pub struct Time in "builtin_interfaces"/"msg",
        definition = include_str!("../interfaces/builtin_interfaces/msg/Time.msg"), {
        pub sec: i32,
        pub nanosec: u32,
    }
}

ros_message! {
    /// A span of time.
    #[derive(Default, Copy, Eq, Hash, PartialOrd, Ord)]
    pub struct Duration in "builtin_interfaces"/"msg",
        definition = include_str!("../interfaces/builtin_interfaces/msg/Duration.msg"), {
        pub sec: i32,
        pub nanosec: u32,
    }
}

impl Time {
    /// Time from nanoseconds since the epoch. Times before the epoch or after 2038 saturate.
    pub fn from_nanos(ns: i64) -> Self {
        let sec = ns.div_euclid(1_000_000_000);
        let nanosec = ns.rem_euclid(1_000_000_000) as u32;
        match i32::try_from(sec) {
            Ok(sec) => Time { sec, nanosec },
            Err(_) if sec < 0 => Time { sec: i32::MIN, nanosec: 0 },
            Err(_) => Time { sec: i32::MAX, nanosec: 999_999_999 },
        }
    }

    /// Nanoseconds since the epoch.
    pub fn as_nanos(&self) -> i64 {
        self.sec as i64 * 1_000_000_000 + self.nanosec as i64
    }

    /// Seconds since the epoch as a float (for logs and plots).
    pub fn as_secs_f64(&self) -> f64 {
        self.sec as f64 + self.nanosec as f64 * 1e-9
    }
}

impl Duration {
    pub fn from_nanos(ns: i64) -> Self {
        let t = Time::from_nanos(ns);
        Duration { sec: t.sec, nanosec: t.nanosec }
    }

    pub fn as_nanos(&self) -> i64 {
        self.sec as i64 * 1_000_000_000 + self.nanosec as i64
    }
}

impl From<std::time::Duration> for Duration {
    fn from(d: std::time::Duration) -> Self {
        Duration::from_nanos(i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nanos_round_trip_including_negative_times() {
        // -1 ns is one nanosecond before the epoch: sec = -1, nanosec = 999_999_999.
        let t = Time::from_nanos(-1);
        assert_eq!(t, Time { sec: -1, nanosec: 999_999_999 });
        assert_eq!(t.as_nanos(), -1);
        assert_eq!(Time::from_nanos(1_500_000_000), Time { sec: 1, nanosec: 500_000_000 });
    }
}

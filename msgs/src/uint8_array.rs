//! Serde for `uint8[]` fields (image and cloud data): one block of bytes in binary formats (CDR,
//! where element-by-element would cost a call per byte), a list of numbers in human-readable ones
//! (YAML), as `ros2 topic echo` prints them.

use serde::{Deserialize, Deserializer, Serialize, Serializer};

pub fn serialize<S: Serializer>(data: &[u8], s: S) -> Result<S::Ok, S::Error> {
    if s.is_human_readable() {
        data.serialize(s)
    } else {
        serde_bytes::serialize(data, s)
    }
}

pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<u8>, D::Error> {
    if d.is_human_readable() {
        Vec::<u8>::deserialize(d)
    } else {
        serde_bytes::ByteBuf::deserialize(d).map(|b| b.into_vec())
    }
}

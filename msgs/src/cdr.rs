//! CDR encoding as ROS 2 puts it on the wire and in bags: a 4-byte encapsulation header
//! (`00 01 00 00` = CDR little endian; `00 00 00 00` = big endian) followed by the body.

use crate::{MsgError, RosMessage};
use cdr_encoding::{from_bytes, to_vec};

/// Encapsulation header of little-endian plain CDR, what every ROS 2 rmw writes on x86 and ARM.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];
const CDR_BE_HEADER: [u8; 4] = [0x00, 0x00, 0x00, 0x00];

/// Serialises a message with the little-endian encapsulation header.
pub fn encode<M: RosMessage>(msg: &M) -> Result<Vec<u8>, MsgError> {
    let body = to_vec::<M, byteorder_le::LE>(msg).map_err(|e| MsgError::Cdr {
        type_name: M::TYPE_NAME.to_string(),
        reason: e.to_string(),
    })?;
    let mut out = Vec::with_capacity(body.len() + 4);
    out.extend_from_slice(&CDR_LE_HEADER);
    out.extend_from_slice(&body);
    Ok(out)
}

/// Parses a payload that starts with an encapsulation header (either byte order).
pub fn decode<M: RosMessage>(payload: &[u8]) -> Result<M, MsgError> {
    let err = |reason: String| MsgError::Cdr { type_name: M::TYPE_NAME.to_string(), reason };
    if payload.len() < 4 {
        return Err(err(format!("{} bytes is shorter than the 4-byte encapsulation header", payload.len())));
    }
    let (header, body) = payload.split_at(4);
    let decoded = if header[..2] == CDR_LE_HEADER[..2] {
        from_bytes::<M, byteorder_le::LE>(body)
    } else if header[..2] == CDR_BE_HEADER[..2] {
        from_bytes::<M, byteorder_le::BE>(body)
    } else {
        return Err(err(format!(
            "encapsulation {:02x} {:02x} is not plain CDR (expected 00 01 or 00 00)",
            header[0], header[1]
        )));
    };
    decoded.map(|(m, _consumed)| m).map_err(|e| err(e.to_string()))
}

/// cdr-encoding is generic over byteorder's byte-order types.
mod byteorder_le {
    pub use byteorder::{BigEndian as BE, LittleEndian as LE};
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry_msgs::Point;
    use crate::std_msgs::String as RosString;

    #[test]
    fn point_has_header_then_three_little_endian_doubles() {
        // 4 header bytes + 3 * 8 bytes; x = 1.0 is 0x3ff0000000000000, little endian.
        let bytes = encode(&Point { x: 1.0, y: 0.0, z: 0.0 }).unwrap();
        assert_eq!(bytes.len(), 28);
        assert_eq!(&bytes[..4], &CDR_LE_HEADER);
        assert_eq!(&bytes[4..12], &[0, 0, 0, 0, 0, 0, 0xf0, 0x3f]);
    }

    #[test]
    fn string_is_length_prefixed_and_nul_terminated() {
        // "hi" -> length 3 (with the NUL), then 'h' 'i' 0.
        let bytes = encode(&RosString { data: "hi".into() }).unwrap();
        assert_eq!(&bytes[4..], &[3, 0, 0, 0, b'h', b'i', 0]);
    }

    #[test]
    fn short_or_foreign_payloads_are_errors_naming_the_type() {
        let e = decode::<Point>(&[0, 1]).unwrap_err().to_string();
        assert!(e.contains("geometry_msgs/msg/Point") && e.contains("shorter"), "{e}");
        let e = decode::<Point>(&[0, 7, 0, 0, 1, 2, 3]).unwrap_err().to_string();
        assert!(e.contains("not plain CDR"), "{e}");
        let e = decode::<Point>(&CDR_LE_HEADER).unwrap_err().to_string();
        assert!(e.contains("geometry_msgs/msg/Point"), "{e}");
    }

    #[test]
    fn big_endian_payloads_decode() {
        let mut be = CDR_BE_HEADER.to_vec();
        be.extend_from_slice(&2.0f64.to_be_bytes());
        be.extend_from_slice(&0.0f64.to_be_bytes());
        be.extend_from_slice(&(-1.0f64).to_be_bytes());
        assert_eq!(decode::<Point>(&be).unwrap(), Point { x: 2.0, y: 0.0, z: -1.0 });
    }
}

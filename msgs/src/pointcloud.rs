//! Build a PointCloud2 from typed columns and read columns back.
//!
//! Clouds here are unorganised (`height = 1`), little endian and densely packed in the order the
//! columns are given. Reading accepts any layout ROS allows (padding, organised clouds) but rejects
//! what would be misread: a missing field, a different datatype, a buffer shorter than the layout
//! says, or big-endian data.

use crate::sensor_msgs::{PointCloud2, PointField};
use crate::std_msgs::Header;

/// Why a cloud could not be built or read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CloudError {
    #[error("no field '{name}' (the cloud has: {available})")]
    MissingField { name: String, available: String },
    #[error("field '{name}' has datatype {found} ({found_name}), expected {expected} ({expected_name})")]
    WrongDatatype { name: String, expected: u8, expected_name: &'static str, found: u8, found_name: &'static str },
    #[error("field '{name}' has count {count}; only scalar columns (count 1) are read")]
    NotScalar { name: String, count: u32 },
    #[error("data is {got} bytes but the layout needs {needed} (height {height} x row_step {row_step})")]
    ShortBuffer { needed: usize, got: usize, height: u32, row_step: u32 },
    #[error("field '{name}' at offset {offset} + {size} bytes does not fit in point_step {point_step}")]
    FieldOutsidePoint { name: String, offset: u32, size: u64, point_step: u32 },
    #[error("row_step {row_step} is less than width {width} x point_step {point_step}")]
    BadRowStep { row_step: u32, width: u32, point_step: u32 },
    #[error("big-endian clouds are not supported (is_bigendian = true)")]
    BigEndian,
    #[error("column '{name}' has {got} values, expected {expected} (one per point)")]
    LengthMismatch { name: String, expected: usize, got: usize },
    #[error("column '{name}' is given twice")]
    DuplicateField { name: String },
    #[error("{points} points of {point_step} bytes do not fit a PointCloud2 (width and row_step are u32)")]
    TooLarge { points: usize, point_step: u64 },
    #[error("height {height} x row_step {row_step} bytes overflows the address space")]
    SizeOverflow { height: u32, row_step: u32 },
}

/// A scalar type a PointCloud2 column can hold.
pub trait CloudScalar: Copy + Default + 'static {
    const DATATYPE: u8;
    const SIZE: usize;
    fn write_le(self, out: &mut [u8]);
    fn read_le(bytes: &[u8]) -> Self;
}

macro_rules! scalar {
    ($($t:ty => $dt:expr),* $(,)?) => {$(
        impl CloudScalar for $t {
            const DATATYPE: u8 = $dt;
            const SIZE: usize = std::mem::size_of::<$t>();
            fn write_le(self, out: &mut [u8]) {
                out.copy_from_slice(&self.to_le_bytes());
            }
            fn read_le(bytes: &[u8]) -> Self {
                let mut b = [0u8; std::mem::size_of::<$t>()];
                b.copy_from_slice(&bytes[..Self::SIZE]);
                <$t>::from_le_bytes(b)
            }
        }
    )*};
}
scalar!(i8 => PointField::INT8, u8 => PointField::UINT8, i16 => PointField::INT16,
    u16 => PointField::UINT16, i32 => PointField::INT32, u32 => PointField::UINT32,
    f32 => PointField::FLOAT32, f64 => PointField::FLOAT64);

/// Name of a PointField datatype constant, for error messages.
pub fn datatype_name(dt: u8) -> &'static str {
    match dt {
        PointField::INT8 => "INT8",
        PointField::UINT8 => "UINT8",
        PointField::INT16 => "INT16",
        PointField::UINT16 => "UINT16",
        PointField::INT32 => "INT32",
        PointField::UINT32 => "UINT32",
        PointField::FLOAT32 => "FLOAT32",
        PointField::FLOAT64 => "FLOAT64",
        _ => "unknown",
    }
}

fn datatype_size(dt: u8) -> usize {
    match dt {
        PointField::INT8 | PointField::UINT8 => 1,
        PointField::INT16 | PointField::UINT16 => 2,
        PointField::INT32 | PointField::UINT32 | PointField::FLOAT32 => 4,
        PointField::FLOAT64 => 8,
        _ => 0,
    }
}

type Writer<'a> = Box<dyn Fn(usize, &mut [u8]) + 'a>;

/// Builds a cloud column by column: `CloudBuilder::new(n).column("x", &xs)?...build(header)`.
pub struct CloudBuilder<'a> {
    points: usize,
    fields: Vec<PointField>,
    writers: Vec<Writer<'a>>,
    point_step: u32,
}

impl<'a> CloudBuilder<'a> {
    /// A builder for a cloud of `points` points.
    pub fn new(points: usize) -> Self {
        CloudBuilder { points, fields: Vec::new(), writers: Vec::new(), point_step: 0 }
    }

    /// Appends a column; it must hold exactly one value per point, and the points must still fit
    /// the message's u32 `width` and `row_step` (checked here, so that `build` cannot overflow).
    pub fn column<T: CloudScalar>(mut self, name: &str, values: &'a [T]) -> Result<Self, CloudError> {
        let point_step = self.point_step as u64 + T::SIZE as u64;
        let fits = u32::try_from(self.points).is_ok() && (self.points as u64).checked_mul(point_step).is_some_and(|row| row <= u32::MAX as u64);
        if !fits {
            return Err(CloudError::TooLarge { points: self.points, point_step });
        }
        if values.len() != self.points {
            return Err(CloudError::LengthMismatch { name: name.into(), expected: self.points, got: values.len() });
        }
        if self.fields.iter().any(|f| f.name == name) {
            return Err(CloudError::DuplicateField { name: name.into() });
        }
        let offset = self.point_step as usize;
        self.fields.push(PointField { name: name.into(), offset: offset as u32, datatype: T::DATATYPE, count: 1 });
        self.writers.push(Box::new(move |i, point: &mut [u8]| values[i].write_le(&mut point[offset..offset + T::SIZE])));
        self.point_step += T::SIZE as u32;
        Ok(self)
    }

    /// Lays the columns out point by point. With no column at all the cloud has no layout
    /// to check; its `width` is then the point count cut to u32.
    pub fn build(self, header: Header) -> PointCloud2 {
        let step = self.point_step as usize;
        let mut data = vec![0u8; step * self.points];
        for (i, point) in data.chunks_exact_mut(step.max(1)).enumerate().take(self.points) {
            for w in &self.writers {
                w(i, point);
            }
        }
        PointCloud2 {
            header,
            height: 1,
            width: self.points as u32,
            fields: self.fields,
            is_bigendian: false,
            point_step: self.point_step,
            row_step: self.point_step * self.points as u32,
            data,
            is_dense: true,
        }
    }
}

impl PointCloud2 {
    /// Number of points (`width x height`). The product always fits a u64; only where `usize`
    /// is 32 bits can it be too large, and such a cloud could not be in memory (saturates).
    pub fn len(&self) -> usize {
        usize::try_from(self.width as u64 * self.height as u64).unwrap_or(usize::MAX)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Names of the fields, in order.
    pub fn field_names(&self) -> Vec<&str> {
        self.fields.iter().map(|f| f.name.as_str()).collect()
    }

    /// Reads one scalar column, checking the layout first.
    pub fn read_column<T: CloudScalar>(&self, name: &str) -> Result<Vec<T>, CloudError> {
        if self.is_bigendian {
            return Err(CloudError::BigEndian);
        }
        let field = self.fields.iter().find(|f| f.name == name).ok_or_else(|| CloudError::MissingField {
            name: name.into(),
            available: self.field_names().join(", "),
        })?;
        if field.datatype != T::DATATYPE {
            return Err(CloudError::WrongDatatype {
                name: name.into(),
                expected: T::DATATYPE,
                expected_name: datatype_name(T::DATATYPE),
                found: field.datatype,
                found_name: datatype_name(field.datatype),
            });
        }
        if field.count != 1 {
            return Err(CloudError::NotScalar { name: name.into(), count: field.count });
        }
        self.check_layout()?;
        let (ps, rs, off) = (self.point_step as usize, self.row_step as usize, field.offset as usize);
        let mut out = Vec::with_capacity(self.len());
        for row in 0..self.height as usize {
            let row_bytes = &self.data[row * rs..row * rs + rs];
            for p in 0..self.width as usize {
                out.push(T::read_le(&row_bytes[p * ps + off..p * ps + off + T::SIZE]));
            }
        }
        Ok(out)
    }

    /// The x, y, z float32 columns as points.
    pub fn read_xyz(&self) -> Result<Vec<[f32; 3]>, CloudError> {
        let x = self.read_column::<f32>("x")?;
        let y = self.read_column::<f32>("y")?;
        let z = self.read_column::<f32>("z")?;
        Ok(x.into_iter().zip(y).zip(z).map(|((x, y), z)| [x, y, z]).collect())
    }

    /// Checks that every field fits in a point, points fit in a row, and rows fit in the data.
    pub fn check_layout(&self) -> Result<(), CloudError> {
        for f in &self.fields {
            // At most 8 x (2^32 - 1) + 2^32 - 1: no u64 overflow.
            let size = datatype_size(f.datatype) as u64 * f.count as u64;
            if f.offset as u64 + size > self.point_step as u64 {
                return Err(CloudError::FieldOutsidePoint {
                    name: f.name.clone(),
                    offset: f.offset,
                    size,
                    point_step: self.point_step,
                });
            }
        }
        if (self.row_step as u64) < self.width as u64 * self.point_step as u64 {
            return Err(CloudError::BadRowStep { row_step: self.row_step, width: self.width, point_step: self.point_step });
        }
        let needed = (self.height as usize)
            .checked_mul(self.row_step as usize)
            .ok_or(CloudError::SizeOverflow { height: self.height, row_step: self.row_step })?;
        if self.data.len() < needed {
            return Err(CloudError::ShortBuffer {
                needed,
                got: self.data.len(),
                height: self.height,
                row_step: self.row_step,
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn particles() -> PointCloud2 {
        let (x, y, z) = ([0.1f32, 0.2], [1.0f32, 2.0], [-0.5f32, 0.5]);
        let object = [1u32, 2];
        CloudBuilder::new(2)
            .column("x", &x).unwrap()
            .column("y", &y).unwrap()
            .column("z", &z).unwrap()
            .column("object", &object).unwrap()
            .build(Header::default())
    }

    #[test]
    fn layout_is_packed_in_column_order() {
        // x y z object = 4 columns of 4 bytes: point_step 16, offsets 0 4 8 12; 2 points = 32 bytes.
        let c = particles();
        assert_eq!(c.point_step, 16);
        assert_eq!(c.fields.iter().map(|f| f.offset).collect::<Vec<_>>(), [0, 4, 8, 12]);
        assert_eq!(c.data.len(), 32);
        assert_eq!(&c.data[12..16], &1u32.to_le_bytes());
    }

    #[test]
    fn columns_read_back() {
        let c = particles();
        assert_eq!(c.read_column::<u32>("object").unwrap(), [1, 2]);
        assert_eq!(c.read_xyz().unwrap(), [[0.1, 1.0, -0.5], [0.2, 2.0, 0.5]]);
    }

    #[test]
    fn bad_clouds_are_named_errors() {
        let c = particles();
        assert!(matches!(c.read_column::<f32>("q_x"), Err(CloudError::MissingField { .. })));
        let e = c.read_column::<f32>("object").unwrap_err();
        assert!(e.to_string().contains("UINT32") && e.to_string().contains("FLOAT32"), "{e}");
        let mut short = c.clone();
        short.data.truncate(31);
        assert!(matches!(short.read_column::<f32>("x"), Err(CloudError::ShortBuffer { needed: 32, got: 31, .. })));
        let mut be = c.clone();
        be.is_bigendian = true;
        assert_eq!(be.read_column::<f32>("x"), Err(CloudError::BigEndian));
        let mut outside = c;
        outside.fields[3].offset = 14;
        assert!(matches!(outside.read_column::<f32>("x"), Err(CloudError::FieldOutsidePoint { .. })));
    }

    #[test]
    fn builder_rejects_a_cloud_too_large_for_its_u32_sizes() {
        // 2^30 points x 4 bytes = 2^32 > u32::MAX: row_step would overflow. Checked before the
        // column's length, so the test needs no 4 GB column.
        let e = CloudBuilder::new(1 << 30).column("x", &[0.0f32; 0]).err();
        assert_eq!(e, Some(CloudError::TooLarge { points: 1 << 30, point_step: 4 }));
        // One point of three 4-byte columns is fine: point_step 12.
        let b = CloudBuilder::new(1).column("x", &[0.0f32]).unwrap().column("y", &[0.0f32]).unwrap().column("z", &[0.0f32]).unwrap();
        assert_eq!(b.build(Header::default()).row_step, 12);
    }

    #[test]
    fn builder_rejects_ragged_columns() {
        let r = CloudBuilder::new(3).column("x", &[0.0f32; 2]);
        assert!(matches!(r, Err(CloudError::LengthMismatch { expected: 3, got: 2, .. })));
    }

    #[test]
    fn padded_rows_are_read_with_row_step() {
        // Two rows of one point each, with 4 padding bytes after each point.
        let mut c = CloudBuilder::new(2).column("x", &[3.0f32, 4.0]).unwrap().build(Header::default());
        c.height = 2;
        c.width = 1;
        c.row_step = 8;
        c.data = [3.0f32.to_le_bytes(), [0; 4], 4.0f32.to_le_bytes(), [0; 4]].concat();
        assert_eq!(c.read_column::<f32>("x").unwrap(), [3.0, 4.0]);
    }
}

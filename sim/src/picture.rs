//! Pictures of what the sensors see: camera colour frames, depth and flow fields as PNG.

use std::path::Path;

/// Writes 8-bit RGB pixels (row-major) as a PNG file.
pub fn write_rgb_png(path: &Path, width: u32, height: u32, rgb: &[u8]) -> std::io::Result<()> {
    let file = std::io::BufWriter::new(std::fs::File::create(path)?);
    let mut enc = png::Encoder::new(file, width, height);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut w = enc.write_header().map_err(std::io::Error::other)?;
    w.write_image_data(rgb).map_err(std::io::Error::other)
}

/// HSV (h in [0, 1), s, v in [0, 1]) to RGB.
fn hsv(h: f32, s: f32, v: f32) -> [u8; 3] {
    let i = (h * 6.0).floor();
    let f = h * 6.0 - i;
    let (p, q, t) = (v * (1.0 - s), v * (1.0 - f * s), v * (1.0 - (1.0 - f) * s));
    let (r, g, b) = match i as i32 % 6 {
        0 => (v, t, p),
        1 => (q, v, p),
        2 => (p, v, t),
        3 => (p, q, v),
        4 => (t, p, v),
        _ => (v, p, q),
    };
    [(r * 255.0) as u8, (g * 255.0) as u8, (b * 255.0) as u8]
}

/// A flow field in the usual colour wheel: hue = direction, brightness = magnitude up to `max`.
pub fn flow_to_rgb(flow: &[[f32; 2]], max: f32) -> Vec<u8> {
    let max = max.max(1e-6);
    flow.iter()
        .flat_map(|f| {
            let mag = (f[0] * f[0] + f[1] * f[1]).sqrt();
            let angle = f[1].atan2(f[0]) / std::f32::consts::TAU + 0.5;
            hsv(angle.fract(), 1.0, (mag / max).min(1.0))
        })
        .collect()
}

/// Depth (mm) as grey, near = bright, between `near_mm` and `far_mm`; no return is black.
pub fn depth_to_rgb(depth_mm: &[u16], near_mm: u16, far_mm: u16) -> Vec<u8> {
    depth_mm
        .iter()
        .flat_map(|&d| {
            if d == 0 {
                return [0, 0, 0];
            }
            let x = 1.0 - (d.saturating_sub(near_mm)) as f32 / (far_mm.saturating_sub(near_mm)).max(1) as f32;
            let g = (x.clamp(0.0, 1.0) * 255.0) as u8;
            [g, g, g]
        })
        .collect()
}

/// Scales an image up by an integer factor (small bubble images are hard to see otherwise).
pub fn upscale(rgb: &[u8], width: u32, height: u32, k: u32) -> Vec<u8> {
    let mut out = Vec::with_capacity(rgb.len() * (k * k) as usize);
    for v in 0..height * k {
        for u in 0..width * k {
            let i = (((v / k) * width + u / k) * 3) as usize;
            out.extend_from_slice(&rgb[i..i + 3]);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colours_and_png_round_trip() {
        // Zero flow is black; full flow to +u is hue 0.5 (cyan); depth at near is white.
        assert_eq!(flow_to_rgb(&[[0.0, 0.0]], 1.0), [0, 0, 0]);
        assert_eq!(flow_to_rgb(&[[1.0, 0.0]], 1.0), [0, 255, 255]);
        assert_eq!(depth_to_rgb(&[100, 0], 100, 200), [255, 255, 255, 0, 0, 0]);
        assert_eq!(upscale(&[1, 2, 3], 1, 1, 2), [1, 2, 3, 1, 2, 3, 1, 2, 3, 1, 2, 3]);
        let p = std::env::temp_dir().join(format!("robopack_png_{}.png", std::process::id()));
        write_rgb_png(&p, 2, 1, &[255, 0, 0, 0, 255, 0]).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
        std::fs::remove_file(&p).ok();
    }
}

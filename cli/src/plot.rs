//! Line and scatter plots as PNG (loss curves, probe accuracy, latent PCA), drawn directly into
//! an RGB raster, with a title, tick labels, axis names and a legend in a small built-in bitmap
//! font ([`text`]).

use std::path::Path;

/// One curve, plotted against its index mapped onto the x range; `label` goes in the legend.
pub struct Series<'a> {
    pub values: &'a [f64],
    pub colour: [u8; 3],
    pub label: &'a str,
}

/// What a plot is about: its title, the x axis' name and the x values of the first and the
/// last point (points in between are evenly spaced).
pub struct Axes<'a> {
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub x_range: (f64, f64),
}

const BLACK: [u8; 3] = [0, 0, 0];
const GREY: [u8; 3] = [90, 90, 90];
const LEFT: usize = 64;
const RIGHT: usize = 16;
const TOP: usize = 30;
const BOTTOM: usize = 40;

/// 5 x 7 glyphs, one row per entry (top first), bit 4 the leftmost pixel. Lower case is drawn
/// as upper case; a character not here is drawn as a hollow box.
fn glyph(c: char) -> [u8; 7] {
    match c.to_ascii_uppercase() {
        '0' => [0x0e, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0e],
        '1' => [0x04, 0x0c, 0x04, 0x04, 0x04, 0x04, 0x0e],
        '2' => [0x0e, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1f],
        '3' => [0x1f, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0e],
        '4' => [0x02, 0x06, 0x0a, 0x12, 0x1f, 0x02, 0x02],
        '5' => [0x1f, 0x10, 0x1e, 0x01, 0x01, 0x11, 0x0e],
        '6' => [0x06, 0x08, 0x10, 0x1e, 0x11, 0x11, 0x0e],
        '7' => [0x1f, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08],
        '8' => [0x0e, 0x11, 0x11, 0x0e, 0x11, 0x11, 0x0e],
        '9' => [0x0e, 0x11, 0x11, 0x0f, 0x01, 0x02, 0x0c],
        'A' => [0x0e, 0x11, 0x11, 0x1f, 0x11, 0x11, 0x11],
        'B' => [0x1e, 0x11, 0x11, 0x1e, 0x11, 0x11, 0x1e],
        'C' => [0x0e, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0e],
        'D' => [0x1c, 0x12, 0x11, 0x11, 0x11, 0x12, 0x1c],
        'E' => [0x1f, 0x10, 0x10, 0x1e, 0x10, 0x10, 0x1f],
        'F' => [0x1f, 0x10, 0x10, 0x1e, 0x10, 0x10, 0x10],
        'G' => [0x0e, 0x11, 0x10, 0x17, 0x11, 0x11, 0x0f],
        'H' => [0x11, 0x11, 0x11, 0x1f, 0x11, 0x11, 0x11],
        'I' => [0x0e, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0e],
        'J' => [0x07, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0c],
        'K' => [0x11, 0x12, 0x14, 0x18, 0x14, 0x12, 0x11],
        'L' => [0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1f],
        'M' => [0x11, 0x1b, 0x15, 0x15, 0x11, 0x11, 0x11],
        'N' => [0x11, 0x11, 0x19, 0x15, 0x13, 0x11, 0x11],
        'O' => [0x0e, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0e],
        'P' => [0x1e, 0x11, 0x11, 0x1e, 0x10, 0x10, 0x10],
        'Q' => [0x0e, 0x11, 0x11, 0x11, 0x15, 0x12, 0x0d],
        'R' => [0x1e, 0x11, 0x11, 0x1e, 0x14, 0x12, 0x11],
        'S' => [0x0f, 0x10, 0x10, 0x0e, 0x01, 0x01, 0x1e],
        'T' => [0x1f, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04],
        'U' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0e],
        'V' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x0a, 0x04],
        'W' => [0x11, 0x11, 0x11, 0x15, 0x15, 0x15, 0x0a],
        'X' => [0x11, 0x11, 0x0a, 0x04, 0x0a, 0x11, 0x11],
        'Y' => [0x11, 0x11, 0x11, 0x0a, 0x04, 0x04, 0x04],
        'Z' => [0x1f, 0x01, 0x02, 0x04, 0x08, 0x10, 0x1f],
        '.' => [0x00, 0x00, 0x00, 0x00, 0x00, 0x0c, 0x0c],
        ',' => [0x00, 0x00, 0x00, 0x00, 0x0c, 0x04, 0x08],
        '-' => [0x00, 0x00, 0x00, 0x1f, 0x00, 0x00, 0x00],
        '_' => [0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x1f],
        ':' => [0x00, 0x0c, 0x0c, 0x00, 0x0c, 0x0c, 0x00],
        '/' => [0x00, 0x01, 0x02, 0x04, 0x08, 0x10, 0x00],
        '(' => [0x02, 0x04, 0x08, 0x08, 0x08, 0x04, 0x02],
        ')' => [0x08, 0x04, 0x02, 0x02, 0x02, 0x04, 0x08],
        '+' => [0x00, 0x04, 0x04, 0x1f, 0x04, 0x04, 0x00],
        '=' => [0x00, 0x00, 0x1f, 0x00, 0x1f, 0x00, 0x00],
        '%' => [0x18, 0x19, 0x02, 0x04, 0x08, 0x13, 0x03],
        '^' => [0x04, 0x0a, 0x11, 0x00, 0x00, 0x00, 0x00],
        ' ' => [0x00; 7],
        _ => [0x1f, 0x11, 0x11, 0x11, 0x11, 0x11, 0x1f],
    }
}

/// An RGB raster with bounds-checked pixel writes.
pub struct Canvas {
    pub width: usize,
    pub height: usize,
    pub rgb: Vec<u8>,
}

impl Canvas {
    pub fn new(width: u32, height: u32) -> Canvas {
        Canvas { width: width as usize, height: height as usize, rgb: vec![255u8; width as usize * height as usize * 3] }
    }

    pub fn set(&mut self, x: usize, y: usize, c: [u8; 3]) {
        if x < self.width && y < self.height {
            let i = (y * self.width + x) * 3;
            self.rgb[i..i + 3].copy_from_slice(&c);
        }
    }

    #[cfg(test)]
    fn get(&self, x: usize, y: usize) -> [u8; 3] {
        let i = (y * self.width + x) * 3;
        [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]]
    }

    fn fill(&mut self, x: usize, y: usize, w: usize, h: usize, c: [u8; 3]) {
        for yy in y..y + h {
            for xx in x..x + w {
                self.set(xx, yy, c);
            }
        }
    }

    fn write(&self, path: &Path) -> std::io::Result<()> {
        sim::picture::write_rgb_png(path, self.width as u32, self.height as u32, &self.rgb)
    }
}

/// Width in pixels of `s` drawn by [`text`] at `scale`.
pub fn text_width(s: &str, scale: usize) -> usize {
    s.chars().count() * 6 * scale
}

/// Draws `s` with its top-left corner at (x, y); each glyph cell is 6 x 8 pixels times `scale`.
pub fn text(canvas: &mut Canvas, x: usize, y: usize, s: &str, colour: [u8; 3], scale: usize) {
    for (k, c) in s.chars().enumerate() {
        let rows = glyph(c);
        for (r, bits) in rows.iter().enumerate() {
            for col in 0..5 {
                if bits & (0x10 >> col) != 0 {
                    canvas.fill(x + (k * 6 + col) * scale, y + r * scale, scale, scale, colour);
                }
            }
        }
    }
}

/// A tick label: plain decimals for moderate values, `1E-5` style otherwise.
fn tick_text(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if (1e-3..1e4).contains(&a) {
        let s = format!("{v:.3}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_string()
    } else {
        format!("{v:.0e}").to_uppercase()
    }
}

/// About five round x ticks across `range`.
fn x_ticks(range: (f64, f64)) -> Vec<f64> {
    let (lo, hi) = range;
    if hi <= lo {
        return vec![lo];
    }
    let raw = (hi - lo) / 5.0;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0].iter().map(|m| m * mag).find(|s| *s >= raw).unwrap_or(10.0 * mag);
    let mut t = (lo / step).ceil() * step;
    let mut out = Vec::new();
    while t <= hi + 1e-9 * step {
        out.push(t);
        t += step;
    }
    out
}

/// Frame, title, axis names, x ticks and the legend shared by the line plots; returns the plot
/// area's width and height.
fn frame(canvas: &mut Canvas, axes: &Axes, legend: &[(&str, [u8; 3])]) -> (usize, usize) {
    let (pw, ph) = (canvas.width - LEFT - RIGHT, canvas.height - TOP - BOTTOM);
    for y in TOP..=TOP + ph {
        canvas.set(LEFT, y, BLACK);
    }
    for x in LEFT..=LEFT + pw {
        canvas.set(x, TOP + ph, BLACK);
    }
    text(canvas, LEFT, 8, axes.title, BLACK, 2);
    let xl = axes.x_label;
    text(canvas, LEFT + pw.saturating_sub(text_width(xl, 1)) / 2, canvas.height - 12, xl, GREY, 1);
    text(canvas, 4, TOP - 10, axes.y_label, GREY, 1);
    let (lo, hi) = axes.x_range;
    for t in x_ticks(axes.x_range) {
        let x = LEFT + if hi > lo { ((t - lo) / (hi - lo) * pw as f64).round() as usize } else { 0 };
        for dy in 1..=4 {
            canvas.set(x, TOP + ph + dy, BLACK);
        }
        let s = tick_text(t);
        text(canvas, x.saturating_sub(text_width(&s, 1) / 2), TOP + ph + 7, &s, BLACK, 1);
    }
    draw_legend(canvas, LEFT + pw, TOP + 6, legend);
    (pw, ph)
}

/// Swatches and labels, right-aligned at `right`, from `top` down.
fn draw_legend(canvas: &mut Canvas, right: usize, top: usize, entries: &[(&str, [u8; 3])]) {
    let wide = entries.iter().map(|(l, _)| text_width(l, 1)).max().unwrap_or(0);
    let x0 = right.saturating_sub(wide + 26);
    for (i, (label, colour)) in entries.iter().enumerate() {
        let y = top + i * 12;
        canvas.fill(x0, y + 2, 14, 3, *colour);
        text(canvas, x0 + 20, y, label, BLACK, 1);
    }
}

/// Each series as connected straight segments, x spread over the plot width.
fn draw_series(canvas: &mut Canvas, series: &[Series], pw: usize, to_y: &dyn Fn(f64) -> usize) {
    for s in series {
        let n = s.values.len().max(2);
        let mut last: Option<(usize, usize)> = None;
        for (i, v) in s.values.iter().enumerate() {
            let (x, y) = (LEFT + i * pw / (n - 1), to_y(*v));
            if let Some((x0, y0)) = last {
                // A straight segment, sampled densely enough to be continuous.
                let steps = x.abs_diff(x0).max(y.abs_diff(y0)).max(1);
                for k in 0..=steps {
                    let t = k as f64 / steps as f64;
                    let xi = (x0 as f64 + t * (x as f64 - x0 as f64)).round() as usize;
                    let yi = (y0 as f64 + t * (y as f64 - y0 as f64)).round() as usize;
                    canvas.set(xi, yi, s.colour);
                    canvas.set(xi, yi + 1, s.colour);
                }
            }
            last = Some((x, y));
        }
    }
}

fn legend_of<'a>(series: &'a [Series<'a>]) -> Vec<(&'a str, [u8; 3])> {
    series.iter().map(|s| (s.label, s.colour)).collect()
}

/// The series on a log-scale y axis (losses span decades), with a light grid and a label at
/// each decade.
pub fn log_plot_png(path: &Path, axes: &Axes, series: &[Series], width: u32, height: u32) -> std::io::Result<()> {
    let mut canvas = Canvas::new(width, height);
    let all: Vec<f64> = series.iter().flat_map(|s| s.values.iter().copied()).filter(|v| *v > 0.0 && v.is_finite()).collect();
    let (lo, hi) = all.iter().fold((f64::MAX, f64::MIN), |(lo, hi), v| (lo.min(*v), hi.max(*v)));
    let (lo, hi) = if all.is_empty() { (-3.0, 0.0) } else { (lo.log10().floor(), hi.log10().ceil().max(lo.log10().floor() + 1.0)) };
    let (pw, ph) = (width as usize - LEFT - RIGHT, height as usize - TOP - BOTTOM);
    let to_y = |v: f64| TOP + ((hi - v.max(1e-300).log10()) / (hi - lo) * ph as f64).clamp(0.0, ph as f64) as usize;
    let mut decade = lo;
    while decade <= hi {
        let v = 10f64.powf(decade);
        let y = to_y(v);
        for x in LEFT + 1..=LEFT + pw {
            canvas.set(x, y, [220, 220, 220]);
        }
        let s = tick_text(v);
        text(&mut canvas, LEFT.saturating_sub(text_width(&s, 1) + 4), y.saturating_sub(3), &s, BLACK, 1);
        decade += 1.0;
    }
    frame(&mut canvas, axes, &legend_of(series));
    draw_series(&mut canvas, series, pw, &to_y);
    canvas.write(path)
}

/// Curves on a linear y axis from `lo` to `hi` (accuracies), with a dotted grey reference line
/// at `reference` (labelled `reference.0` in the legend).
pub fn line_plot_png(path: &Path, axes: &Axes, series: &[Series], lo: f64, hi: f64, reference: Option<(&str, f64)>, width: u32, height: u32) -> std::io::Result<()> {
    let mut canvas = Canvas::new(width, height);
    let (pw, ph) = (width as usize - LEFT - RIGHT, height as usize - TOP - BOTTOM);
    let to_y = |v: f64| TOP + ((hi - v) / (hi - lo) * ph as f64).clamp(0.0, ph as f64) as usize;
    for k in 0..=10 {
        let v = lo + (hi - lo) * k as f64 / 10.0;
        let y = to_y(v);
        for x in LEFT + 1..=LEFT + pw {
            canvas.set(x, y, [230, 230, 230]);
        }
        if k % 2 == 0 {
            let s = tick_text(v);
            text(&mut canvas, LEFT.saturating_sub(text_width(&s, 1) + 4), y.saturating_sub(3), &s, BLACK, 1);
        }
    }
    let reference_colour = [140, 140, 140];
    if let Some((_, r)) = reference {
        let y = to_y(r);
        for x in (LEFT + 1..=LEFT + pw).step_by(3) {
            canvas.set(x, y, reference_colour);
        }
    }
    let mut legend = legend_of(series);
    if let Some((label, _)) = reference {
        legend.push((label, reference_colour));
    }
    frame(&mut canvas, axes, &legend);
    draw_series(&mut canvas, series, pw, &to_y);
    canvas.write(path)
}

/// A scatter plot of 2-D points, one colour per class (`classes` names them in the legend),
/// axes scaled to the data.
pub fn scatter_png(path: &Path, title: &str, axis_names: [&str; 2], points: &[([f64; 2], usize)], classes: &[String], colours: &[[u8; 3]], width: u32, height: u32) -> std::io::Result<()> {
    let mut canvas = Canvas::new(width, height);
    let (w, h) = (width as f64, height as f64);
    let (left, top, right, bottom) = (24.0, TOP as f64 + 4.0, 16.0, 24.0);
    let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
    for (p, _) in points {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    for k in 0..2 {
        if hi[k] <= lo[k] || !hi[k].is_finite() {
            lo[k] -= 1.0;
            hi[k] += 1.0;
        }
    }
    text(&mut canvas, 8, 8, title, BLACK, 2);
    text(&mut canvas, left as usize, height as usize - 12, axis_names[0], GREY, 1);
    for (k, c) in axis_names[1].chars().enumerate() {
        text(&mut canvas, 6, top as usize + k * 9, &c.to_string(), GREY, 1);
    }
    for (p, class) in points {
        let x = left + (p[0] - lo[0]) / (hi[0] - lo[0]) * (w - left - right);
        let y = top + (hi[1] - p[1]) / (hi[1] - lo[1]) * (h - top - bottom);
        let c = colours[class % colours.len()];
        for dy in -3i64..=3 {
            for dx in -3i64..=3 {
                if dx * dx + dy * dy <= 9 {
                    let (xi, yi) = (x as i64 + dx, y as i64 + dy);
                    if xi >= 0 && yi >= 0 {
                        canvas.set(xi as usize, yi as usize, c);
                    }
                }
            }
        }
    }
    let legend: Vec<(&str, [u8; 3])> = classes.iter().enumerate().map(|(i, n)| (n.as_str(), colours[i % colours.len()])).collect();
    draw_legend(&mut canvas, width as usize - 4, 4, &legend);
    canvas.write(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dark_pixels(c: &Canvas, x0: usize, y0: usize, w: usize, h: usize) -> usize {
        (y0..y0 + h).flat_map(|y| (x0..x0 + w).map(move |x| (x, y))).filter(|&(x, y)| c.get(x, y) == BLACK).count()
    }

    #[test]
    fn text_draws_the_glyph_pixels_and_case_does_not_matter() {
        let mut a = Canvas::new(40, 10);
        text(&mut a, 1, 1, "L1", BLACK, 1);
        // 'L': a 6-pixel stem above a 5-pixel foot = 11; '1': 1 + 2 + 4 x 1 + 3 = 10.
        assert_eq!(dark_pixels(&a, 1, 1, 5, 7), 11);
        assert_eq!(a.get(1, 1), BLACK);
        assert_eq!(a.get(2, 1), [255, 255, 255]);
        assert_eq!(dark_pixels(&a, 7, 1, 5, 7), 10);
        let mut b = Canvas::new(40, 10);
        text(&mut b, 1, 1, "l1", BLACK, 1);
        assert_eq!(a.rgb, b.rgb);
        // Scale 2 quadruples the pixels; text_width follows the 6-pixel cell.
        let mut c = Canvas::new(40, 20);
        text(&mut c, 0, 0, "L", BLACK, 2);
        assert_eq!(dark_pixels(&c, 0, 0, 10, 14), 44);
        assert_eq!(text_width("L1", 2), 24);
    }

    #[test]
    fn ticks_are_round_and_span_the_range() {
        assert_eq!(x_ticks((0.0, 100.0)), vec![0.0, 20.0, 40.0, 60.0, 80.0, 100.0]);
        assert_eq!(x_ticks((1.0, 25.0)), vec![5.0, 10.0, 15.0, 20.0, 25.0]);
        assert_eq!(tick_text(0.25), "0.25");
        assert_eq!(tick_text(100.0), "100");
        assert_eq!(tick_text(1e-5), "1E-5");
    }

    #[test]
    fn a_plot_has_its_title_legend_and_curve() {
        let dir = std::env::temp_dir().join(format!("robopack_plot_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("p.png");
        let v = [1.0, 0.5, 0.2, 0.1];
        let axes = Axes { title: "LOSS", x_label: "EPOCH", y_label: "MM^2", x_range: (1.0, 4.0) };
        log_plot_png(&path, &axes, &[Series { values: &v, colour: [30, 90, 200], label: "TRAINING" }], 320, 200).unwrap();
        let img = image_rgb(&path);
        // The blue curve and black title/legend text are drawn.
        assert!(img.iter().any(|p| *p == [30, 90, 200]));
        let title_dark = (8..22).flat_map(|y| (LEFT..LEFT + 48).map(move |x| (x, y))).filter(|&(x, y)| img[y * 320 + x] == BLACK).count();
        assert!(title_dark > 40, "title pixels {title_dark}");
        std::fs::remove_dir_all(&dir).ok();
    }

    fn image_rgb(path: &Path) -> Vec<[u8; 3]> {
        let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).unwrap();
        buf[..info.buffer_size()].chunks(3).map(|c| [c[0], c[1], c[2]]).collect()
    }
}

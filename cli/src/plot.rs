//! Line plots as PNG (loss curves), drawn directly into an RGB raster.

use std::path::Path;

/// One curve: its label is only used for the colour order; values are plotted against index.
pub struct Series<'a> {
    pub values: &'a [f64],
    pub colour: [u8; 3],
}

/// Each series as connected straight segments, x spread over the plot width.
fn draw_series(series: &[Series], margin: usize, pw: usize, to_y: &dyn Fn(f64) -> usize, set: &mut dyn FnMut(usize, usize, [u8; 3])) {
    for s in series {
        let n = s.values.len().max(2);
        let mut last: Option<(usize, usize)> = None;
        for (i, v) in s.values.iter().enumerate() {
            let (x, y) = (margin + i * (pw - 1) / (n - 1), to_y(*v));
            if let Some((x0, y0)) = last {
                // A straight segment, sampled densely enough to be continuous.
                let steps = x.abs_diff(x0).max(y.abs_diff(y0)).max(1);
                for k in 0..=steps {
                    let t = k as f64 / steps as f64;
                    let xi = (x0 as f64 + t * (x as f64 - x0 as f64)).round() as usize;
                    let yi = (y0 as f64 + t * (y as f64 - y0 as f64)).round() as usize;
                    set(xi, yi, s.colour);
                    set(xi, yi + 1, s.colour);
                }
            }
            last = Some((x, y));
        }
    }
}

/// Draws the series on a log-scale y axis (losses span decades) with a light grid at each decade.
pub fn log_plot_png(path: &Path, series: &[Series], width: u32, height: u32) -> std::io::Result<()> {
    let (w, h) = (width as usize, height as usize);
    let mut img = vec![255u8; w * h * 3];
    let all: Vec<f64> = series.iter().flat_map(|s| s.values.iter().copied()).filter(|v| *v > 0.0 && v.is_finite()).collect();
    let (lo, hi) = all.iter().fold((f64::MAX, f64::MIN), |(lo, hi), v| (lo.min(*v), hi.max(*v)));
    let (lo, hi) = if all.is_empty() { (1e-3, 1.0) } else { (lo.log10().floor(), hi.log10().ceil().max(lo.log10().floor() + 1.0)) };
    let margin = 20usize;
    let (pw, ph) = (w - 2 * margin, h - 2 * margin);
    let mut set = |x: usize, y: usize, c: [u8; 3]| {
        if x < w && y < h {
            img[(y * w + x) * 3..(y * w + x) * 3 + 3].copy_from_slice(&c);
        }
    };
    let to_y = |v: f64| margin + ((hi - v.max(1e-300).log10()) / (hi - lo) * ph as f64).clamp(0.0, ph as f64) as usize;
    let mut decade = lo;
    while decade <= hi {
        let y = to_y(10f64.powf(decade));
        for x in margin..margin + pw {
            set(x, y, [220, 220, 220]);
        }
        decade += 1.0;
    }
    for y in margin..margin + ph {
        set(margin, y, [0, 0, 0]);
    }
    for x in margin..margin + pw {
        set(x, margin + ph, [0, 0, 0]);
    }
    draw_series(series, margin, pw, &to_y, &mut set);
    sim::picture::write_rgb_png(path, width, height, &img)
}

/// Curves on a linear y axis from `lo` to `hi` (accuracies), with a grey reference line at `reference`.
pub fn line_plot_png(path: &Path, series: &[Series], lo: f64, hi: f64, reference: Option<f64>, width: u32, height: u32) -> std::io::Result<()> {
    let (w, h) = (width as usize, height as usize);
    let mut img = vec![255u8; w * h * 3];
    let margin = 20usize;
    let (pw, ph) = (w - 2 * margin, h - 2 * margin);
    let mut set = |x: usize, y: usize, c: [u8; 3]| {
        if x < w && y < h {
            img[(y * w + x) * 3..(y * w + x) * 3 + 3].copy_from_slice(&c);
        }
    };
    let to_y = |v: f64| margin + ((hi - v) / (hi - lo) * ph as f64).clamp(0.0, ph as f64) as usize;
    for k in 0..=10 {
        let y = to_y(lo + (hi - lo) * k as f64 / 10.0);
        for x in margin..margin + pw {
            set(x, y, [230, 230, 230]);
        }
    }
    if let Some(r) = reference {
        let y = to_y(r);
        for x in (margin..margin + pw).step_by(2) {
            set(x, y, [140, 140, 140]);
        }
    }
    for y in margin..margin + ph {
        set(margin, y, [0, 0, 0]);
    }
    for x in margin..margin + pw {
        set(x, margin + ph, [0, 0, 0]);
    }
    draw_series(series, margin, pw, &to_y, &mut set);
    sim::picture::write_rgb_png(path, width, height, &img)
}

/// A scatter plot of 2-D points, one colour per class, axes scaled to the data.
pub fn scatter_png(path: &Path, points: &[([f64; 2], usize)], colours: &[[u8; 3]], width: u32, height: u32) -> std::io::Result<()> {
    let (w, h) = (width as usize, height as usize);
    let mut img = vec![255u8; w * h * 3];
    let margin = 20.0;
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
    for (p, class) in points {
        let x = margin + (p[0] - lo[0]) / (hi[0] - lo[0]) * (w as f64 - 2.0 * margin);
        let y = margin + (hi[1] - p[1]) / (hi[1] - lo[1]) * (h as f64 - 2.0 * margin);
        let c = colours[class % colours.len()];
        for dy in -3i64..=3 {
            for dx in -3i64..=3 {
                if dx * dx + dy * dy <= 9 {
                    let (xi, yi) = (x as i64 + dx, y as i64 + dy);
                    if xi >= 0 && yi >= 0 && (xi as usize) < w && (yi as usize) < h {
                        let i = (yi as usize * w + xi as usize) * 3;
                        img[i..i + 3].copy_from_slice(&c);
                    }
                }
            }
        }
    }
    sim::picture::write_rgb_png(path, width, height, &img)
}

//! Line plots as PNG (loss curves), drawn directly into an RGB raster.

use std::path::Path;

/// One curve: its label is only used for the colour order; values are plotted against index.
pub struct Series<'a> {
    pub values: &'a [f64],
    pub colour: [u8; 3],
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
    for s in series {
        let n = s.values.len().max(2);
        let mut last: Option<(usize, usize)> = None;
        for (i, v) in s.values.iter().enumerate() {
            let x = margin + i * (pw - 1) / (n - 1);
            let y = to_y(*v);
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
    sim::picture::write_rgb_png(path, width, height, &img)
}

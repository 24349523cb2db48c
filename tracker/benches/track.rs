//! One full tracking update (fusion of four 320x240 views + 200 Adam steps for every object)
//! on frames of a committed box-pushing bag; prints the median over the episode's frames.

#[path = "../tests/common/mod.rs"]
mod common;

use std::time::Instant;

fn main() {
    for (bag, config) in [
        ("box_pushing/box_pushing_box_1_seed0", tracker::TrackerConfig::box_pushing()),
        ("dense_packing/dense_packing_rows_2x3_seed1", tracker::TrackerConfig::dense_packing()),
    ] {
        let rec = common::load(bag);
        let mut tracker = match tracker::Tracker::new(config, &rec.fused(0, &[])) {
            Ok(t) => t,
            Err(e) => {
                eprintln!("{bag}: {e}");
                continue;
            }
        };
        let mut ms = Vec::new();
        for i in 1..rec.frames.len() {
            let t0 = Instant::now();
            let frame = rec.fused(i, &[]);
            std::hint::black_box(tracker.update(&frame));
            ms.push(t0.elapsed().as_secs_f64() * 1e3);
        }
        ms.sort_by(f64::total_cmp);
        let median = ms[ms.len() / 2];
        println!(
            "{bag}: {} objects, median {median:.1} ms/frame over {} frames (min {:.1}, max {:.1}): sustains {:.1} Hz of camera frames",
            tracker.objects().len(),
            ms.len(),
            ms[0],
            ms[ms.len() - 1],
            1e3 / median
        );
    }
}

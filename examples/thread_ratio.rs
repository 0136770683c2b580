//! The reference kernel on one thread and on all, in alternating pairs.
//!
//! ```text
//! MISO_REFERENCE_CSV=reference.csv cargo run --release --example thread_ratio -- [pairs]
//! ```
//!
//! The criterion bench `welch` (group `reference/kernel`) times one thread and then all
//! threads, some ten seconds each. On a VM whose two cores do not run at the same speed, or
//! not at the same speed from one second to the next, the two figures can then come from
//! different conditions. Here every pair runs both, back to back (the order alternating from
//! one pair to the next), so that each pair's ratio compares like with like. Prints one line
//! of JSON: the medians of each and the median of the per-pair ratios.

#[path = "../benches/common/mod.rs"]
mod common;

#[path = "../benches/common/reference.rs"]
#[allow(dead_code)]
mod reference;

use std::time::Instant;

fn median(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

fn main() {
    let pairs: usize = match std::env::args().nth(1) {
        Some(text) => {
            match text.parse() {
                Ok(n) if n > 0 => n,
                _ => {
                    eprintln!("thread_ratio: the number of pairs must be a positive integer, not {text:?}");
                    std::process::exit(2);
                }
            }
        }
        None => 40,
    };
    let data = reference::reference();
    let all = std::thread::available_parallelism().map_or(1, |n| n.get());
    let pool = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("a thread pool")
    };
    let pools = [pool(1), pool(all)];
    let time = |which: usize| {
        let start = Instant::now();
        std::hint::black_box(pools[which].install(|| reference::kernel(&data)));
        start.elapsed().as_secs_f64()
    };
    for which in [0, 1, 0, 1] {
        time(which);
    }
    let (mut one, mut many, mut ratios) = (Vec::new(), Vec::new(), Vec::new());
    for pair in 0..pairs {
        let (a, b) = if pair % 2 == 0 {
            let a = time(0);
            (a, time(1))
        } else {
            let b = time(1);
            (time(0), b)
        };
        one.push(a);
        many.push(b);
        ratios.push(a / b);
    }
    println!(
        "{{\"pairs\": {pairs}, \"threads\": {all}, \"one_thread_s\": {:e}, \"all_threads_s\": {:e}, \"paired_ratio\": {:.4}}}",
        median(&mut one),
        median(&mut many),
        median(&mut ratios)
    );
}

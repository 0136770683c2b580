//! `spectral bench`: how fast this machine runs each stage of the analysis.
//!
//! Per size `N` (the FFT length, which is also the Welch segment length `nperseg`, with 50 %
//! overlap), five measures:
//!
//! * `fft`: one f64 real forward transform of `N` samples with realfft (planned once, caller-owned
//!   scratch, a fresh copy of the input each time since realfft uses it as scratch), on the
//!   calling thread, in GFLOP/s with the nominal `2.5·N·log₂N` flops per transform (benchFFT's
//!   convention).
//! * `welch`: the accumulator streaming through a record of `--channels` channels of noise:
//!   one operation is a `push_channels` of `threads × 8` segments' worth of new samples, which
//!   makes it transform those segments and add their cross-spectral products to its sums (one
//!   block of 8 segments per thread). In millions of samples (all channels) per second.
//! * `segment`: the Welch segment stage alone, [`SegmentTransform`] (detrend, window,
//!   transform) of the same number of segments of every channel, block of 8 segments after
//!   block, each block's (segment, channel) transforms taken by whichever thread of the pool
//!   is free; in GFLOP/s of the same nominal count per transform.
//! * `products`: what the products add: in each run, the `welch` time per operation minus the
//!   `segment` time per operation measured just before it, per segment (of all channels: every
//!   pair `i ≤ j` and bin), in ns. It includes the accumulator's own work around them (copying
//!   the samples in, checking they are finite); on a busy machine single runs come out
//!   negative, the median does not.
//! * `conditioning`: [`Miso::analyse`] of the accumulator's matrix, inputs `0 .. p−1` in order
//!   and the last channel as output, in ns per bin (needs 2 channels or more).
//!
//! Each measure is warmed up while its batch is calibrated (short operations are repeated so
//! that one run takes about a millisecond), then runs at least `--repeats` times and until
//! `--budget` seconds are spent (twice that for `segment` and `welch`, which run in turn and
//! give `products`). The median, quartiles, minimum and maximum over the runs are reported.
//! Runs longer than the scheduler's time slice see any other work on the machine: the header
//! gives the load average.

use crate::render::output::{check_output_path, push_float, write_atomically};
use crate::render::sink::{self, Stream};
use anyhow::{anyhow, bail, Context, Result};
use clap::Args;
use miso_spectral::{Complex64, Miso, SegmentTransform, SpectralMatrix, Welch, WelchConfig};
use realfft::RealFftPlanner;
use std::hint::black_box;
use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::sync::Mutex;
use std::time::{Duration, Instant};

mod tables;
use tables::{write_csv, write_json, write_table};

/// Sizes measured by default.
const DEFAULT_SIZES: &str = "256,512,1024,2048,4096,8192,16384,32768,65536";
/// Smallest and largest size accepted.
const MIN_SIZE: usize = 16;
const MAX_SIZE: usize = 1 << 24;
/// Most channels accepted.
const MAX_CHANNELS: usize = 256;
/// Most threads accepted for `--threads`.
const MAX_THREADS: usize = 1024;
/// Most repeats and seconds of budget accepted.
const MAX_REPEATS: usize = 100_000;
const MAX_BUDGET: f64 = 3600.0;
/// The most memory the bench's buffers may need for one size (estimated before allocating).
const MEMORY_LIMIT: f64 = 2.0 * (1u64 << 30) as f64;
/// Samples per channel of the record the Welch measures stream through, at least.
const RECORD_SAMPLES: usize = 1 << 18;
/// Segments per block of the segment stage.
const BLOCK: usize = 8;
/// Time one batched run aims at.
const RUN_TARGET: Duration = Duration::from_millis(1);
/// Runs of one measure at most, whatever the budget.
const MAX_RUNS: usize = 10_000;
/// Operations per run at most.
const MAX_BATCH: usize = 1 << 20;

/// Options of `spectral bench`.
#[derive(Args, Debug)]
#[command(after_help = "\
Per size N (FFT length = Welch nperseg, 50 % overlap), with P = --channels channels and T \
threads: fft = one realfft forward transform on one thread, in GFLOP/s with 2.5·N·log2(N) \
flops per transform (the benchFFT convention); segment = detrend, window and transform of K \
segments of every channel on the pool (K = the accumulator's panel, 8 segments up to 6 \
channels, max(32, P/4) above; GFLOP/s, same count); welch = one accumulator push of K \
segments' worth of samples (their transforms and cross-spectral products), in million \
samples per second over all channels; products = per run, welch minus segment, per segment of all channels (ns), and as \
products_rate in GFLOP/s of useful work (8 flops per bin, channel pair i ≤ j and segment); \
peak = faer's complex matrix product at the products' own shape (per bin, P×P += (K×P)ᴴ·(K×P), \
8·P²·K flops, bins shared out over the same threads), in the same runs; products/peak = the \
two rates of each run divided; conditioning = Miso::analyse of the resulting matrix (P−1 \
inputs, 1 output), ns per bin, and as conditioning_rate in GFLOP/s (4·P³/3 nominal flops per \
bin, an LDLᴴ's), conditioning/peak against the median peak.

Each measure runs in batches of about 1 ms, warmed up, then at least --repeats times and until \
--budget seconds are spent (twice that for segment and welch, which take turns); median, \
quartiles, min and max over the runs. The header gives the CPU, the SIMD level of the \
products, the threads, the load average and the version.")]
pub struct BenchArgs {
    /// FFT and segment sizes, comma-separated: even numbers from 16 to 16777216.
    #[arg(long, value_delimiter = ',', value_name = "N,...", default_value = DEFAULT_SIZES)]
    pub sizes: Vec<usize>,

    /// Channels of the Welch and conditioning measures (1 to 256).
    #[arg(long, default_value_t = 5, value_name = "P")]
    pub channels: usize,

    /// Threads of the Welch and conditioning measures, in a pool of their own
    /// [default: rayon's global pool, RAYON_NUM_THREADS or one per CPU].
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,

    /// Timed runs per measure at least, after the warm-up.
    #[arg(long, default_value_t = 5, value_name = "N")]
    pub repeats: usize,

    /// Seconds per measure: runs go on past --repeats until this much time is spent.
    #[arg(
        long,
        default_value_t = 0.4,
        value_name = "SECONDS",
        allow_negative_numbers = true
    )]
    pub budget: f64,

    /// Write JSON instead of the table.
    #[arg(long, conflicts_with = "csv")]
    pub json: bool,

    /// Write CSV (one row per measure and size) instead of the table.
    #[arg(long)]
    pub csv: bool,

    /// Write the result to this file instead of stdout (- for stdout).
    #[arg(short = 'o', long = "output-file", value_name = "FILE")]
    pub output_file: Option<PathBuf>,
}

/// How each measure is repeated.
#[derive(Debug, Clone, Copy)]
struct Timing {
    repeats: usize,
    budget: Duration,
}

/// One measure at one size.
#[derive(Debug, Clone)]
struct Measure {
    name: &'static str,
    size: usize,
    channels: usize,
    threads: usize,
    unit: &'static str,
    median: f64,
    /// First and third quartiles.
    q1: f64,
    q3: f64,
    min: f64,
    max: f64,
    runs: usize,
    /// Operations per run (batched short operations).
    batch: usize,
}

/// What the bench found, with the machine it ran on.
struct Report {
    version: &'static str,
    cpu: String,
    simd: &'static str,
    threads: usize,
    /// The 1-minute load average when the bench ended, if known.
    load: Option<f64>,
    cpus: usize,
    channels: usize,
    sizes: Vec<usize>,
    timing: Timing,
    measures: Vec<Measure>,
}

/// Run `spectral bench`.
pub fn run(args: BenchArgs) -> Result<()> {
    validate(&args)?;
    let output = args
        .output_file
        .clone()
        .unwrap_or_else(|| PathBuf::from("-"));
    check_output_path(&output)?;
    let timing = Timing {
        repeats: args.repeats,
        budget: Duration::from_secs_f64(args.budget),
    };
    let report = match args.threads {
        Some(threads) => rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|err| anyhow!("cannot start a pool of {threads} threads: {err}"))?
            .install(|| measure_all(&args, timing)),
        None => measure_all(&args, timing),
    }?;
    write_atomically(&output, |out| {
        if args.json {
            write_json(&report, out)
        } else if args.csv {
            write_csv(&report, out)
        } else {
            write_table(&report, out)
        }
    })
}

/// Refuse options out of range, and sizes whose buffers would be too large, before any work.
fn validate(args: &BenchArgs) -> Result<()> {
    if args.sizes.is_empty() {
        bail!("--sizes needs at least one size");
    }
    for &n in &args.sizes {
        if !(MIN_SIZE..=MAX_SIZE).contains(&n) || n % 2 != 0 {
            bail!("--sizes: {n} is not an even size from {MIN_SIZE} to {MAX_SIZE}");
        }
    }
    if !(1..=MAX_CHANNELS).contains(&args.channels) {
        bail!(
            "--channels must be from 1 to {MAX_CHANNELS}, got {}",
            args.channels
        );
    }
    if let Some(threads) = args.threads {
        if !(1..=MAX_THREADS).contains(&threads) {
            bail!("--threads must be from 1 to {MAX_THREADS}, got {threads}");
        }
    }
    if !(1..=MAX_REPEATS).contains(&args.repeats) {
        bail!(
            "--repeats must be from 1 to {MAX_REPEATS}, got {}",
            args.repeats
        );
    }
    if !(args.budget.is_finite() && (0.0..=MAX_BUDGET).contains(&args.budget)) {
        bail!(
            "--budget must be from 0 to {MAX_BUDGET} seconds, got {}",
            args.budget
        );
    }
    let threads = args.threads.unwrap_or_else(rayon::current_num_threads);
    for &n in &args.sizes {
        let bytes = footprint(n, args.channels, threads);
        if bytes > MEMORY_LIMIT {
            bail!(
                "--sizes {n} with --channels {} and {threads} threads needs about {:.1} GiB, more than the bench's {:.0} GiB: choose smaller sizes, fewer channels or fewer threads",
                args.channels,
                bytes / (1u64 << 30) as f64,
                MEMORY_LIMIT / (1u64 << 30) as f64
            );
        }
    }
    Ok(())
}

/// Segments one push of the Welch measures completes: one panel of the accumulator.
fn push_segments(channels: usize) -> usize {
    miso_spectral::panel_segments(channels)
}

/// Pushes in the record the Welch measures stream through: [`RECORD_SAMPLES`] samples per
/// channel at least.
fn record_chunks(n: usize, channels: usize) -> usize {
    RECORD_SAMPLES
        .div_ceil(push_segments(channels) * (n / 2))
        .max(1)
}

/// The bytes the buffers of size `n` with `channels` channels and `threads` threads take at
/// most, roughly: the record and the accumulator's pending samples, its sums and block
/// spectra, the segment stage's block, the matrix and the conditioning's result, and the
/// peak measure's operands.
fn footprint(n: usize, channels: usize, threads: usize) -> f64 {
    let (p, t) = (channels as f64, threads as f64);
    let bins = n as f64 / 2.0 + 1.0;
    let k = push_segments(channels) as f64;
    let chunk = k * (n / 2) as f64;
    let record = p * (record_chunks(n, channels) as f64 * chunk + n as f64) * 8.0;
    let pending = p * 2.0 * (chunk + n as f64) * 8.0;
    let sums = bins * p * p * 16.0;
    let panels = 2.0 * k * p * bins * 16.0;
    let blocks = BLOCK as f64 * p * bins * 16.0;
    let transforms = 2.0 * t * 3.0 * n as f64 * 16.0;
    let matrix = bins * p * p * 16.0;
    let miso = (10.0 * p + 4.0) * bins * 8.0;
    record + pending + sums + panels + blocks + transforms + matrix + miso
}

/// Every measure at every size, on the current pool.
fn measure_all(args: &BenchArgs, timing: Timing) -> Result<Report> {
    let threads = rayon::current_num_threads();
    let p = args.channels;
    let progress = std::io::stderr().is_terminal();
    let mut measures = Vec::new();
    for (index, &n) in args.sizes.iter().enumerate() {
        if progress {
            sink::print(
                Stream::Stderr,
                &format!(
                    "\rspectral bench: size {n} ({} of {})   ",
                    index + 1,
                    args.sizes.len()
                ),
            )?;
        }
        measures.push(measure_fft(n, timing)?);
        let (stages, matrix, peak) = measure_welch(n, p, threads, timing)?;
        measures.extend(stages);
        if p >= 2 {
            measures.extend(measure_conditioning(&matrix, n, threads, timing, peak)?);
        }
    }
    if progress {
        sink::print(Stream::Stderr, &format!("\r{:60}\r", ""))?;
    }
    Ok(Report {
        version: env!("CARGO_PKG_VERSION"),
        cpu: cpu_model(),
        simd: miso_spectral::simd_level(),
        threads,
        load: load_average(),
        cpus: std::thread::available_parallelism().map_or(1, |n| n.get()),
        channels: p,
        sizes: args.sizes.clone(),
        timing,
        measures,
    })
}

/// The nominal flops of one real transform of `n` samples, `2.5·n·log₂n`.
fn fft_flops(n: usize) -> f64 {
    2.5 * n as f64 * (n as f64).log2()
}

/// `channels` channels of `len` samples of uniform noise in `[−0.5, 0.5)`, each its own.
fn noise(channels: usize, len: usize) -> Vec<Vec<f64>> {
    let mut rng = miso_sim::rng::Pcg32::new(0x2545_f491_4f6c_dd1d, 1);
    (0..channels)
        .map(|_| {
            (0..len)
                .map(|_| miso_sim::rng::next_unit(&mut rng) - 0.5)
                .collect()
        })
        .collect()
}

/// Run `run` once to warm up, then at least `timing.repeats` times and until the budget is
/// spent; what each timed run returns, in order.
fn repeat<T>(timing: Timing, mut run: impl FnMut() -> Result<T>) -> Result<Vec<T>> {
    run()?;
    let start = Instant::now();
    let mut results = Vec::new();
    while results.len() < timing.repeats
        || (start.elapsed() < timing.budget && results.len() < MAX_RUNS)
    {
        results.push(run()?);
    }
    Ok(results)
}

/// How many calls of `op` make a run of about [`RUN_TARGET`]: doubled from one until a run
/// takes a good part of it (which warms `op` up too), then scaled.
fn calibrate(mut op: impl FnMut() -> Result<()>) -> Result<usize> {
    let mut batch = 1usize;
    loop {
        let start = Instant::now();
        for _ in 0..batch {
            op()?;
        }
        let spent = start.elapsed();
        if spent >= RUN_TARGET / 4 || batch >= MAX_BATCH {
            let scaled = RUN_TARGET.as_secs_f64() / spent.as_secs_f64().max(1e-9) * batch as f64;
            return Ok((scaled.ceil() as usize).clamp(1, MAX_BATCH));
        }
        batch *= 2;
    }
}

/// Time `op` in batched runs: seconds per operation of each run, and the batch.
fn time_batched(timing: Timing, mut op: impl FnMut() -> Result<()>) -> Result<(Vec<f64>, usize)> {
    let batch = calibrate(&mut op)?;
    let times = repeat(timing, || {
        let start = Instant::now();
        for _ in 0..batch {
            op()?;
        }
        Ok(start.elapsed().as_secs_f64() / batch as f64)
    })?;
    Ok((times, batch))
}

/// The `q`-quantile of sorted `values` (not empty), interpolated linearly between ranks.
fn quantile(sorted: &[f64], q: f64) -> f64 {
    let position = q * (sorted.len() - 1) as f64;
    let (below, fraction) = (position.floor() as usize, position.fract());
    match sorted.get(below + 1) {
        Some(&above) if fraction > 0.0 => sorted[below] + fraction * (above - sorted[below]),
        _ => sorted[below],
    }
}

/// A [`Measure`] of `values` (one per run, in `unit`).
fn measure(
    name: &'static str,
    size: usize,
    channels: usize,
    threads: usize,
    unit: &'static str,
    values: &[f64],
    batch: usize,
) -> Measure {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    Measure {
        name,
        size,
        channels,
        threads,
        unit,
        median: quantile(&sorted, 0.5),
        q1: quantile(&sorted, 0.25),
        q3: quantile(&sorted, 0.75),
        min: sorted[0],
        max: sorted[sorted.len() - 1],
        runs: values.len(),
        batch,
    }
}

/// The raw real FFT of size `n` on this thread.
fn measure_fft(n: usize, timing: Timing) -> Result<Measure> {
    let fft = RealFftPlanner::<f64>::new().plan_fft_forward(n);
    let source = noise(1, n).remove(0);
    let mut input = fft.make_input_vec();
    let mut output = fft.make_output_vec();
    let mut scratch = fft.make_scratch_vec();
    let (times, batch) = time_batched(timing, || {
        // realfft uses its input as scratch: a fresh copy each time, as a Welch segment is.
        input.copy_from_slice(&source);
        fft.process_with_scratch(&mut input, &mut output, &mut scratch)
            .map_err(|err| anyhow!("realfft: {err}"))?;
        black_box(&output);
        Ok(())
    })?;
    let gflops: Vec<f64> = times.iter().map(|t| fft_flops(n) / t * 1e-9).collect();
    Ok(measure("fft", n, 1, 1, "GFLOP/s", &gflops, batch))
}

/// The segment stage, the accumulator's pass and their difference (the products) at size
/// `n` with `p` channels, in alternating runs; and the matrix the accumulator ends with.
///
/// One operation is one push of a panel's worth (`K` segments) of new samples into an
/// accumulator that streams through a record (from its start again at its end), which makes
/// the accumulator transform and sum exactly those segments; the segment stage transforms the
/// same number of segments of the same record, and the peak measure multiplies a panel of the
/// same shape. Also returns the median peak rate, GFLOP/s.
fn measure_welch(
    n: usize,
    p: usize,
    threads: usize,
    timing: Timing,
) -> Result<(Vec<Measure>, SpectralMatrix, f64)> {
    let welch = WelchConfig::new(1.0, n)
        .build()
        .with_context(|| format!("size {n}"))?;
    let step = welch.settings().step();
    let per_push = push_segments(p);
    let chunk = per_push * step;
    let chunks = record_chunks(n, p);
    let data = noise(p, chunks * chunk + n);
    let bins = welch.bins();
    let mut transforms = Vec::with_capacity(threads);
    for _ in 0..threads {
        transforms.push(Mutex::new(welch.try_segment_transform()?));
    }
    let mut block = vec![Complex64::new(0.0, 0.0); BLOCK * p * bins];
    let mut accumulator = welch.accumulator(p)?;
    // The overlap the first segment needs: from then on each push completes `per_push`.
    let primer: Vec<&[f64]> = data.iter().map(|c| &c[..n - step]).collect();
    accumulator.push_channels(&primer)?;
    let mut next = 0;
    let mut push = |accumulator: &mut miso_spectral::WelchAccumulator| -> Result<()> {
        let start = n - step + next * chunk;
        let slices: Vec<&[f64]> = data.iter().map(|c| &c[start..start + chunk]).collect();
        accumulator.push_channels(&slices)?;
        next = (next + 1) % chunks;
        Ok(())
    };
    let mut first_segment = 0;
    let mut segments_of = |block: &mut [Complex64]| -> Result<()> {
        let channels: Vec<&[f64]> = data.iter().map(Vec::as_slice).collect();
        segment_stage(
            &welch,
            &channels,
            first_segment,
            per_push,
            &transforms,
            block,
        )?;
        first_segment = (first_segment + per_push) % (chunks * per_push);
        Ok(())
    };
    let mut peak = Peak::new(p, per_push, bins);
    // Pushes calibrate the batch for all three.
    let batch = calibrate(|| push(&mut accumulator))?;
    let rounds = repeat(
        Timing {
            budget: 2 * timing.budget,
            ..timing
        },
        || {
            let start = Instant::now();
            for _ in 0..batch {
                segments_of(&mut block)?;
            }
            let segment = start.elapsed().as_secs_f64() / batch as f64;
            let start = Instant::now();
            for _ in 0..batch {
                push(&mut accumulator)?;
            }
            let pass = start.elapsed().as_secs_f64() / batch as f64;
            let start = Instant::now();
            for _ in 0..batch {
                peak.run();
            }
            let peak_time = start.elapsed().as_secs_f64() / batch as f64;
            Ok((segment, pass, peak_time))
        },
    )?;
    // Enough segments for the conditioning of `p − 1` inputs.
    while accumulator.segments() <= p {
        push(&mut accumulator)?;
    }
    let matrix = accumulator.finish()?;
    let transforms_per_op = (per_push * p) as f64;
    let segment: Vec<f64> = rounds
        .iter()
        .map(|&(s, _, _)| transforms_per_op * fft_flops(n) / s * 1e-9)
        .collect();
    let pass: Vec<f64> = rounds
        .iter()
        .map(|&(_, w, _)| (chunk * p) as f64 / w * 1e-6)
        .collect();
    let products: Vec<f64> = rounds
        .iter()
        .map(|&(s, w, _)| (w - s) / per_push as f64 * 1e9)
        .collect();
    // Useful flops of a panel: 8 per bin, pair i ≤ j and segment.
    let useful = 8.0 * bins as f64 * (p * (p + 1) / 2) as f64 * per_push as f64;
    let rate: Vec<f64> = rounds
        .iter()
        .map(|&(s, w, _)| useful / (w - s).max(1e-12) * 1e-9)
        .collect();
    let peak_rate: Vec<f64> = rounds
        .iter()
        .map(|&(_, _, t)| peak.flops() / t * 1e-9)
        .collect();
    let ratio: Vec<f64> = rate.iter().zip(&peak_rate).map(|(r, q)| r / q).collect();
    let peak_measure = measure("peak", n, p, threads, "GFLOP/s", &peak_rate, batch);
    let peak_median = peak_measure.median;
    Ok((
        vec![
            measure("segment", n, p, threads, "GFLOP/s", &segment, batch),
            measure("welch", n, p, threads, "Msample/s", &pass, batch),
            measure("products", n, p, threads, "ns/segment", &products, batch),
            measure("products_rate", n, p, threads, "GFLOP/s", &rate, batch),
            peak_measure,
            measure("products/peak", n, p, threads, "ratio", &ratio, batch),
        ],
        matrix,
        peak_median,
    ))
}

/// The peak measure: faer's general complex matrix product at the products' shape, per bin
/// `C_f += A_fᴴ·B_f` with `A_f`, `B_f` of `K × P` and `C_f` of `P × P`, all bins of a panel,
/// shared out by bins over the pool (sequential within a bin), as the products are.
struct Peak {
    p: usize,
    k: usize,
    panel: Vec<Complex64>,
    totals: Vec<Complex64>,
}

impl Peak {
    fn new(p: usize, k: usize, bins: usize) -> Self {
        let values = noise(1, 2 * k * p * bins).remove(0);
        let panel = values
            .chunks_exact(2)
            .map(|v| Complex64::new(v[0], v[1]))
            .collect();
        Peak {
            p,
            k,
            panel,
            totals: vec![Complex64::new(0.0, 0.0); bins * p * p],
        }
    }

    /// Flops of one run: `8·P²·K` per bin.
    fn flops(&self) -> f64 {
        let bins = self.totals.len() / (self.p * self.p);
        8.0 * (self.p * self.p * self.k * bins) as f64
    }

    fn run(&mut self) {
        use faer::linalg::matmul::matmul_with_conj;
        use faer::{Accum, Conj, MatMut, MatRef, Par};
        use rayon::prelude::*;
        let (p, k) = (self.p, self.k);
        self.totals
            .par_chunks_mut(p * p)
            .zip(self.panel.par_chunks(p * k))
            .with_min_len(8)
            .for_each(|(c, x)| {
                let x = MatRef::from_column_major_slice(x, k, p);
                matmul_with_conj(
                    MatMut::from_column_major_slice_mut(c, p, p),
                    Accum::Add,
                    x.transpose(),
                    Conj::Yes,
                    x,
                    Conj::No,
                    Complex64::new(1.0, 0.0),
                    Par::Seq,
                );
            });
        black_box(&self.totals);
    }
}

/// Transform `segments` segments from segment `from` of every channel, a block of [`BLOCK`]
/// segments at a time, each (segment, channel) taken by whichever thread is free with that
/// thread's transform.
fn segment_stage(
    welch: &Welch,
    channels: &[&[f64]],
    from: usize,
    segments: usize,
    transforms: &[Mutex<SegmentTransform>],
    block: &mut [Complex64],
) -> Result<()> {
    use rayon::prelude::*;
    let p = channels.len();
    let bins = welch.bins();
    let (n, step) = (welch.settings().nperseg, welch.settings().step());
    for first in (from..from + segments).step_by(BLOCK) {
        let count = BLOCK.min(from + segments - first);
        block[..count * p * bins]
            .par_chunks_mut(bins)
            .enumerate()
            .try_for_each(|(job, spectrum)| {
                let slot = rayon::current_thread_index().unwrap_or(0) % transforms.len();
                let mut transform = transforms[slot]
                    .lock()
                    .unwrap_or_else(std::sync::PoisonError::into_inner);
                let (s, c) = (job / p, job % p);
                let start = (first + s) * step;
                transform.transform(&channels[c][start..start + n], spectrum)
            })?;
    }
    black_box(&block);
    Ok(())
}

/// The ordered conditioning of the matrix: inputs `0 .. p−1`, the last channel the output;
/// in ns per bin, in GFLOP/s of the nominal `4·P³/3` flops per bin (an LDLᴴ of the `P × P`
/// matrix), and that rate against `peak` (the median peak rate of the same size).
fn measure_conditioning(
    matrix: &SpectralMatrix,
    n: usize,
    threads: usize,
    timing: Timing,
    peak: f64,
) -> Result<Vec<Measure>> {
    let p = matrix.channels();
    let inputs: Vec<usize> = (0..p - 1).collect();
    let (times, batch) = time_batched(timing, || {
        black_box(Miso::analyse(matrix, &inputs, p - 1)?);
        Ok(())
    })?;
    let bins = matrix.bins() as f64;
    let ns: Vec<f64> = times.iter().map(|t| t / bins * 1e9).collect();
    let flops = 4.0 * (p as f64).powi(3) / 3.0 * bins;
    let rate: Vec<f64> = times.iter().map(|t| flops / t * 1e-9).collect();
    let ratio: Vec<f64> = rate.iter().map(|r| r / peak).collect();
    Ok(vec![
        measure("conditioning", n, p, threads, "ns/bin", &ns, batch),
        measure("conditioning_rate", n, p, threads, "GFLOP/s", &rate, batch),
        measure("conditioning/peak", n, p, threads, "ratio", &ratio, batch),
    ])
}

/// The CPU's model name from `/proc/cpuinfo`, or `unknown`.
fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|text| {
            text.lines()
                .filter_map(|line| line.split_once(':'))
                .find(|(key, _)| key.trim() == "model name")
                .map(|(_, value)| value.split_whitespace().collect::<Vec<_>>().join(" "))
        })
        .filter(|model| !model.is_empty())
        .unwrap_or_else(|| "unknown".to_string())
}

/// The 1-minute load average from `/proc/loadavg`.
fn load_average() -> Option<f64> {
    std::fs::read_to_string("/proc/loadavg")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

//! Computed order tracking: resampling to constant angle increments, order cuts and order
//! spectra per rpm bin.

use crate::map::bin_range;
use crate::{positive, rpm_bin, OrderError, Result};
use realfft::RealFftPlanner;

/// Channels resampled to constant angle increments.
#[derive(Debug, Clone)]
pub struct AngleDomain {
    /// Samples per revolution.
    pub samples_per_rev: usize,
    /// The channels at angles `m / samples_per_rev` revolutions, `m = 0, 1, …`.
    pub channels: Vec<Vec<f64>>,
    /// The speed at the same angles, rpm.
    pub rpm: Vec<f64>,
    /// Time of each angle sample, s.
    pub time_s: Vec<f64>,
    /// The anti-aliasing low-pass: gain 1 up to `passband_hz`, 0 from `stopband_hz` (`None`
    /// when the time-domain rate already holds every order the resampling keeps).
    pub filter_hz: Option<(f64, f64)>,
}

/// Resample `channels` (at `fs` Hz, with the speed `rpm` at every sample) to
/// `samples_per_rev` samples per revolution.
///
/// 1. Angle: `θ[0] = 0`, `θ[n] = θ[n−1] + (rpm[n−1] + rpm[n]) / (2·60·fs)` revolutions (the
///    trapezoidal integral of the speed).
/// 2. Anti-aliasing: the angle-domain Nyquist order `samples_per_rev / 2` is, at the lowest
///    speed `r_min`, the frequency `f_N = samples_per_rev · r_min / 120` Hz. Each channel is
///    low-passed in the time domain with a zero-phase filter applied to the whole record's
///    FFT: gain 1 up to `0.8·f_N`, a raised-cosine roll-off to 0 at `f_N`. Orders up to
///    `0.4 · samples_per_rev` therefore pass unchanged at every speed. When `f_N ≥ fs/2` no
///    filter is needed and none is applied. (The filter is circular: the first and last
///    few periods of its impulse response, `≈ 5/f_N`, mix with the other end.)
/// 3. Interpolation: angle `m / samples_per_rev` is found in `θ` (linear between samples) and
///    each channel read there by cubic (Catmull-Rom) interpolation; the speed linearly.
///
/// ```
/// use miso_orders::angle_resample;
/// let fs = 10_000.0;
/// // 1200 rpm (20 rev/s), order 3: 60 Hz.
/// let x: Vec<f64> = (0..20_000).map(|n| (2.0 * std::f64::consts::PI * 60.0 * n as f64 / fs).cos()).collect();
/// let rpm = vec![1200.0; x.len()];
/// let domain = angle_resample(&[&x], &rpm, fs, 64).unwrap();
/// // Angle sample m is at m/64 revolution: cos(2π·3·m/64).
/// let m = 640;
/// let exact = (2.0 * std::f64::consts::PI * 3.0 * m as f64 / 64.0).cos();
/// assert!((domain.channels[0][m] - exact).abs() < 1e-4);
/// ```
pub fn angle_resample(
    channels: &[&[f64]],
    rpm: &[f64],
    fs: f64,
    samples_per_rev: usize,
) -> Result<AngleDomain> {
    positive("the sampling rate", fs)?;
    positive("the samples per revolution", samples_per_rev as f64)?;
    crate::check_rpm(rpm)?;
    crate::check_channels(channels, rpm.len())?;
    let len = rpm.len();
    if len < 4 {
        return Err(OrderError::TooShort {
            needed: 4,
            got: len,
        });
    }
    let mut theta = Vec::with_capacity(len);
    theta.push(0.0);
    for n in 1..len {
        let previous = theta[n - 1];
        theta.push(previous + (rpm[n - 1] + rpm[n]) / (120.0 * fs));
    }
    let min_rpm = rpm.iter().copied().fold(f64::INFINITY, f64::min);
    let nyquist_hz = samples_per_rev as f64 * min_rpm / 120.0;
    let filter_hz = (nyquist_hz < 0.5 * fs).then_some((0.8 * nyquist_hz, nyquist_hz));
    let spr = samples_per_rev as f64;
    let count = (theta[len - 1] * spr).floor() as usize + 1;
    // Where each angle sample falls: sample index n and fraction in [n, n + 1].
    let mut positions = Vec::with_capacity(count);
    let mut n = 0;
    for m in 0..count {
        let target = m as f64 / spr;
        while n + 2 < len && theta[n + 1] <= target {
            n += 1;
        }
        let fraction = ((target - theta[n]) / (theta[n + 1] - theta[n])).clamp(0.0, 1.0);
        positions.push((n, fraction));
    }
    let mut planner = RealFftPlanner::<f64>::new();
    let mut resampled = Vec::with_capacity(channels.len());
    for data in channels {
        let filtered;
        let source: &[f64] = match filter_hz {
            Some((pass, stop)) => {
                filtered = low_pass(&mut planner, data, fs, pass, stop);
                &filtered
            }
            None => data,
        };
        resampled.push(
            positions
                .iter()
                .map(|&(n, t)| catmull_rom(source, n, t))
                .collect(),
        );
    }
    let lerp = |v: &[f64], (n, t): (usize, f64)| v[n] + t * (v[n + 1] - v[n]);
    Ok(AngleDomain {
        samples_per_rev,
        channels: resampled,
        rpm: positions.iter().map(|&p| lerp(rpm, p)).collect(),
        time_s: positions
            .iter()
            .map(|&(n, t)| (n as f64 + t) / fs)
            .collect(),
        filter_hz,
    })
}

/// The zero-phase low-pass of [`angle_resample`]: gain 1 to `pass` Hz, raised cosine to 0
/// at `stop` Hz, on the FFT of the whole of `x`.
fn low_pass(
    planner: &mut RealFftPlanner<f64>,
    x: &[f64],
    fs: f64,
    pass: f64,
    stop: f64,
) -> Vec<f64> {
    let len = x.len();
    let forward = planner.plan_fft_forward(len);
    let inverse = planner.plan_fft_inverse(len);
    let mut input = x.to_vec();
    let mut spectrum = forward.make_output_vec();
    forward
        .process(&mut input, &mut spectrum)
        .expect("buffers made by the plan");
    for (k, value) in spectrum.iter_mut().enumerate() {
        let f = k as f64 * fs / len as f64;
        let gain = if f <= pass {
            1.0
        } else if f >= stop {
            0.0
        } else {
            0.5 * (1.0 + (std::f64::consts::PI * (f - pass) / (stop - pass)).cos())
        };
        *value *= gain / len as f64;
    }
    // The inverse transform wants real values at DC and (even lengths) at Nyquist.
    spectrum[0].im = 0.0;
    if len.is_multiple_of(2) {
        let last = spectrum.len() - 1;
        spectrum[last].im = 0.0;
    }
    let mut output = inverse.make_output_vec();
    inverse
        .process(&mut spectrum, &mut output)
        .expect("buffers made by the plan");
    output
}

/// Catmull-Rom cubic through `x[n−1..=n+2]` at `n + t` (the end samples repeated).
fn catmull_rom(x: &[f64], n: usize, t: f64) -> f64 {
    let at = |i: isize| x[i.clamp(0, x.len() as isize - 1) as usize];
    let i = n as isize;
    let (p0, p1, p2, p3) = (at(i - 1), at(i), at(i + 1), at(i + 2));
    let a = -0.5 * p0 + 1.5 * p1 - 1.5 * p2 + 0.5 * p3;
    let b = p0 - 2.5 * p1 + 2.0 * p2 - 0.5 * p3;
    let c = -0.5 * p0 + 0.5 * p2;
    ((a * t + b) * t + c) * t + p1
}

/// How an order's amplitude is stated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Amplitude {
    /// Root mean square: `peak / √2` for a sinusoid.
    Rms,
    /// Peak amplitude of the sinusoid.
    Peak,
}

/// What [`order_cuts`] is asked for.
#[derive(Debug, Clone, PartialEq)]
pub struct OrderRequest {
    /// The orders to cut, each rounded to the nearest line `k / revolutions`.
    pub orders: Vec<f64>,
    /// Bin width, rpm (bins centred on its multiples).
    pub rpm_step: f64,
    /// Bins whose centres lie in `[lo, hi]`; `None`: every bin a block falls in.
    pub range: Option<(f64, f64)>,
    /// Revolutions per block: the order resolution is `1 / revolutions`.
    pub revolutions: usize,
    /// RMS or peak.
    pub amplitude: Amplitude,
}

/// Order cuts and order spectra per rpm bin.
#[derive(Debug, Clone, PartialEq)]
pub struct OrderCuts {
    /// Bin centres, rpm.
    pub rpm: Vec<f64>,
    /// Blocks averaged in each bin.
    pub blocks: Vec<usize>,
    /// The orders of the lines cut (the request's, rounded to lines).
    pub orders: Vec<f64>,
    /// `cuts[channel][order][bin]`, in the channel's unit (NaN for a bin without blocks).
    pub cuts: Vec<Vec<Vec<f64>>>,
    /// The order of each spectrum line, `k / revolutions`, up to the Nyquist order.
    pub spectrum_orders: Vec<f64>,
    /// `spectra[bin][channel][line]`.
    pub spectra: Vec<Vec<Vec<f64>>>,
}

/// The spectral line of each order in a block of `revolutions` revolutions (order `k` is
/// line `k·revolutions`, rounded), each order checked to be finite, ≥ 0 and at most the
/// `nyquist` order of the angle domain.
fn order_lines(orders: &[f64], nyquist: f64, revolutions: f64) -> Result<Vec<usize>> {
    orders
        .iter()
        .map(|&order| {
            if !(order.is_finite() && order >= 0.0) {
                return Err(OrderError::NotPositive {
                    what: "an order",
                    value: order,
                });
            }
            if order > nyquist {
                return Err(OrderError::OrderAboveNyquist { order, nyquist });
            }
            Ok((order * revolutions).round() as usize)
        })
        .collect()
}

/// Order amplitudes per rpm bin from the angle-domain channels of `domain`.
///
/// The resampled channels are cut into blocks of `R = revolutions` revolutions (`L = R·spr`
/// samples), overlapped by half, each Hann-windowed (`w[n] = 0.5 − 0.5 cos(2πn/L)`) and
/// transformed. Line `k` is order `k/R`; its peak amplitude in a block is
/// `A_k = 2·|X_k| / Σw` (a sinusoid of that order reads its amplitude; `|X_0| / Σw`, the
/// mean, for order 0), RMS `A_k/√2`. Each
/// block goes to the rpm bin of its mean speed, and a bin's amplitude is the power mean of
/// its blocks', `√(mean A²)`.
///
/// ```
/// use miso_orders::{angle_resample, order_cuts, Amplitude, OrderRequest};
/// let fs = 5000.0;
/// let x: Vec<f64> = (0..50_000).map(|n| 3.0 * (2.0 * std::f64::consts::PI * 40.0 * n as f64 / fs).cos()).collect();
/// let rpm = vec![1200.0; x.len()]; // 20 rev/s: 40 Hz is order 2
/// let domain = angle_resample(&[&x], &rpm, fs, 64).unwrap();
/// let request = OrderRequest { orders: vec![2.0], rpm_step: 100.0, range: None, revolutions: 16, amplitude: Amplitude::Peak };
/// let cuts = order_cuts(&domain, &request).unwrap();
/// assert_eq!(cuts.rpm, [1200.0]);
/// assert!((cuts.cuts[0][0][0] - 3.0).abs() < 1e-3);
/// ```
pub fn order_cuts(domain: &AngleDomain, request: &OrderRequest) -> Result<OrderCuts> {
    positive("the rpm step", request.rpm_step)?;
    positive("the revolutions per block", request.revolutions as f64)?;
    let spr = domain.samples_per_rev;
    let revs = request.revolutions as f64;
    let lines = order_lines(&request.orders, spr as f64 / 2.0, revs)?;
    let len = request
        .revolutions
        .checked_mul(spr)
        .ok_or(OrderError::TooShort {
            needed: usize::MAX,
            got: domain.rpm.len(),
        })?;
    let total = domain.rpm.len();
    if total < len {
        return Err(OrderError::TooShort {
            needed: len,
            got: total,
        });
    }
    let hop = (len / 2).max(1);
    let blocks = (total - len) / hop + 1;
    let window: Vec<f64> = (0..len)
        .map(|n| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * n as f64 / len as f64).cos())
        .collect();
    let window_sum: f64 = window.iter().sum();
    let factor = match request.amplitude {
        Amplitude::Peak => 2.0 / window_sum,
        Amplitude::Rms => std::f64::consts::SQRT_2 / window_sum,
    };
    let spectrum_lines = len / 2 + 1;
    let block_rpm: Vec<f64> = (0..blocks)
        .map(|b| domain.rpm[b * hop..b * hop + len].iter().sum::<f64>() / len as f64)
        .collect();
    let step = request.rpm_step;
    let block_bin: Vec<i64> = block_rpm.iter().map(|&r| rpm_bin(r, step)).collect();
    let (first, bins) = bin_range(&block_bin, request.range, step)?;
    let last = first + bins as i64 - 1;
    let channels = domain.channels.len();
    // Power sums per bin, channel and line.
    let mut power = vec![vec![vec![0.0; spectrum_lines]; channels]; bins];
    let mut counts = vec![0usize; bins];
    let mut planner = RealFftPlanner::<f64>::new();
    let fft = planner.plan_fft_forward(len);
    let mut frame = fft.make_input_vec();
    let mut spectrum = fft.make_output_vec();
    for b in 0..blocks {
        let bin = block_bin[b];
        if !(first..=last).contains(&bin) {
            continue;
        }
        let slot = (bin - first) as usize;
        counts[slot] += 1;
        for (c, data) in domain.channels.iter().enumerate() {
            for ((f, &x), &w) in frame
                .iter_mut()
                .zip(&data[b * hop..b * hop + len])
                .zip(&window)
            {
                *f = x * w;
            }
            fft.process(&mut frame, &mut spectrum)
                .expect("buffers made by the plan");
            for (k, (p, x)) in power[slot][c].iter_mut().zip(&spectrum).enumerate() {
                // Order 0 (and the Nyquist line of an even block) has no mirror image.
                let single = k == 0 || 2 * k == len;
                let a = x.norm() * if single { 0.5 * factor } else { factor };
                *p += a * a;
            }
        }
    }
    let spectra: Vec<Vec<Vec<f64>>> = power
        .iter()
        .zip(&counts)
        .map(|(bin, &count)| {
            bin.iter()
                .map(|lines| {
                    lines
                        .iter()
                        .map(|p| {
                            if count == 0 {
                                f64::NAN
                            } else {
                                (p / count as f64).sqrt()
                            }
                        })
                        .collect()
                })
                .collect()
        })
        .collect();
    let cuts = (0..channels)
        .map(|c| {
            lines
                .iter()
                .map(|&k| spectra.iter().map(|bin| bin[c][k]).collect())
                .collect()
        })
        .collect();
    Ok(OrderCuts {
        rpm: (first..=last).map(|b| b as f64 * step).collect(),
        blocks: counts,
        orders: lines.iter().map(|&k| k as f64 / revs).collect(),
        cuts,
        spectrum_orders: (0..spectrum_lines).map(|k| k as f64 / revs).collect(),
        spectra,
    })
}

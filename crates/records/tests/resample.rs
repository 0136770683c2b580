//! The resampler against its documented behaviour: alignment of channels recorded at
//! different rates, passband and stopband, chunk invariance, refused rates and the output
//! length.

use miso_records::resample::{output_len, RateError, Resampler, MAX_RATIO};
use miso_records::ErrorKind;
use std::f64::consts::PI;
use std::path::Path;

/// `amplitude * sin(2 pi f t + phase)` sampled at `fs` for `n` samples.
fn tone(f: f64, amplitude: f64, phase: f64, fs: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| amplitude * (2.0 * PI * f * i as f64 / fs + phase).sin())
        .collect()
}

/// Deterministic white-ish noise in [-1, 1).
fn noise(n: usize) -> Vec<f64> {
    let mut lcg = miso_testkit::Lcg::new(0x2545_f491_4f6c_dd1d);
    (0..n).map(|_| 2.0 * lcg.uniform() - 1.0).collect()
}

/// The whole signal through a fresh resampler, pushed in chunks of `chunk`.
fn resample_chunked(x: &[f64], from: f64, to: f64, chunk: usize) -> Vec<f64> {
    let mut r = Resampler::new(from, to).unwrap();
    let mut out = Vec::new();
    for piece in x.chunks(chunk.max(1)) {
        r.push(piece, &mut out);
    }
    r.finish(&mut out);
    out
}

fn resample(x: &[f64], from: f64, to: f64) -> Vec<f64> {
    resample_chunked(x, from, to, x.len())
}

/// Output samples to skip at each end: those within half a filter length (plus margin) of the
/// zeros outside the signal.
fn edge(from: f64, to: f64) -> usize {
    let taps = Resampler::new(from, to).unwrap().filter_len();
    (taps as f64 / from * to).ceil() as usize + 2
}

/// Least-squares amplitude and phase of a sinusoid of frequency `f` in `y` (sampled at `fs`)
/// over `y[skip..len - skip]`, as `y ~ a sin(wt + phase)`.
fn fit(y: &[f64], f: f64, fs: f64, skip: usize) -> (f64, f64) {
    let (mut ss, mut sc, mut cc, mut ys, mut yc) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (k, v) in y.iter().enumerate().take(y.len() - skip).skip(skip) {
        let (s, c) = (2.0 * PI * f * k as f64 / fs).sin_cos();
        ss += s * s;
        sc += s * c;
        cc += c * c;
        ys += v * s;
        yc += v * c;
    }
    let det = ss * cc - sc * sc;
    let a = (ys * cc - yc * sc) / det;
    let b = (yc * ss - ys * sc) / det;
    (a.hypot(b), b.atan2(a))
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

fn db(x: f64) -> f64 {
    20.0 * x.log10()
}

/// (1) A tone recorded at 1000 Hz and at 500 Hz, both brought to 400 Hz, lines up sample by
/// sample with each other and with the tone sampled at 400 Hz: the filter delay is compensated.
#[test]
fn channels_at_different_rates_line_up() {
    let (f, amp, phase, secs) = (37.3, 2.5, 0.7, 30.0);
    let a = resample(
        &tone(f, amp, phase, 1000.0, (1000.0 * secs) as usize),
        1000.0,
        400.0,
    );
    let b = resample(
        &tone(f, amp, phase, 500.0, (500.0 * secs) as usize),
        500.0,
        400.0,
    );
    let ideal = tone(f, amp, phase, 400.0, (400.0 * secs) as usize);
    assert_eq!(a.len(), ideal.len());
    assert_eq!(b.len(), ideal.len());
    let skip = edge(1000.0, 400.0).max(edge(500.0, 400.0));
    let mid = skip..ideal.len() - skip;
    let ab = max_abs_diff(&a[mid.clone()], &b[mid.clone()]) / amp;
    let a_ideal = max_abs_diff(&a[mid.clone()], &ideal[mid.clone()]) / amp;
    let b_ideal = max_abs_diff(&b[mid.clone()], &ideal[mid.clone()]) / amp;
    println!("1000->400 vs 500->400: {ab:.1e}; vs ideal: {a_ideal:.1e}, {b_ideal:.1e}");
    assert!(ab < 1e-9, "{ab}");
    assert!(a_ideal < 1e-9 && b_ideal < 1e-9, "{a_ideal} {b_ideal}");
    // The phase too, on its own: a delay of a hundredth of an output sample would show.
    let (_, pa) = fit(&a, f, 400.0, skip);
    let (_, pb) = fit(&b, f, 400.0, skip);
    println!("phase error: {:.1e}, {:.1e} rad", pa - phase, pb - phase);
    assert!((pa - phase).abs() < 1e-9 && (pb - phase).abs() < 1e-9);

    // 500 -> 500 passes the samples through untouched.
    let x = tone(f, amp, phase, 500.0, 5000);
    let same = resample_chunked(&x, 500.0, 500.0, 7);
    assert_eq!(bits(&same), bits(&x));
}

/// The same with rates that are not whole numbers of Hz (the position is then computed in
/// floating point) and a ratio that is not a simple fraction.
#[test]
fn fractional_rates_line_up() {
    let (f, secs) = (21.0, 40.0);
    for (from, to) in [(999.7, 412.3), (470.5, 333.3), (310.0, 499.9)] {
        let n = (from * secs) as usize;
        let y = resample(&tone(f, 1.0, 0.3, from, n), from, to);
        assert_eq!(y.len() as u64, output_len(n as u64, from, to));
        let ideal = tone(f, 1.0, 0.3, to, y.len());
        let skip = edge(from, to);
        let err = max_abs_diff(&y[skip..y.len() - skip], &ideal[skip..y.len() - skip]);
        println!("{from} -> {to}: max error {err:.1e}");
        assert!(err < 1e-8, "{from} -> {to}: {err}");
    }
}

/// (2) Passband: tones up to 0.9 of the lower Nyquist frequency keep their amplitude within
/// 0.001 dB and their phase.
#[test]
fn passband_is_flat_to_nine_tenths_of_the_lower_nyquist() {
    for (from, to, secs) in [
        (1000.0, 480.0, 20.0),
        (48000.0, 44100.0, 0.5),
        (44100.0, 48000.0, 0.5),
        (500.0, 1000.0, 20.0),
    ] {
        let nyquist = f64::min(from, to) / 2.0;
        let n = (from * secs) as usize;
        let skip = edge(from, to);
        let mut worst: f64 = 0.0;
        for i in 1..=18 {
            let f = nyquist * 0.05 * i as f64;
            let y = resample(&tone(f, 1.0, 0.0, from, n), from, to);
            let (gain, phase) = fit(&y, f, to, skip);
            assert!(
                phase.abs() < 1e-9,
                "{from} -> {to} at {f} Hz: phase {phase}"
            );
            worst = worst.max(db(gain).abs());
        }
        println!("{from} -> {to}: worst |gain| to 0.9 Nyquist {worst:.1e} dB");
        assert!(worst < 0.001, "{from} -> {to}: {worst} dB");
    }
}

/// (2) The transition band as documented: -0.004 dB at 0.92, -6.02 dB at 0.95, -90 dB at 0.985
/// and -145 dB at 0.995 of the lower Nyquist frequency.
#[test]
fn transition_band_as_documented() {
    for (from, to) in [(1000.0, 480.0), (48000.0, 44100.0)] {
        let nyquist = f64::min(from, to) / 2.0;
        let n = 40_000;
        let skip = edge(from, to);
        let gain = |q: f64| {
            let y = resample(&tone(q * nyquist, 1.0, 0.0, from, n), from, to);
            db(fit(&y, q * nyquist, to, skip).0)
        };
        let g = [gain(0.92), gain(0.95), gain(0.985), gain(0.995)];
        println!("{from} -> {to}: at 0.92 / 0.95 / 0.985 / 0.995: {g:.4?} dB");
        assert!((g[0] + 0.004).abs() < 0.001, "{g:?}");
        assert!((g[1] + 6.02).abs() < 0.05, "{g:?}");
        assert!((g[2] + 90.0).abs() < 3.0, "{g:?}");
        assert!(g[3] < -140.0, "{g:?}");
    }
}

/// (2) Stopband, downsampling: a tone between the new Nyquist frequency and the old one would
/// alias into the output; it is attenuated by at least 140 dB.
#[test]
fn stopband_rejects_what_would_alias() {
    for (from, to) in [(1000.0, 480.0), (48000.0, 44100.0)] {
        let nyquist = to / 2.0;
        let n = 20_000;
        let skip = edge(from, to);
        let mut worst = f64::NEG_INFINITY;
        for q in [1.00005, 1.0005, 1.002, 1.01, 1.05, 1.2, 1.4, 1.6, 1.8, 1.99] {
            // Up to just below the input's Nyquist frequency.
            let f = f64::min(q * nyquist, 0.9999 * from / 2.0);
            let y = resample(&tone(f, 1.0, 0.2, from, n), from, to);
            let peak = y[skip..y.len() - skip]
                .iter()
                .fold(0.0, |m: f64, v| m.max(v.abs()));
            worst = worst.max(db(peak));
        }
        println!("{from} -> {to}: worst stopband leak {worst:.1} dB");
        assert!(worst < -140.0, "{from} -> {to}: {worst} dB");
    }
}

/// (2) Stopband, upsampling: the images of a tone near the passband edge (above the old Nyquist
/// frequency) are attenuated by at least 140 dB.
#[test]
fn stopband_rejects_images() {
    for (from, to) in [(500.0, 1000.0), (44100.0, 48000.0)] {
        let f = 0.9 * from / 2.0;
        let n = (from * 10.0) as usize;
        let y = resample(&tone(f, 1.0, 0.4, from, n), from, to);
        let ideal = tone(f, 1.0, 0.4, to, y.len());
        let skip = edge(from, to);
        let err = max_abs_diff(&y[skip..y.len() - skip], &ideal[skip..y.len() - skip]);
        println!("{from} -> {to}: residual at {f} Hz {:.1} dB", db(err));
        assert!(db(err) < -140.0, "{from} -> {to}: {} dB", db(err));
    }
}

fn bits(x: &[f64]) -> Vec<u64> {
    x.iter().map(|v| v.to_bits()).collect()
}

/// (3) Any chunking of the input gives the same output bits, and a resampler reused after
/// `finish` gives the same output again.
#[test]
fn chunking_does_not_change_a_bit() {
    let x = noise(30_011);
    for (from, to) in [
        (1000.0, 480.0),
        (44100.0, 48000.0),
        (999.7, 412.3),
        (1000.0, 1000.0),
    ] {
        let whole = bits(&resample(&x, from, to));
        assert_eq!(whole.len() as u64, output_len(x.len() as u64, from, to));
        for chunk in [1, 7, 4096] {
            assert_eq!(
                bits(&resample_chunked(&x, from, to, chunk)),
                whole,
                "{from} -> {to}, chunks of {chunk}"
            );
        }
        // Uneven chunks, empty ones included.
        let mut r = Resampler::new(from, to).unwrap();
        let mut out = Vec::new();
        let mut rest = &x[..];
        let mut size = 0;
        while !rest.is_empty() {
            let take = size.min(rest.len());
            r.push(&rest[..take], &mut out);
            rest = &rest[take..];
            size = (size * 7 + 3) % 5000;
        }
        r.finish(&mut out);
        assert_eq!(bits(&out), whole, "{from} -> {to}, uneven chunks");
        // Reuse after finish.
        let mut again = Vec::new();
        r.push(&x, &mut again);
        r.finish(&mut again);
        assert_eq!(bits(&again), whole, "{from} -> {to}, reused");
    }
}

/// A resampler per channel can be handed to another thread.
#[test]
fn resampler_is_send() {
    fn send<T: Send>(_: &T) {}
    send(&Resampler::new(1000.0, 480.0).unwrap());
}

/// (4) Rates that are not positive finite numbers, and ratios beyond `MAX_RATIO`, are errors.
#[test]
fn bad_rates_are_errors() {
    let bad = [
        0.0,
        -0.0,
        -1.0,
        -1000.0,
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
    ];
    for hz in bad {
        assert!(matches!(
            Resampler::new(hz, 1000.0),
            Err(RateError::BadRate { which: "input", .. })
        ));
        assert!(matches!(
            Resampler::new(1000.0, hz),
            Err(RateError::BadRate {
                which: "output",
                ..
            })
        ));
        assert_eq!(output_len(1000, hz, 1000.0), 0);
        assert_eq!(output_len(1000, 1000.0, hz), 0);
    }
    for (from, to) in [
        (1000.0, 1000.0 / MAX_RATIO / 1.001),
        (1000.0, 1000.0 * MAX_RATIO * 1.001),
        (1.0, 1e6),
        (1e300, 1e-300),
        (1e-300, 1e300),
        (f64::MIN_POSITIVE, 1.0),
    ] {
        assert!(
            matches!(
                Resampler::new(from, to),
                Err(RateError::RatioOutOfRange { .. })
            ),
            "{from} -> {to}"
        );
        assert_eq!(output_len(1000, from, to), 0);
    }
    // The limits themselves are allowed.
    assert!(Resampler::new(1000.0, 1000.0 / MAX_RATIO).is_ok());
    assert!(Resampler::new(10.0, 10.0 * MAX_RATIO).is_ok());

    let err = Resampler::new(1000.0, f64::NAN).unwrap_err();
    assert_eq!(
        err.to_string(),
        "cannot resample: the output rate NaN Hz is not a positive finite number"
    );
    let read = err.into_read_error(Path::new("rig.mf4"));
    assert!(matches!(read.kind, ErrorKind::Option(_)));
    assert_eq!(
        read.to_string(),
        "rig.mf4: cannot resample: the output rate NaN Hz is not a positive finite number"
    );
}

/// (5) `output_len` is what `push` and `finish` produce, for short and long inputs, and is
/// `floor(n * to / from)` exactly for whole-Hz rates.
#[test]
fn output_len_matches_the_output() {
    let x = noise(5000);
    let rates = [
        (1000.0, 480.0),
        (1000.0, 400.0),
        (500.0, 400.0),
        (1000.0, 500.0),
        (44100.0, 48000.0),
        (48000.0, 44100.0),
        (999.7, 412.3),
        (1000.0, 1000.0 / MAX_RATIO),
        (10.0, 10.0 * MAX_RATIO),
        (123.0, 123.0),
    ];
    for (from, to) in rates {
        for n in [0usize, 1, 2, 3, 5, 17, 100, 999, 1000, 1001, 4999, 5000] {
            let y = resample_chunked(&x[..n], from, to, 333);
            assert_eq!(
                y.len() as u64,
                output_len(n as u64, from, to),
                "{n} at {from} -> {to}"
            );
            assert!(y.iter().all(|v| v.is_finite()));
        }
    }
    assert_eq!(output_len(1000, 1000.0, 480.0), 480);
    assert_eq!(output_len(999, 1000.0, 480.0), 479);
    assert_eq!(output_len(3, 1000.0, 400.0), 1);
    assert_eq!(output_len(1001, 1000.0, 500.0), 500);
    assert_eq!(output_len(44100 * 3600, 44100.0, 48000.0), 48000 * 3600);
    assert_eq!(output_len(147, 44100.0, 48000.0), 160);
    assert_eq!(output_len(146, 44100.0, 48000.0), 158);
    assert_eq!(output_len(u64::MAX, 7.0, 7.0), u64::MAX);
}

/// The whole signal through [`Resampler::shifted`], pushed in chunks of `chunk`.
fn shifted_chunked(x: &[f64], from: f64, to: f64, shift: f64, chunk: usize) -> Vec<f64> {
    let mut r = Resampler::shifted(from, to, shift).unwrap();
    let mut out = Vec::new();
    for piece in x.chunks(chunk.max(1)) {
        r.push(piece, &mut out);
    }
    r.finish(&mut out);
    out
}

#[test]
fn a_shifted_grid_evaluates_the_input_at_the_shifted_times() {
    // A tone in the passband, read `shift` input samples later: its phase moves by
    // 2 pi f shift / from, its amplitude stays.
    let n = 6000;
    for (from, to) in [(1000.0, 1000.0), (1000.0, 480.0), (500.0, 1000.0)] {
        let f = 0.3 * f64::min(from, to);
        let x = tone(f, 1.0, 0.4, from, n);
        for shift in [-0.28, 0.05, 0.5, 3.75, -12.25] {
            let y = shifted_chunked(&x, from, to, shift, 1000);
            assert_eq!(y.len() as u64, output_len(n as u64, from, to));
            let (lead, tail) = Resampler::shifted(from, to, shift).unwrap().lost_at_ends();
            let kept = &y[lead as usize..y.len() - tail as usize];
            // y[k] (kept from `lead` on) is x at position (k + lead) * from / to + shift.
            let phase0 = 0.4 + 2.0 * PI * f * (lead as f64 / to + shift / from);
            let (a, phase) = fit(kept, f, to, 0);
            assert!(
                (a - 1.0).abs() < 1e-6,
                "{from}->{to} by {shift}: amplitude {a}"
            );
            let err = (phase - phase0 + PI).rem_euclid(2.0 * PI) - PI;
            assert!(
                err.abs() < 1e-6,
                "{from}->{to} by {shift}: phase off by {err}"
            );
        }
    }
}

#[test]
fn the_rows_kept_read_nothing_outside_the_input() {
    // The outputs between the counts of `lost_at_ends` are the same whatever lies beyond
    // the input's ends: computed with other samples there, they do not change.
    let x = noise(3000);
    let pad = 700;
    let mut wider = noise(3000 + 2 * pad);
    wider[pad..pad + x.len()].copy_from_slice(&x);
    for (from, to) in [(1000.0, 1000.0), (1000.0, 480.0), (480.0, 1000.0)] {
        for shift in [-0.28, 0.28, 7.5, -40.0] {
            let y = shifted_chunked(&x, from, to, shift, 333);
            let r = Resampler::shifted(from, to, shift).unwrap();
            let (lead, tail) = r.lost_at_ends();
            // The same grid over the wider input: shifted by the padding, in input samples.
            let z = shifted_chunked(&wider, from, to, shift + pad as f64, 4096);
            for k in lead as usize..y.len() - tail as usize {
                assert!(
                    (y[k] - z[k]).abs() <= 1e-12,
                    "{from}->{to} by {shift}: output {k} of {} reads past the input ({} vs {})",
                    y.len(),
                    y[k],
                    z[k]
                );
            }
        }
    }
}

#[test]
fn a_shifted_grid_is_independent_of_chunking() {
    let x = noise(5000);
    for shift in [-0.28, 1234.5, -2000.25] {
        let whole = shifted_chunked(&x, 1000.0, 1000.0, shift, x.len());
        for chunk in [1, 7, 4096] {
            assert_eq!(
                bits(&shifted_chunked(&x, 1000.0, 1000.0, shift, chunk)),
                bits(&whole),
                "shift {shift}, chunk {chunk}"
            );
        }
    }
}

#[test]
fn bad_shifts_are_errors() {
    for shift in [f64::NAN, f64::INFINITY, 1e17] {
        assert!(matches!(
            Resampler::shifted(1000.0, 1000.0, shift),
            Err(RateError::BadShift { .. })
        ));
    }
}

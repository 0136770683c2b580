//! Speed from the simulated tacho, order cuts of a synthetic run-up against its known
//! amplitudes, and an rpm map of a constant-speed record against the whole-record matrix.

use miso_orders::{
    angle_resample, order_cuts, rpm_map, tacho_rpm, Amplitude, OrderError, OrderRequest,
    RpmMapRequest,
};
use miso_sim::{MountKind, Options, Params, RunUp, Simulation};
use miso_spectral::WelchConfig;
use std::convert::Infallible;
use std::f64::consts::PI;

#[test]
fn simulated_tacho_gives_the_speed_within_a_thousandth() {
    let params = Params::fap1314();
    let mut options = Options::new(&params, MountKind::Classic);
    let sweep = RunUp {
        start_rpm: 800.0,
        end_rpm: 2400.0,
    };
    options.steps = 50_000; // 5 s: a steep sweep, 320 rpm/s
    options.run_up = Some(sweep);
    let fs = 1.0 / params.simulation.dt_s;
    let simulation = Simulation::new(&params, options).unwrap();
    let (mut tacho, mut truth) = (Vec::new(), Vec::new());
    simulation
        .run(|s| {
            tacho.push(s.tacho_v);
            truth.push(s.engine_speed_rpm);
            Ok::<(), Infallible>(())
        })
        .unwrap();
    let rpm = tacho_rpm(&tacho, fs, 1, None).unwrap();
    let duration = 50_000.0 / fs;
    let mut worst: f64 = 0.0;
    for (n, (&estimate, &exact)) in rpm.iter().zip(&truth).enumerate() {
        let t = n as f64 / fs;
        // After the first two revolutions and before the last one.
        let revolutions = sweep.revolutions(t, duration);
        if revolutions > 2.0 && revolutions < sweep.revolutions(duration, duration) - 1.0 {
            worst = worst.max((estimate / exact - 1.0).abs());
        }
    }
    assert!(worst < 1e-3, "worst relative speed error {worst}");
    // And a good deal better than the requirement: the edges are interpolated exactly.
    assert!(worst < 1e-5, "worst relative speed error {worst}");
}

#[test]
fn bad_tachos_are_refused_with_their_numbers() {
    assert_eq!(
        tacho_rpm(&[2.0; 100], 1000.0, 1, None),
        Err(OrderError::ConstantTacho { value: 2.0 })
    );
    let mut x = vec![0.0; 100];
    x[40] = 5.0;
    assert!(matches!(
        tacho_rpm(&x, 1000.0, 1, None),
        Err(OrderError::TooFewPulses {
            needed: 2,
            got: 1,
            ..
        })
    ));
    x[70] = f64::NAN;
    assert!(matches!(
        tacho_rpm(&x, 1000.0, 1, None),
        Err(OrderError::NonFinite { sample: 70, .. })
    ));
    assert!(matches!(
        tacho_rpm(&[0.0, 5.0, 0.0, 5.0], 1000.0, 0, None),
        Err(OrderError::NotPositive { .. })
    ));
    // A level the tacho never reaches.
    assert!(matches!(
        tacho_rpm(&[0.0, 5.0, 0.0, 5.0], 1000.0, 1, Some(7.0)),
        Err(OrderError::TooFewPulses { got: 0, .. })
    ));
}

/// A run-up from 1000 to 3000 rpm over 20 s at 4 kHz with order 2 of amplitude
/// `a2(rpm) = 1 + rpm/1000` and order 4.5 of constant amplitude 0.5, plus a 317 Hz tone
/// (no order).
#[test]
fn order_cuts_of_a_synthetic_run_up_match_the_truth() {
    let fs = 4000.0;
    let duration = 20.0;
    let len = (duration * fs) as usize;
    let (r0, r1) = (1000.0, 3000.0);
    let speed = |t: f64| r0 + (r1 - r0) * t / duration;
    let angle = |t: f64| (r0 * t + (r1 - r0) * t * t / (2.0 * duration)) / 60.0; // revolutions
    let a2 = |rpm: f64| 1.0 + rpm / 1000.0;
    let mut x = Vec::with_capacity(len);
    let mut rpm = Vec::with_capacity(len);
    for n in 0..len {
        let t = n as f64 / fs;
        let theta = 2.0 * PI * angle(t);
        x.push(
            a2(speed(t)) * (2.0 * theta).cos()
                + 0.5 * (4.5 * theta + 0.3).sin()
                + 0.2 * (2.0 * PI * 317.0 * t).sin(),
        );
        rpm.push(speed(t));
    }
    let domain = angle_resample(&[&x], &rpm, fs, 32).unwrap();
    let request = OrderRequest {
        orders: vec![2.0, 4.5],
        rpm_step: 100.0,
        range: None,
        revolutions: 8,
        amplitude: Amplitude::Rms,
    };
    let cuts = order_cuts(&domain, &request).unwrap();
    assert_eq!(cuts.orders, [2.0, 4.5]);
    let mut checked = 0;
    for (b, &centre) in cuts.rpm.iter().enumerate() {
        if !(1200.0..=2800.0).contains(&centre) || cuts.blocks[b] == 0 {
            continue;
        }
        // The truth: the RMS of a2 over the bin (a2 is linear, the mean square over a bin
        // of width 100 differs from a2(centre)² by (a2'·50)²/3, below 1e-3 relative).
        let expected_2 = a2(centre) / 2f64.sqrt();
        let expected_45 = 0.5 / 2f64.sqrt();
        let got_2 = cuts.cuts[0][0][b];
        let got_45 = cuts.cuts[0][1][b];
        assert!(
            (got_2 / expected_2 - 1.0).abs() < 0.01,
            "{centre} rpm order 2: {got_2} vs {expected_2}"
        );
        assert!(
            (got_45 / expected_45 - 1.0).abs() < 0.01,
            "{centre} rpm order 4.5: {got_45} vs {expected_45}"
        );
        checked += 1;
    }
    assert!(checked >= 15, "{checked} bins checked");
    // The order spectrum: the lines between the orders hold little.
    let middle = cuts.rpm.iter().position(|&r| r == 2000.0).unwrap();
    let line_3 = cuts.spectrum_orders.iter().position(|&o| o == 3.0).unwrap();
    assert!(cuts.spectra[middle][0][line_3] < 0.01 * cuts.cuts[0][0][middle]);
}

#[test]
fn rpm_map_of_a_constant_speed_is_the_whole_record() {
    let welch = WelchConfig::new(1000.0, 256).build().unwrap();
    let n = 10_000;
    let a: Vec<f64> = (0..n)
        .map(|k| ((k * 7919) % 1013) as f64 / 1013.0 - 0.5)
        .collect();
    let b: Vec<f64> = (0..n)
        .map(|k| a[k] * 0.7 + (0.05 * k as f64).sin())
        .collect();
    let rpm = vec![1480.0; n];
    let request = RpmMapRequest {
        rpm_step: 50.0,
        range: Some((1400.0, 1550.0)),
    };
    let map = rpm_map(&welch, &[&a, &b], &rpm, &request).unwrap();
    assert_eq!(
        map.bins.iter().map(|bin| bin.rpm).collect::<Vec<_>>(),
        [1400.0, 1450.0, 1500.0, 1550.0]
    );
    let whole = welch.spectral_matrix(&[&a, &b]).unwrap();
    let bin = &map.bins[2];
    assert_eq!(bin.segments, whole.segments());
    let matrix = bin.matrix.as_ref().unwrap();
    for k in 0..whole.bins() {
        assert_eq!(matrix.matrix(k), whole.matrix(k));
    }
    assert!(map.bins[0].matrix.is_none() && map.bins[0].segments == 0);
}

#[test]
fn rpm_map_splits_a_sweep_by_segment_speed() {
    // Segments of a two-step speed go to their own bins; a matrix per bin equals the
    // matrix of that stretch alone.
    let welch = WelchConfig::new(1000.0, 128).noverlap(64).build().unwrap();
    let n = 4096;
    let x: Vec<f64> = (0..n).map(|k| ((k * 104_729) % 997) as f64).collect();
    let rpm: Vec<f64> = (0..n)
        .map(|k| if k < 2048 { 1000.0 } else { 2000.0 })
        .collect();
    let request = RpmMapRequest {
        rpm_step: 500.0,
        range: None,
    };
    let map = rpm_map(&welch, &[&x], &rpm, &request).unwrap();
    assert_eq!(map.bins.len(), 3);
    // Segment s covers s·64 .. s·64 + 128: 0..=30 lie before the step, 31 straddles it
    // (mean 1500 rpm) and 32.. lie after it.
    let low = welch.spectral_matrix(&[&x[..30 * 64 + 128]]).unwrap();
    assert_eq!(map.bins[0].segments, low.segments());
    let got = map.bins[0].matrix.as_ref().unwrap();
    for k in 0..low.bins() {
        assert_eq!(got.matrix(k), low.matrix(k));
    }
    assert_eq!(map.bins[1].segments, 1);
    let total: usize = map.bins.iter().map(|b| b.segments).sum();
    assert_eq!(total, welch.settings().segments_in(n));
}

#[test]
fn the_whole_record_map_on_all_threads_is_the_streamed_map_bit_for_bit() {
    // A speed that rises, falls and rises again, so that bins get several stretches (and
    // stretches longer than a panel of 32 segments where the speed dwells), with a range
    // that cuts some bins off; the stream is fed in uneven pieces.
    use miso_orders::map::MapStream;
    let welch = WelchConfig::new(1000.0, 64).build().unwrap();
    let n = 40_000;
    let rpm: Vec<f64> = (0..n)
        .map(|k| {
            let t = k as f64 / n as f64;
            if t < 0.3 {
                1000.0
            } else {
                1500.0 + 600.0 * (6.0 * t).sin()
            }
        })
        .collect();
    let x: Vec<f64> = (0..n).map(|k| ((k * 7919) % 1013) as f64 - 500.0).collect();
    let y: Vec<f64> = (0..n)
        .map(|k| 0.3 * x[k] + (0.01 * k as f64).cos())
        .collect();
    for range in [None, Some((1100.0, 1800.0))] {
        let request = RpmMapRequest {
            rpm_step: 100.0,
            range,
        };
        let whole = rpm_map(&welch, &[&x, &y], &rpm, &request).unwrap();
        let mut stream = MapStream::new(&welch, 2, &request).unwrap();
        let mut start = 0;
        for length in [1, 700, 13, 5000].iter().cycle() {
            let end = (start + length).min(n);
            stream
                .push(&[&x[start..end], &y[start..end]], &rpm[start..end])
                .unwrap();
            start = end;
            if start == n {
                break;
            }
        }
        let streamed = stream.finish(None).unwrap();
        assert_eq!(whole.segment_rpm, streamed.segment_rpm);
        assert_eq!(whole.bins.len(), streamed.bins.len());
        let mut several = 0;
        for (a, b) in whole.bins.iter().zip(&streamed.bins) {
            assert_eq!((a.rpm, a.segments), (b.rpm, b.segments));
            several += usize::from(a.segments > 40);
            match (&a.matrix, &b.matrix) {
                (Some(ma), Some(mb)) => {
                    // Debug prints the shortest text that reads back to the same bits.
                    for k in 0..ma.bins() {
                        let (ta, tb) =
                            (format!("{:?}", ma.matrix(k)), format!("{:?}", mb.matrix(k)));
                        assert_eq!(ta, tb, "{} rpm", a.rpm);
                    }
                }
                (None, None) => {}
                _ => panic!("{} rpm: a matrix on one side only", a.rpm),
            }
        }
        assert!(several > 0, "no bin with more than a panel of segments");
    }
}

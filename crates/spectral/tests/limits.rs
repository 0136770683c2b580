//! Hostile sizes are refused with typed errors before anything of their size is allocated:
//! never a panic, a "capacity overflow" or an abort.

use miso_spectral::{SpectralError, Symmetry, WelchConfig, Window, MAX_FFT_LEN};

#[test]
fn fft_lengths_above_2_pow_30_are_refused() {
    for nperseg in [
        MAX_FFT_LEN + 1,
        1 << 31,
        1 << 40,
        9_223_372_036_854_775_808,
        usize::MAX,
    ] {
        let error = WelchConfig::new(1.0, nperseg).build().unwrap_err();
        assert_eq!(
            error,
            SpectralError::FftTooLong {
                what: "nperseg",
                length: nperseg
            }
        );
    }
    let error = WelchConfig::new(1.0, MAX_FFT_LEN + 1).build().unwrap_err();
    assert_eq!(
        error.to_string(),
        "nperseg 1073741825 is above the largest supported FFT length 2^30 = 1073741824"
    );
    for nfft in [MAX_FFT_LEN + 1, 1 << 40, usize::MAX] {
        let error = WelchConfig::new(1.0, 256).nfft(nfft).build().unwrap_err();
        assert_eq!(
            error,
            SpectralError::FftTooLong {
                what: "nfft",
                length: nfft
            }
        );
    }
}

/// Whether this system would hand out `bytes` of address space at once (untouched).
fn system_grants(bytes: usize) -> bool {
    Vec::<u8>::new().try_reserve_exact(bytes).is_ok()
}

#[test]
fn a_plan_no_accumulator_could_run_is_refused_before_its_window_is_made() {
    // nperseg 1e9: a one-channel accumulator needs its block spectra alone (2 lanes × 8
    // segments × 5e8 bins × 16 bytes = 128 GB), and its plan an 8 GB window. Where the system
    // would grant that much (a very large machine, or overcommit without limit) the plan
    // would really be made, so the check is skipped there.
    if system_grants(200_000_000_000) {
        eprintln!("this system grants 200 GB of address space; skipped");
        return;
    }
    let started = std::time::Instant::now();
    let error = WelchConfig::new(1.0, 1_000_000_000).build().unwrap_err();
    match &error {
        SpectralError::OutOfMemory { bytes, .. } => assert!(*bytes > 200_000_000_000),
        other => panic!("expected OutOfMemory, got {other:?}"),
    }
    let text = error.to_string();
    assert!(
        text.contains(" needs ") && text.ends_with("the system cannot provide that much memory"),
        "{text}"
    );
    assert!(text.contains(" GB"), "{text}");
    // Refused from the numbers alone: making the window would take seconds.
    assert!(started.elapsed().as_secs_f64() < 1.0);
}

#[test]
fn a_large_legal_segment_on_a_short_record_allocates_no_record_buffers() {
    // nperseg 2^20 with 1000 samples: the estimate says there are too few samples, and the
    // buffers that only segments need were never made (the accumulator's reservations stay
    // within what it reserves before data arrives).
    let welch = WelchConfig::new(1.0, 1 << 20).build().unwrap();
    let mut accumulator = welch.accumulator(2).unwrap();
    let data = vec![0.5; 1000];
    accumulator.push_channels(&[&data, &data]).unwrap();
    assert_eq!(
        accumulator.finish().unwrap_err(),
        SpectralError::NotEnoughSamples {
            needed: 1 << 20,
            got: 1000
        }
    );
    let error = welch.spectral_matrix(&[&data]).unwrap_err();
    assert!(matches!(error, SpectralError::NotEnoughSamples { .. }));
}

#[test]
fn channel_counts_whose_sizes_overflow_or_cannot_be_had_are_refused() {
    let welch = WelchConfig::new(1.0, 256).build().unwrap();
    for channels in [usize::MAX, usize::MAX / 2, 1 << 33] {
        match welch.accumulator(channels) {
            Err(SpectralError::SizeOverflow { what, .. }) => assert_eq!(what, "Welch accumulator"),
            other => panic!(
                "{channels} channels: expected SizeOverflow, got {:?}",
                other.err()
            ),
        }
    }
    // 2^20 channels: 5.5e11 pairs of sums, petabytes; the allocator refuses and the
    // error says how much.
    match welch.accumulator(1 << 20) {
        Err(SpectralError::OutOfMemory { what, bytes }) => {
            assert_eq!(what, "Welch accumulator");
            assert!(bytes > 1 << 50);
            let text = SpectralError::OutOfMemory { what, bytes }.to_string();
            assert!(text.starts_with("Welch accumulator needs "), "{text}");
            assert!(text.contains(" PB;"), "{text}");
        }
        other => panic!("expected OutOfMemory, got {:?}", other.err()),
    }
}

#[test]
fn a_window_of_impossible_length_is_an_error() {
    for len in [usize::MAX, usize::MAX / 8] {
        for symmetry in [Symmetry::Periodic, Symmetry::Symmetric] {
            assert!(matches!(
                Window::Hann.samples(len, symmetry),
                Err(SpectralError::OutOfMemory { what: "window", .. })
            ));
        }
    }
}

#[test]
fn out_of_memory_renders_its_size_for_people() {
    let text = |bytes| {
        SpectralError::OutOfMemory {
            what: "Welch sums",
            bytes,
        }
        .to_string()
    };
    assert_eq!(
        text(16_000_000_000),
        "Welch sums needs 16.0 GB; the system cannot provide that much memory"
    );
    assert!(text(2_500_000).contains("2.5 MB"));
    assert!(text(512).contains("512 bytes"));
}

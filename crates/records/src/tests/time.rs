//! The time-column check: a batch of rows at once against the same rows one by one.

use crate::{Source, UniformTime};
use std::path::Path;

/// The check's state after `times` (at lines 2, 3, …) went in, in pieces of the given
/// lengths through `push_rows` or (`pieces` empty) row by row through `push`; or the first
/// error's message. The state as its debug text, which holds every field.
fn checked(times: &[f64], pieces: &[usize]) -> Result<String, String> {
    let mut clock = UniformTime::new(Source::new(Path::new("t.csv")), "time_s".into(), 0);
    let lines: Vec<u64> = (2..2 + times.len() as u64).collect();
    let outcome = if pieces.is_empty() {
        times
            .iter()
            .zip(&lines)
            .try_for_each(|(&t, &line)| clock.push(t, line))
    } else {
        let mut start = 0;
        pieces
            .iter()
            .cycle()
            .try_for_each(|&length| {
                let end = (start + length).min(times.len());
                let pushed = clock.push_rows(&times[start..end], &lines[start..end]);
                start = end;
                match pushed {
                    Ok(()) if end < times.len() => Ok(()),
                    Ok(()) => Err(None),
                    Err(error) => Err(Some(error)),
                }
            })
            .or_else(|stop| stop.map_or(Ok(()), Err))
    };
    outcome.map_err(|error| error.to_string())?;
    let rate = clock.finish().map_err(|error| error.to_string());
    Ok(format!("{clock:?} {rate:?}"))
}

#[test]
fn a_batch_of_times_is_checked_as_the_same_times_one_by_one() {
    let mut random = miso_testkit::SplitMix::new(7);
    let mut cases = 0;
    let mut refused = 0;
    for case in 0..400 {
        let rows = 1 + (random.next_u64() % 3000) as usize;
        let step = 1e-4 * (1.0 + random.uniform());
        // Times as a file writes them (rounded to a few digits, so that steps differ in
        // their last bits), some with a fault: a repeated or dropped sample, a jump back,
        // a step a little off (caught at the end), a NaN.
        let digits = 4 + (random.next_u64() % 10) as i32;
        let scale = 10f64.powi(digits);
        let mut times: Vec<f64> = (0..rows)
            .map(|i| ((i as f64 * step + 3.0) * scale).round() / scale)
            .collect();
        let at = (random.next_u64() as usize) % rows;
        match case % 7 {
            0 => times[at] = times[at.saturating_sub(1)],
            1 => times[at..].iter_mut().for_each(|t| *t += step),
            2 => times[at] -= 10.0 * step,
            3 => times[at] += 5e-3 * step,
            4 if rows > 10 => times[at] = f64::NAN,
            _ => {}
        }
        let one_by_one = checked(&times, &[]);
        refused += usize::from(one_by_one.is_err());
        for pieces in [vec![rows], vec![1], vec![2, 5, 1], vec![64, 3, 1000]] {
            assert_eq!(
                checked(&times, &pieces),
                one_by_one,
                "case {case}, pieces {pieces:?}"
            );
            cases += 1;
        }
    }
    assert!(cases == 1600 && refused > 100, "{refused} of 400 refused");
}

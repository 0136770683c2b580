//! The channels taken when none is named: the largest set of data channels that share one
//! length and one sampling rate.
//!
//! CSV, WAV and raw files (and tables in memory) give every channel the record's rows and
//! rate, so the default is every data channel, as ever. A MATLAB file's variables, MDF 4
//! channel groups, TDMS channels and UFF datasets have their own lengths and rates
//! ([`RecordSource::shapes`](miso_records::RecordSource::shapes)); channels used together
//! are analysed over the shortest and must share one rate, so a stray short variable would
//! cut every channel to its length, and a channel at another rate would be refused. The
//! default therefore takes the channels of the largest set that agree in both. Where two
//! sets are equally large, the one holding the file's last data channel is taken (it is the
//! default output), else the one whose first channel comes first in file order. A channel
//! whose file tells neither its length nor its rate goes with any set. Where the largest
//! set is a single channel, a coherence analysis takes every data channel instead (as the
//! file has them: channels of different rates are then refused, naming each one's rate).
//!
//! The channels left out are listed in the [`DefaultChoice`], with their length and rate
//! and the taken set's, for the front ends to say so.

use miso_records::ChannelShape;

/// A channel left out of the default choice.
#[derive(Debug, Clone, PartialEq)]
pub struct LeftOut {
    /// The channel's name.
    pub name: String,
    /// Its length and rate.
    pub shape: ChannelShape,
}

/// The channels chosen by default (no channel named), and those left out because their
/// length or rate differs from the chosen ones'.
#[derive(Debug, Clone, PartialEq)]
pub struct DefaultChoice {
    /// The chosen channels' names, in the order analysed (for coherence: the inputs, then
    /// the output).
    pub channels: Vec<String>,
    /// The length and rate the chosen channels share (unknown for a uniform record).
    pub shape: ChannelShape,
    /// The data channels left out, in file order.
    pub left_out: Vec<LeftOut>,
}

impl DefaultChoice {
    /// The channels left out and why, in one phrase: `stray (10000 samples, the others
    /// 120000)`, `road_m (1024 samples at 500 Hz, the others 2048 at 1000 Hz)`; `None` when
    /// none was left out.
    ///
    /// ```
    /// use miso_pipeline::defaults::{DefaultChoice, LeftOut};
    /// use miso_records::ChannelShape;
    /// let choice = DefaultChoice {
    ///     channels: vec!["a".into(), "b".into(), "c".into()],
    ///     shape: ChannelShape { samples: Some(120_000), rate_hz: Some(1000.0) },
    ///     left_out: vec![LeftOut {
    ///         name: "stray".into(),
    ///         shape: ChannelShape { samples: Some(10_000), rate_hz: Some(1000.0) },
    ///     }],
    /// };
    /// assert_eq!(
    ///     choice.left_out_text().unwrap(),
    ///     "stray (10000 samples, the others 120000)"
    /// );
    /// ```
    pub fn left_out_text(&self) -> Option<String> {
        if self.left_out.is_empty() {
            return None;
        }
        let parts: Vec<String> = self
            .left_out
            .iter()
            .map(|c| format!("{} ({})", c.name, self.difference(&c.shape)))
            .collect();
        Some(parts.join(", "))
    }

    /// How `shape` differs from the chosen channels': `10000 samples, the others 120000`.
    fn difference(&self, shape: &ChannelShape) -> String {
        let count = |s: &ChannelShape| {
            s.samples
                .map_or("an unknown number of".into(), |n| n.to_string())
        };
        let rate = |s: &ChannelShape| {
            s.rate_hz
                .map_or("an unknown rate".into(), |r| format!("{r} Hz"))
        };
        let same_length = shape.samples == self.shape.samples;
        let same_rate = ChannelShape {
            samples: None,
            rate_hz: shape.rate_hz,
        }
        .agrees(&ChannelShape {
            samples: None,
            rate_hz: self.shape.rate_hz,
        });
        match (same_length, same_rate) {
            (false, true) => format!(
                "{} samples, the others {}",
                count(shape),
                count(&self.shape)
            ),
            (true, false) => format!("{}, the others {}", rate(shape), rate(&self.shape)),
            _ => format!(
                "{} samples at {}, the others {} at {}",
                count(shape),
                rate(shape),
                count(&self.shape),
                rate(&self.shape)
            ),
        }
    }
}

/// The default channels among `data` (column indices, in file order) of a record whose
/// columns have `shapes` (empty: all alike), with the channels left out by index, see the
/// [module](self) documentation.
///
/// ```
/// use miso_pipeline::defaults::largest_agreeing;
/// use miso_records::ChannelShape;
/// let shape = |n| ChannelShape { samples: Some(n), rate_hz: Some(1000.0) };
/// let shapes = [shape(120_000), shape(10_000), shape(120_000), shape(120_000)];
/// assert_eq!(largest_agreeing(&[0, 1, 2, 3], &shapes), (vec![0, 2, 3], vec![1]));
/// // A tie: the set of the last channel.
/// let shapes = [shape(10), shape(20), shape(10), shape(20)];
/// assert_eq!(largest_agreeing(&[0, 1, 2, 3], &shapes), (vec![1, 3], vec![0, 2]));
/// ```
pub fn largest_agreeing(data: &[usize], shapes: &[ChannelShape]) -> (Vec<usize>, Vec<usize>) {
    if shapes.len() <= data.iter().copied().max().unwrap_or(0) {
        return (data.to_vec(), Vec::new());
    }
    // Sets in the order of their first channel; unknown shapes join every set.
    let mut sets: Vec<(ChannelShape, Vec<usize>)> = Vec::new();
    for &c in data {
        let shape = shapes[c];
        if shape.is_unknown() {
            continue;
        }
        match sets.iter_mut().find(|(s, _)| s.agrees(&shape)) {
            Some((_, members)) => members.push(c),
            None => sets.push((shape, vec![c])),
        }
    }
    if sets.len() <= 1 {
        return (data.to_vec(), Vec::new());
    }
    let largest = sets.iter().map(|(_, m)| m.len()).max().unwrap_or(0);
    let last = data.iter().copied().rfind(|&c| !shapes[c].is_unknown());
    let candidates: Vec<&Vec<usize>> = sets
        .iter()
        .map(|(_, m)| m)
        .filter(|m| m.len() == largest)
        .collect();
    let chosen = candidates
        .iter()
        .find(|m| last.is_some_and(|l| m.contains(&l)))
        .unwrap_or(&candidates[0]);
    let taken: Vec<usize> = data
        .iter()
        .copied()
        .filter(|c| chosen.contains(c) || shapes[*c].is_unknown())
        .collect();
    let left: Vec<usize> = data
        .iter()
        .copied()
        .filter(|c| !taken.contains(c))
        .collect();
    (taken, left)
}

/// The [`DefaultChoice`] of `chosen` (column indices, in the order analysed) among `data`
/// with the channels `left` (indices) left out, named by `names`, shaped by `shapes`.
pub(crate) fn describe(
    names: &[String],
    shapes: &[ChannelShape],
    chosen: &[usize],
    left: &[usize],
) -> DefaultChoice {
    let shape_of = |c: usize| shapes.get(c).copied().unwrap_or_default();
    let shape = chosen
        .iter()
        .map(|&c| shape_of(c))
        .find(|s| !s.is_unknown())
        .unwrap_or_default();
    DefaultChoice {
        channels: chosen.iter().map(|&c| names[c].clone()).collect(),
        shape,
        left_out: left
            .iter()
            .map(|&c| LeftOut {
                name: names[c].clone(),
                shape: shape_of(c),
            })
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shape(samples: u64, rate: f64) -> ChannelShape {
        ChannelShape {
            samples: Some(samples),
            rate_hz: Some(rate),
        }
    }

    #[test]
    fn uniform_and_unshaped_records_keep_every_channel() {
        assert_eq!(largest_agreeing(&[0, 1, 2], &[]), (vec![0, 1, 2], vec![]));
        let same = [shape(5, 1.0); 3];
        assert_eq!(largest_agreeing(&[0, 1, 2], &same), (vec![0, 1, 2], vec![]));
    }

    #[test]
    fn rates_split_sets_and_ties_go_first_in_file_order_without_the_last() {
        // {0, 1} at 1000 Hz, {2, 3} at 500 Hz, the last channel (4) alone.
        let shapes = [
            shape(10, 1000.0),
            shape(10, 1000.0),
            shape(10, 500.0),
            shape(10, 500.0),
            shape(7, 1000.0),
        ];
        assert_eq!(
            largest_agreeing(&[0, 1, 2, 3, 4], &shapes),
            (vec![0, 1], vec![2, 3, 4])
        );
        // The time column (not in `data`) is not counted.
        assert_eq!(largest_agreeing(&[2, 3, 4], &shapes), (vec![2, 3], vec![4]));
    }

    #[test]
    fn unknown_shapes_go_with_the_chosen_set() {
        let shapes = [
            shape(10, 1.0),
            ChannelShape::default(),
            shape(4, 1.0),
            shape(10, 1.0),
        ];
        assert_eq!(
            largest_agreeing(&[0, 1, 2, 3], &shapes),
            (vec![0, 1, 3], vec![2])
        );
    }

    #[test]
    fn the_reason_names_what_differs() {
        let choice = describe(
            &["a".into(), "b".into(), "slow".into(), "both".into()],
            &[
                shape(2048, 1000.0),
                shape(2048, 1000.0),
                shape(2048, 500.0),
                shape(1024, 500.0),
            ],
            &[0, 1],
            &[2, 3],
        );
        assert_eq!(
            choice.left_out_text().unwrap(),
            "slow (500 Hz, the others 1000 Hz), both (1024 samples at 500 Hz, the others 2048 at 1000 Hz)"
        );
        assert_eq!(choice.channels, ["a", "b"]);
    }
}

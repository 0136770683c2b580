//! What `spectral coherence` computed for one output: the data type that the summary, the
//! CSV and JSON writers, the plots and `spectral reproduce` read.

use miso_spectral::{Miso, SpectralMatrix};
use std::sync::Arc;

/// The analysis as a whole: what was read, what was computed.
pub struct Analysis {
    /// Input column names, in conditioning order.
    pub input_names: Vec<String>,
    /// The channel of each input (in conditioning order) in `matrix`.
    pub input_channels: Vec<usize>,
    /// Whether the conditioning order was chosen by `--order auto`.
    pub auto_order: bool,
    /// `--orders`: each input's partial coherence range over all orders (inputs as given).
    pub order_ranges: Option<Vec<miso_spectral::order::OrderRange>>,
    /// `--principal`: the principal-input decomposition.
    pub principal: Option<miso_spectral::Principal>,
    /// Derived channels (`NAME=EXPR`), as evaluated.
    pub derived: Vec<String>,
    /// Output column name.
    pub output_name: String,
    /// The spectral matrix of inputs then output(s), shared by the analyses of one pass.
    pub matrix: Arc<SpectralMatrix>,
    /// The conditioning result.
    pub miso: Miso,
    /// What the reader flagged (a truncated final block that was dropped).
    pub record_warnings: Vec<String>,
}

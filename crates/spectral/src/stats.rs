//! Statistical reliability of spectral and coherence estimates (issue 6; being written).

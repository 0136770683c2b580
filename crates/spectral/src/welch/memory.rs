//! Allocation that fails as an error, not an abort: sized and probed before anything is
//! reserved, and zeroed the way each buffer's first use needs.

use super::*;

/// `n` zeros for a buffer that is read before it is written (the sums: `+=`).
///
/// `vec!` of zeros takes fresh pages that the kernel maps to its shared zero page until they
/// are written; a buffer read before it is written then takes a second fault per page, which
/// replaces the mapping and interrupts the other cores to flush their TLBs. On a VM those
/// interrupts cost more than the first transforms on both threads. Writing the zeros first
/// (on all threads, and hidden from the optimiser, which would otherwise drop the writes as
/// redundant) maps each page once. Buffers whose first use is a write (the spectra, the
/// matrices) need none of this.
pub(super) fn written_zeros(what: &'static str, n: usize) -> Result<Vec<Complex64>, SpectralError> {
    let mut values: Vec<Complex64> = try_zeroed(what, n)?;
    values
        .par_chunks_mut(1 << 15)
        .for_each(|chunk| chunk.fill(std::hint::black_box(Complex64::new(0.0, 0.0))));
    Ok(values)
}

/// `n` complex zeros for a buffer whose first use is a write (the spectra, the matrices).
///
/// `vec!` of complex zeros writes every value on the calling thread (a memset of megabytes,
/// and every page fault, there); zeroed memory from the allocator is fresh zero pages, which
/// the first writes, on whichever thread makes them, then map.
pub(super) fn fresh_zeros(what: &'static str, n: usize) -> Result<Vec<Complex64>, SpectralError> {
    try_zeroed(what, n)
}

/// `n` zeroed values from the allocator, or [`SpectralError::OutOfMemory`] with the bytes.
pub(super) fn try_zeroed<T: bytemuck::Zeroable>(
    what: &'static str,
    n: usize,
) -> Result<Vec<T>, SpectralError> {
    let bytes = n
        .checked_mul(std::mem::size_of::<T>())
        .ok_or_else(|| overflow(what, &format!("{n} values")))?;
    let mut values =
        bytemuck::try_zeroed_vec(n).map_err(|()| SpectralError::OutOfMemory { what, bytes })?;
    if bytes >= HUGE_PAGES_FROM {
        advise_huge_pages(&mut values);
    }
    Ok(values)
}

/// Buffers of at least this many bytes (the sums and the panel of many channels) ask for
/// huge pages.
const HUGE_PAGES_FROM: usize = 8 << 20;

/// Ask the kernel to back the whole 2 MiB pages inside `values` with transparent huge pages
/// (`madvise(MADV_HUGEPAGE)`, as numpy does for its large arrays), where the kernel allows it
/// on request: one page fault for 2 MiB rather than 512 for 4 KiB pages. The values are
/// unchanged; elsewhere, or where the kernel refuses, nothing happens.
#[cfg(target_os = "linux")]
fn advise_huge_pages<T>(values: &mut [T]) {
    const HUGE: usize = 2 << 20;
    let start = values.as_mut_ptr() as usize;
    let end = start + std::mem::size_of_val(values);
    let (first, last) = (start.next_multiple_of(HUGE), end / HUGE * HUGE);
    if last > first {
        // SAFETY: `first..last` lies within the allocation of `values`, which this function
        // borrows mutably; the advice changes how its pages are backed, not their contents,
        // and its result (refused where huge pages are off) needs no handling.
        unsafe {
            libc::madvise(
                first as *mut libc::c_void,
                last - first,
                libc::MADV_HUGEPAGE,
            );
        }
    }
}

/// Without Linux's transparent huge pages: nothing to ask for.
#[cfg(not(target_os = "linux"))]
fn advise_huge_pages<T>(_values: &mut [T]) {}

/// Room for `additional` more values in `values`, or [`SpectralError::OutOfMemory`].
pub(super) fn try_grow<T>(
    what: &'static str,
    values: &mut Vec<T>,
    additional: usize,
) -> Result<(), SpectralError> {
    values
        .try_reserve(additional)
        .map_err(|_| SpectralError::OutOfMemory {
            what,
            bytes: values
                .len()
                .saturating_add(additional)
                .saturating_mul(std::mem::size_of::<T>()),
        })
}

pub(super) fn overflow(what: &'static str, detail: &str) -> SpectralError {
    SpectralError::SizeOverflow {
        what,
        detail: detail.to_string(),
    }
}

/// Ask the allocator for `bytes` as one block and give it back at once, untouched.
///
/// A size the system cannot provide (more than its memory and swap, under Linux's default
/// overcommit policy) is then refused up front, with its byte count, instead of failing
/// part-way through, or aborting, when the buffers are made. Untouched pages cost nothing, so
/// a size that is granted costs only the two calls. It is a check, not a reservation: the
/// buffers themselves are allocated fallibly too.
pub(super) fn reserve_probe(what: &'static str, bytes: usize) -> Result<(), SpectralError> {
    let mut probe: Vec<u8> = Vec::new();
    probe
        .try_reserve_exact(bytes)
        .map_err(|_| SpectralError::OutOfMemory { what, bytes })
}

/// The bytes a plan and its accumulators need, from the parameters alone, in checked
/// arithmetic (an overflow is [`SpectralError::SizeOverflow`]).
///
/// Plan: the window (`8·nperseg`) and the FFT plan (twiddles, counted as `16·nfft`). Per
/// thread: a segment transform (frame `8·nfft`, FFT scratch counted as `16·nfft`, and for
/// linear detrending `8·nperseg`) and the spectra of a group of segments
/// (`GROUP · bins · 16`). Per accumulator of `p` channels: the totals `bins · p² · 16`
/// (which `finish` turns into the matrices in place), the panel `k · p · bins · 16` (`k`
/// from [`panel_segments`]), the samples a stream holds back, `p · (2·k·step + nperseg) · 8`,
/// and the frequencies, `bins · 8`.
#[derive(Debug, Clone, Copy)]
pub(super) struct Footprint {
    pub(super) nperseg: usize,
    pub(super) step: usize,
    pub(super) nfft: usize,
    pub(super) linear: bool,
}

impl Footprint {
    pub(super) fn new(nperseg: usize, noverlap: usize, nfft: usize, detrend: Detrend) -> Self {
        Footprint {
            nperseg,
            step: nperseg - noverlap,
            nfft,
            linear: detrend == Detrend::Linear,
        }
    }

    pub(super) fn of(settings: &WelchSettings) -> Self {
        Footprint::new(
            settings.nperseg,
            settings.noverlap,
            settings.nfft,
            settings.detrend,
        )
    }

    /// Window and FFT plan.
    pub(super) fn plan(&self) -> Result<usize, SpectralError> {
        product_sum("Welch plan", &[&[self.nperseg, 8], &[self.nfft, 16]])
    }

    /// One segment transform.
    pub(super) fn transform(&self) -> Result<usize, SpectralError> {
        let detrender = if self.linear { self.nperseg } else { 0 };
        product_sum(
            "segment transform",
            &[&[self.nfft, 8], &[self.nfft, 16], &[detrender, 8]],
        )
    }

    /// An accumulator of `channels` channels run on `threads` threads.
    pub(super) fn accumulator(
        &self,
        channels: usize,
        threads: usize,
    ) -> Result<usize, SpectralError> {
        let what = "Welch accumulator";
        let bins = self.nfft / 2 + 1;
        let k = panel_segments(channels);
        let held = k
            .checked_mul(2 * self.step)
            .and_then(|t| t.checked_add(self.nperseg))
            .ok_or_else(|| overflow(what, &format!("{k} segments per panel")))?;
        let per_thread = self
            .transform()?
            .checked_add(product_sum(what, &[&[GROUP, bins, 16]])?)
            .ok_or_else(|| overflow(what, "group spectra"))?;
        let transforms = threads
            .checked_mul(per_thread)
            .ok_or_else(|| overflow(what, &format!("{threads} threads")))?;
        let terms = product_sum(
            what,
            &[
                &[bins, channels, channels, 16],
                &[k, channels, bins, 16],
                &[channels, held, 8],
                &[bins, 8],
            ],
        )?;
        terms
            .checked_add(transforms)
            .ok_or_else(|| overflow(what, "total bytes"))
    }
}

/// `Σ_terms Π_factors`, or [`SpectralError::SizeOverflow`].
pub(super) fn product_sum(what: &'static str, terms: &[&[usize]]) -> Result<usize, SpectralError> {
    terms.iter().try_fold(0usize, |total, factors| {
        factors
            .iter()
            .try_fold(1usize, |product, &factor| product.checked_mul(factor))
            .and_then(|bytes| total.checked_add(bytes))
            .ok_or_else(|| overflow(what, &format!("{factors:?}")))
    })
}

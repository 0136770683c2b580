//! v7.3 MAT files: HDF5 behind a 512-byte user block. The structure is parsed by
//! `hdf5-pure`; this module takes from it where each variable's values are.

use super::zlib::Input;
use super::{scalar_text, Chunks, Cut, Num, Scan, Storage, Var, MAX_CHUNK_BYTES};
use crate::error::{ErrorKind, Position, ReadError, Result};
use hdf5_pure::{Datatype, DatatypeByteOrder, Layout};
use std::collections::HashMap;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;
use std::sync::{Arc, Mutex, PoisonError};

/// A MATLAB class that gives channels.
fn numeric_class(class: &str) -> Option<Num> {
    Some(match class {
        "double" => Num::F64,
        "single" => Num::F32,
        "int8" => Num::I8,
        "uint8" => Num::U8,
        "int16" => Num::I16,
        "uint16" => Num::U16,
        "int32" => Num::I32,
        "uint32" => Num::U32,
        "int64" => Num::I64,
        "uint64" => Num::U64,
        _ => return None,
    })
}

/// The stored numeric type and byte order, for the types read.
fn stored_num(dt: &Datatype) -> Option<(Num, bool)> {
    let (num, order) = match dt {
        Datatype::FloatingPoint {
            size, byte_order, ..
        } => (
            match size {
                4 => Num::F32,
                8 => Num::F64,
                _ => return None,
            },
            byte_order,
        ),
        Datatype::FixedPoint {
            size,
            byte_order,
            layout,
        } => (
            match (size, layout.signed) {
                (1, true) => Num::I8,
                (1, false) => Num::U8,
                (2, true) => Num::I16,
                (2, false) => Num::U16,
                (4, true) => Num::I32,
                (4, false) => Num::U32,
                (8, true) => Num::I64,
                (8, false) => Num::U64,
                _ => return None,
            },
            byte_order,
        ),
        _ => return None,
    };
    match order {
        DatatypeByteOrder::LittleEndian => Some((num, false)),
        DatatypeByteOrder::BigEndian => Some((num, true)),
        DatatypeByteOrder::Vax => None,
    }
}

/// Scan the root group of a v7.3 file.
pub(super) fn scan(input: &mut Input) -> Result<Scan> {
    let path = input.path().to_path_buf();
    let len = input.len;
    // The parser wants a handle it owns for as long as it reads: it borrows the input's for
    // the scan, which gives it back (the values are read later through the same handle).
    let placeholder: crate::binary::Input = Box::new(std::io::Cursor::new(Vec::new()));
    let shared = Shared(Arc::new(Mutex::new(std::mem::replace(
        input.handle(),
        BufReader::new(placeholder),
    ))));
    let scanned = catch_unwind(AssertUnwindSafe(|| scan_inner(&path, len, shared.clone())));
    let handle = Arc::try_unwrap(shared.0)
        .ok()
        .map(|lock| lock.into_inner().unwrap_or_else(PoisonError::into_inner));
    match (scanned, handle) {
        (Ok(result), Some(handle)) => {
            *input.handle() = handle;
            result
        }
        _ => Err(ReadError::corrupt(
            &path,
            0,
            "the HDF5 structure could not be parsed (the HDF5 parser failed)",
        )),
    }
}

/// The input's handle, lent to the HDF5 parser for the scan.
#[derive(Clone)]
struct Shared(Arc<Mutex<BufReader<crate::binary::Input>>>);

impl Shared {
    fn lock(&self) -> std::sync::MutexGuard<'_, BufReader<crate::binary::Input>> {
        self.0.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

impl Read for Shared {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        self.lock().read(buf)
    }
}

impl Seek for Shared {
    fn seek(&mut self, to: SeekFrom) -> std::io::Result<u64> {
        self.lock().seek(to)
    }
}

fn scan_inner(path: &Path, len: u64, handle: Shared) -> Result<Scan> {
    let h5err =
        |what: &str, e: hdf5_pure::Error| ReadError::corrupt(path, 0, format!("HDF5 {what}: {e}"));
    let source = hdf5_pure::ReadSeekSource::new(handle)
        .map_err(|e| ReadError::corrupt(path, 0, format!("HDF5: {e}")))?;
    let h5 = hdf5_pure::File::from_source(source).map_err(|e| h5err("superblock", e))?;
    let root = h5.root();
    let mut vars = Vec::new();
    let mut metadata = Vec::new();
    let mut cut: Option<Cut> = None;
    let names = root.datasets().map_err(|e| h5err("root group", e))?;
    for name in names {
        let ds = root
            .dataset(&name)
            .map_err(|e| h5err(&format!("dataset '{name}'"), e))?;
        let err = |e| h5err(&format!("dataset '{name}'"), e);
        let attrs = ds.attrs().map_err(err)?;
        let class = attrs
            .get("MATLAB_class")
            .and_then(|a| a.as_str())
            .map(str::to_string);
        let Some(class) = class else {
            metadata.push(("skipped".into(), format!("{name} (no MATLAB_class)")));
            continue;
        };
        let Some(class_num) = numeric_class(&class) else {
            metadata.push(("skipped".into(), format!("{name} ({class})")));
            continue;
        };
        if attrs.contains_key("MATLAB_empty") {
            metadata.push(("skipped".into(), format!("{name} (empty {class})")));
            continue;
        }
        let dt = ds.datatype().map_err(err)?;
        let Some((num, big)) = stored_num(&dt) else {
            let what = if matches!(dt, Datatype::Compound { .. }) {
                format!("complex {class}")
            } else {
                format!("{class} of an unread HDF5 type")
            };
            metadata.push(("skipped".into(), format!("{name} ({what})")));
            continue;
        };
        let shape = ds.shape().map_err(err)?;
        // MATLAB's (rows, cols) are HDF5's (cols, rows); a 1-D dataset is a column.
        let (d0, d1) = match shape[..] {
            [n] => (1, n),
            [a, b] => (a, b),
            _ => {
                metadata.push((
                    "skipped".into(),
                    format!("{name} ({}-D {class})", shape.len()),
                ));
                continue;
            }
        };
        let (rows, cols) = (d1, d0);
        let bad = |what: String| ReadError::corrupt(path, 0, format!("dataset '{name}': {what}"));
        let count = rows
            .checked_mul(cols)
            .ok_or_else(|| bad(format!("{rows}×{cols} values overflow")))?;
        if count == 0 {
            metadata.push(("skipped".into(), format!("{name} (empty {class})")));
            continue;
        }
        let size = num.size() as u64;
        let bytes = count
            .checked_mul(size)
            .ok_or_else(|| bad("its size overflows".into()))?;
        if count == 1 {
            let raw = ds.read_raw().map_err(err)?;
            if raw.len() != size as usize {
                return Err(bad(format!("a scalar of {} bytes", raw.len())));
            }
            metadata.push((name.clone(), scalar_text(num.decode(&raw, big))));
            continue;
        }
        let mut var = Var {
            name: name.clone(),
            rows,
            cols,
            num,
            class: class_num,
            big_endian: big,
            storage: Storage::Memory(Vec::new()),
        };
        let mut complete = None;
        match ds.layout().map_err(err)? {
            Layout::Compact { .. } => {
                let raw = ds.read_raw().map_err(err)?;
                if raw.len() as u64 != bytes {
                    return Err(bad(format!("holds {} bytes, not {bytes}", raw.len())));
                }
                var.storage = Storage::Memory(raw);
            }
            Layout::Contiguous {
                address: Some(address),
                size: stored,
            } => {
                if stored != bytes {
                    return Err(ReadError::corrupt(
                        path,
                        address,
                        format!("dataset '{name}' stores {stored} bytes, but {rows}×{cols} values of {} take {bytes}", num.name()),
                    ));
                }
                if address.checked_add(bytes).is_none_or(|end| end > len) {
                    complete = Some(var.complete_samples(len.saturating_sub(address) / size));
                }
                var.storage = Storage::Flat { offset: address };
            }
            Layout::Contiguous { address: None, .. } => {
                return Err(ReadError::new(
                    path,
                    Position::File,
                    ErrorKind::Unsupported(format!("dataset '{name}' has no storage allocated")),
                ))
            }
            Layout::Chunked { chunk_shape, .. } => {
                let dims = match chunk_shape[..] {
                    [c] if shape.len() == 1 => [1, c],
                    [a, b] if shape.len() == 2 => [a, b],
                    _ => return Err(bad(format!("chunk shape {chunk_shape:?}"))),
                };
                if dims[0] == 0 || dims[1] == 0 {
                    return Err(bad(format!("chunk shape {chunk_shape:?}")));
                }
                let chunk_bytes = dims[0]
                    .checked_mul(dims[1])
                    .and_then(|n| n.checked_mul(size))
                    .filter(|&n| n <= MAX_CHUNK_BYTES)
                    .ok_or_else(|| {
                        ReadError::new(
                            path,
                            Position::File,
                            ErrorKind::Unsupported(format!(
                                "dataset '{name}': chunks of {chunk_shape:?} values (at most {MAX_CHUNK_BYTES} bytes are read)"
                            )),
                        )
                    })?;
                let filters: Vec<u16> = ds.filter_pipeline().iter().map(|f| f.id).collect();
                if let Some(other) = filters.iter().find(|&&id| id != 1 && id != 2) {
                    return Err(ReadError::new(
                        path,
                        Position::File,
                        ErrorKind::Unsupported(format!(
                            "dataset '{name}': HDF5 filter {other} (deflate and shuffle are read)"
                        )),
                    ));
                }
                let max_stored = chunk_bytes.saturating_mul(2).saturating_add(4096);
                let mut map = HashMap::new();
                for chunk in ds.chunks().map_err(err)? {
                    let origin = match chunk.offset[..] {
                        [o] if shape.len() == 1 => (0, o),
                        [a, b] if shape.len() == 2 => (a, b),
                        _ => return Err(bad(format!("a chunk at {:?}", chunk.offset))),
                    };
                    if origin.0 % dims[0] != 0
                        || origin.1 % dims[1] != 0
                        || origin.0 >= d0
                        || origin.1 >= d1
                    {
                        return Err(ReadError::corrupt(
                            path,
                            chunk.address,
                            format!(
                                "dataset '{name}': a chunk at {:?} is off the chunk grid",
                                chunk.offset
                            ),
                        ));
                    }
                    if chunk.storage_size > max_stored {
                        return Err(ReadError::corrupt(
                            path,
                            chunk.address,
                            format!(
                                "dataset '{name}': a chunk claims {} stored bytes for {chunk_bytes} bytes of values",
                                chunk.storage_size
                            ),
                        ));
                    }
                    if chunk
                        .address
                        .checked_add(chunk.storage_size)
                        .is_none_or(|e| e > len)
                    {
                        // Samples before this chunk along the sample axis are complete.
                        let first = if var.by_columns() { origin.1 } else { origin.0 };
                        complete = Some(complete.map_or(first, |c: u64| c.min(first)));
                    }
                    map.insert(
                        origin,
                        (chunk.address, chunk.storage_size, chunk.filter_mask),
                    );
                }
                var.storage = Storage::Chunked(Box::new(Chunks {
                    dims,
                    map,
                    filters,
                    bytes: chunk_bytes as usize,
                }));
            }
            _ => {
                return Err(ReadError::new(
                    path,
                    Position::File,
                    ErrorKind::Unsupported(format!(
                        "dataset '{name}' has a virtual or unknown layout"
                    )),
                ))
            }
        }
        vars.push(var);
        if let Some(c) = complete {
            if cut.as_ref().is_none_or(|cut| c < cut.complete) {
                cut = Some(Cut {
                    complete: c,
                    var: Some(vars.len() - 1),
                    what: format!("the data of '{name}'"),
                });
            }
        }
    }
    if let Ok(groups) = root.groups() {
        for g in groups.iter().filter(|g| !g.starts_with('#')) {
            let class = root
                .group(g)
                .ok()
                .and_then(|grp| grp.attrs().ok())
                .and_then(|a| {
                    a.get("MATLAB_class")
                        .and_then(|v| v.as_str())
                        .map(str::to_string)
                })
                .unwrap_or_else(|| "group".into());
            metadata.push(("skipped".into(), format!("{g} ({class})")));
        }
    }
    Ok(Scan {
        vars,
        metadata,
        cut,
    })
}

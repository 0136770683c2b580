//! Level-5 MAT files: the data elements after the 128-byte header.

use super::zlib::{Input, ZStream};
use super::{scalar_text, Cut, Num, Scan, Storage, Var};
use crate::error::{ReadError, Result};

const MI_MATRIX: u32 = 14;
const MI_COMPRESSED: u32 = 15;

/// Longest variable name read (MATLAB allows 63 characters).
const MAX_NAME: u64 = 4096;
/// Most dimensions read.
const MAX_DIMS: u64 = 64;

/// The element type of a numeric data element.
fn mi_num(t: u32) -> Option<Num> {
    Some(match t {
        1 => Num::I8,
        2 => Num::U8,
        3 => Num::I16,
        4 => Num::U16,
        5 => Num::I32,
        6 => Num::U32,
        7 => Num::F32,
        9 => Num::F64,
        12 => Num::I64,
        13 => Num::U64,
        _ => return None,
    })
}

/// The numeric type of an array class.
fn class_num(class: u8) -> Option<Num> {
    Some(match class {
        6 => Num::F64,
        7 => Num::F32,
        8 => Num::I8,
        9 => Num::U8,
        10 => Num::I16,
        11 => Num::U16,
        12 => Num::I32,
        13 => Num::U32,
        14 => Num::I64,
        15 => Num::U64,
        _ => return None,
    })
}

fn class_name(class: u8) -> &'static str {
    match class {
        1 => "cell",
        2 => "struct",
        3 => "object",
        4 => "char",
        5 => "sparse",
        6 => "double",
        7 => "single",
        8 => "int8",
        9 => "uint8",
        10 => "int16",
        11 => "uint16",
        12 => "int32",
        13 => "uint32",
        14 => "int64",
        15 => "uint64",
        16 => "function",
        17 => "opaque",
        _ => "unknown class",
    }
}

/// Bytes of an element's content: the file in place, or an inflating stream.
enum Src<'a> {
    File { pos: u64, end: u64 },
    Zlib(&'a mut ZStream),
}

/// Why a header could not be read.
enum Short {
    /// The bytes ran out (the file or the stream ended).
    End,
    /// A read error or a contradiction (already positioned).
    Err(ReadError),
    /// A contradiction, positioned by the caller.
    Bad(String),
}

impl From<ReadError> for Short {
    fn from(e: ReadError) -> Self {
        Short::Err(e)
    }
}

/// Reads a `miMATRIX` element's content, counting the bytes it consumed.
struct Parser<'a, 'b> {
    input: &'b mut Input,
    src: Src<'a>,
    big: bool,
    /// Bytes consumed from the content's start.
    used: u64,
}

/// A data element's tag.
struct Tag {
    mtype: u32,
    nbytes: u64,
    /// The data of a small element (in the tag).
    small: Option<[u8; 4]>,
}

/// What a `miMATRIX` header tells.
struct Header {
    class: u8,
    flags: u32,
    dims: Vec<u64>,
    name: String,
    /// For a real numeric 2-D array: its real part's tag, and where its data starts (from
    /// the content's start).
    real: Option<(Tag, u64)>,
}

impl Parser<'_, '_> {
    fn bytes(&mut self, buf: &mut [u8]) -> std::result::Result<(), Short> {
        let got = match &mut self.src {
            Src::File { pos, end } => {
                let n = (*end - *pos).min(buf.len() as u64) as usize;
                self.input.read_at(*pos, &mut buf[..n])?;
                *pos += n as u64;
                n
            }
            Src::Zlib(z) => z.take(self.input, buf)?,
        };
        self.used += got as u64;
        if got < buf.len() {
            return Err(Short::End);
        }
        Ok(())
    }

    fn skip(&mut self, n: u64) -> std::result::Result<(), Short> {
        let mut rest = n;
        let mut sink = [0u8; 8];
        while rest > 0 {
            let k = rest.min(8) as usize;
            self.bytes(&mut sink[..k])?;
            rest -= k as u64;
        }
        Ok(())
    }

    fn u32(&self, b: &[u8]) -> u32 {
        let a = [b[0], b[1], b[2], b[3]];
        if self.big {
            u32::from_be_bytes(a)
        } else {
            u32::from_le_bytes(a)
        }
    }

    fn tag(&mut self) -> std::result::Result<Tag, Short> {
        let mut b = [0u8; 8];
        self.bytes(&mut b)?;
        let w0 = self.u32(&b[0..4]);
        let w1 = self.u32(&b[4..8]);
        if w0 >> 16 != 0 {
            let nbytes = u64::from(w0 >> 16);
            if nbytes > 4 {
                return Err(Short::Bad(format!(
                    "a small data element claims {nbytes} bytes (at most 4 fit)"
                )));
            }
            Ok(Tag {
                mtype: w0 & 0xffff,
                nbytes,
                small: Some([b[4], b[5], b[6], b[7]]),
            })
        } else {
            Ok(Tag {
                mtype: w0,
                nbytes: u64::from(w1),
                small: None,
            })
        }
    }

    /// Read a (non-small) element's data of `n` bytes (bounded by the caller) and its
    /// padding.
    fn data(&mut self, tag: &Tag, limit: u64, what: &str) -> std::result::Result<Vec<u8>, Short> {
        if let Some(small) = tag.small {
            return Ok(small[..tag.nbytes as usize].to_vec());
        }
        if tag.nbytes > limit {
            return Err(Short::Bad(format!(
                "the {what} claims {} bytes (at most {limit} are read)",
                tag.nbytes
            )));
        }
        let mut v = vec![0u8; tag.nbytes as usize];
        self.bytes(&mut v)?;
        self.skip(pad8(tag.nbytes) - tag.nbytes)?;
        Ok(v)
    }

    fn header(&mut self) -> std::result::Result<Header, Short> {
        let flags_tag = self.tag()?;
        if flags_tag.mtype != 6 || flags_tag.nbytes != 8 {
            return Err(Short::Bad(format!(
                "array flags are of type {} and {} bytes, not miUINT32 and 8",
                flags_tag.mtype, flags_tag.nbytes
            )));
        }
        let flags_bytes = self.data(&flags_tag, 8, "array flags")?;
        let flags = self.u32(&flags_bytes[0..4]);
        let class = (flags & 0xff) as u8;
        let dims_tag = self.tag()?;
        if dims_tag.mtype != 5 || dims_tag.nbytes % 4 != 0 {
            return Err(Short::Bad(format!(
                "the dimensions are of type {} and {} bytes, not miINT32",
                dims_tag.mtype, dims_tag.nbytes
            )));
        }
        let dims_bytes = self.data(&dims_tag, MAX_DIMS * 4, "dimensions")?;
        let mut dims = Vec::new();
        for d in dims_bytes.chunks_exact(4) {
            let d = self.u32(d) as i32;
            if d < 0 {
                return Err(Short::Bad(format!("a dimension is negative ({d})")));
            }
            dims.push(d as u64);
        }
        if dims.len() < 2 {
            return Err(Short::Bad(format!(
                "{} dimensions (at least 2)",
                dims.len()
            )));
        }
        let name_tag = self.tag()?;
        if !matches!(name_tag.mtype, 1 | 2 | 16) {
            return Err(Short::Bad(format!(
                "the array name is of type {}, not miINT8",
                name_tag.mtype
            )));
        }
        let name =
            String::from_utf8_lossy(&self.data(&name_tag, MAX_NAME, "array name")?).into_owned();
        let numeric = class_num(class).is_some()
            && flags & 0x0800 == 0
            && flags & 0x0200 == 0
            && dims.len() == 2;
        let real = if numeric {
            let tag = self.tag()?;
            let at = self.used;
            Some((tag, at))
        } else {
            None
        };
        Ok(Header {
            class,
            flags,
            dims,
            name,
            real,
        })
    }
}

fn pad8(n: u64) -> u64 {
    n.div_ceil(8) * 8
}

/// What a variable is, for the `skipped` metadata.
fn describe(h: &Header) -> String {
    let class = class_name(h.class);
    if h.flags & 0x0800 != 0 {
        format!("complex {class}")
    } else if h.flags & 0x0200 != 0 {
        "logical".into()
    } else if h.dims.len() > 2 && class_num(h.class).is_some() {
        format!("{}-D {class}", h.dims.len())
    } else {
        class.into()
    }
}

/// Scan the data elements of a level-5 file.
pub(super) fn scan(input: &mut Input, big: bool) -> Result<Scan> {
    let path = input.path().to_path_buf();
    let len = input.len;
    let mut vars = Vec::new();
    let mut metadata = Vec::new();
    let mut pos: u64 = 128;
    let mut cut = None;
    while pos < len {
        let cut_here = |what: String, vars: &Vec<Var>| Cut {
            complete: 0,
            var: None,
            what: format!(
                "{what} ({} channel variables before it are whole)",
                vars.len()
            ),
        };
        if len - pos < 8 {
            cut = Some(cut_here(
                format!("the tag of the element at byte {pos}"),
                &vars,
            ));
            break;
        }
        let mut tag = [0u8; 8];
        input.read_at(pos, &mut tag)?;
        let word = |b: &[u8]| {
            let a = [b[0], b[1], b[2], b[3]];
            if big {
                u32::from_be_bytes(a)
            } else {
                u32::from_le_bytes(a)
            }
        };
        let (mtype, nbytes) = (word(&tag[0..4]), u64::from(word(&tag[4..8])));
        let content = pos + 8;
        let end = content + nbytes;
        if mtype != MI_MATRIX && mtype != MI_COMPRESSED {
            return Err(ReadError::corrupt(
                &path,
                pos,
                format!("a top-level element of type {mtype} (only miMATRIX and miCOMPRESSED are variables)"),
            ));
        }
        let past_end = end > len;
        let compressed = mtype == MI_COMPRESSED;
        let mut stream = compressed.then(|| ZStream::new(content, end.min(len)));
        // A compressed element holds one miMATRIX: its tag comes first.
        let mut inner_end = nbytes;
        if let Some(z) = stream.as_mut() {
            let mut t = [0u8; 8];
            let got = z.take(input, &mut t)?;
            if got < 8 {
                if past_end && !z.ended() {
                    cut = Some(cut_here(
                        format!("the compressed element at byte {pos}"),
                        &vars,
                    ));
                    break;
                }
                return Err(ReadError::corrupt(
                    &path,
                    pos,
                    "the compressed element's stream ends inside its first tag",
                ));
            }
            if word(&t[0..4]) != MI_MATRIX {
                return Err(ReadError::corrupt(
                    &path,
                    pos,
                    format!(
                        "the compressed element holds an element of type {}, not miMATRIX",
                        word(&t[0..4])
                    ),
                ));
            }
            inner_end = u64::from(word(&t[4..8]));
        }
        let src = match stream.as_mut() {
            Some(z) => Src::Zlib(z),
            None => Src::File {
                pos: content,
                end: end.min(len),
            },
        };
        let mut parser = Parser {
            input,
            src,
            big,
            used: 0,
        };
        let header = match parser.header() {
            Ok(h) => h,
            Err(Short::Err(e)) => return Err(e),
            Err(Short::Bad(what)) => {
                return Err(ReadError::corrupt(
                    &path,
                    pos,
                    format!("the variable at byte {pos}: {what}"),
                ))
            }
            Err(Short::End) => {
                let ended = matches!(&parser.src, Src::Zlib(z) if z.ended());
                if past_end && !ended {
                    cut = Some(cut_here(
                        format!("the header of the variable at byte {pos}"),
                        &vars,
                    ));
                    break;
                }
                return Err(ReadError::corrupt(
                    &path,
                    pos,
                    format!("the variable at byte {pos} ends inside its header"),
                ));
            }
        };
        let name = header.name.clone();
        let Some((real, at)) = header.real.as_ref().map(|(t, a)| (t, *a)) else {
            if !name.is_empty() {
                metadata.push(("skipped".into(), format!("{name} ({})", describe(&header))));
            }
            if past_end {
                cut = Some(cut_here(
                    format!("the variable '{name}' at byte {pos}"),
                    &vars,
                ));
                break;
            }
            pos = end;
            continue;
        };
        let class = class_num(header.class).expect("numeric class");
        let bad =
            |what: String| ReadError::corrupt(&path, pos, format!("variable '{name}': {what}"));
        let num = mi_num(real.mtype).ok_or_else(|| {
            bad(format!(
                "the real part has the non-numeric type {}",
                real.mtype
            ))
        })?;
        let (rows, cols) = (header.dims[0], header.dims[1]);
        let count = rows
            .checked_mul(cols)
            .ok_or_else(|| bad(format!("{rows}×{cols} values overflow")))?;
        let size = num.size() as u64;
        if real.nbytes % size != 0 || real.nbytes / size != count {
            return Err(bad(format!(
                "the real part holds {} bytes of {}, but {rows}×{cols} values take {}",
                real.nbytes,
                num.name(),
                count.saturating_mul(size)
            )));
        }
        // The parts end with the (padded) real part; nothing else follows a real array.
        let parts_end = if real.small.is_some() {
            at
        } else {
            at + pad8(real.nbytes)
        };
        if parts_end > inner_end || (past_end && parts_end != inner_end) {
            let what = if compressed { "compressed " } else { "" };
            return Err(bad(format!(
                "its {what}element claims {inner_end} bytes but its parts take {parts_end}{}",
                if past_end {
                    format!(", and it runs past the end of the file ({len} bytes)")
                } else {
                    String::new()
                }
            )));
        }
        if count == 0 {
            metadata.push((
                "skipped".into(),
                format!("{name} (empty {})", class_name(header.class)),
            ));
            pos = end;
            continue;
        }
        let storage = if let Some(small) = real.small {
            Storage::Memory(small[..real.nbytes as usize].to_vec())
        } else if let Some(mut z) = stream.take() {
            // The decompressed offset of the data, counted from the stream's start.
            let data = 8 + at;
            if count == 1 {
                let mut b = [0u8; 8];
                let got = z.take(input, &mut b[..size as usize])?;
                if got < size as usize {
                    if past_end {
                        cut = Some(cut_here(
                            format!("the variable '{name}' at byte {pos}"),
                            &vars,
                        ));
                        break;
                    }
                    return Err(bad("its zlib stream ends inside the value".into()));
                }
                Storage::Memory(b[..size as usize].to_vec())
            } else {
                if past_end {
                    // Inflate to the cut to count the values it holds.
                    let got = z.skip(input, real.nbytes)?;
                    if z.ended() {
                        return Err(bad(format!(
                            "its compressed element claims {nbytes} bytes, past the end of the file ({len} bytes), but its zlib stream ends at byte {}",
                            z.file_pos()
                        )));
                    }
                    let complete = var_complete(rows, cols, got / size);
                    vars.push(make_var(
                        name.clone(),
                        rows,
                        cols,
                        num,
                        class,
                        big,
                        Storage::Zlib {
                            start: content,
                            end: len,
                            data,
                        },
                    ));
                    cut = Some(Cut {
                        complete,
                        var: Some(vars.len() - 1),
                        what: format!("the compressed variable '{name}'"),
                    });
                    break;
                }
                Storage::Zlib {
                    start: content,
                    end,
                    data,
                }
            }
        } else {
            let offset = content + at;
            if count == 1 {
                let mut b = vec![0u8; size as usize];
                if offset + size > len {
                    cut = Some(cut_here(
                        format!("the variable '{name}' at byte {pos}"),
                        &vars,
                    ));
                    break;
                }
                input.read_at(offset, &mut b)?;
                Storage::Memory(b)
            } else {
                if past_end {
                    let stored = len.saturating_sub(offset) / size;
                    let complete = var_complete(rows, cols, stored);
                    vars.push(make_var(
                        name.clone(),
                        rows,
                        cols,
                        num,
                        class,
                        big,
                        Storage::Flat { offset },
                    ));
                    cut = Some(Cut {
                        complete,
                        var: Some(vars.len() - 1),
                        what: format!("the variable '{name}'"),
                    });
                    break;
                }
                Storage::Flat { offset }
            }
        };
        if name.is_empty() {
            // MATLAB's subsystem data (objects' internals): no variable.
        } else if count == 1 {
            let Storage::Memory(b) = &storage else {
                unreachable!("scalars are read")
            };
            metadata.push((name, scalar_text(num.decode(b, big))));
        } else {
            vars.push(make_var(name, rows, cols, num, class, big, storage));
        }
        if past_end {
            cut = Some(cut_here(format!("the element at byte {pos}"), &vars));
            break;
        }
        pos = end;
    }
    Ok(Scan {
        vars,
        metadata,
        cut,
    })
}

fn make_var(
    name: String,
    rows: u64,
    cols: u64,
    num: Num,
    class: Num,
    big_endian: bool,
    storage: Storage,
) -> Var {
    Var {
        name,
        rows,
        cols,
        num,
        class,
        big_endian,
        storage,
    }
}

/// Complete samples of a rows×cols variable with `values` values stored.
fn var_complete(rows: u64, cols: u64, values: u64) -> u64 {
    make_var(
        String::new(),
        rows,
        cols,
        Num::U8,
        Num::U8,
        false,
        Storage::Memory(Vec::new()),
    )
    .complete_samples(values)
}

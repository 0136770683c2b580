//! The walk over the segments at open (lead-ins and metadata, seeking over the raw data)
//! and the decoding of raw values.

use super::*;

/// A segment's lead-in: the table of contents, and the offsets (from the end of the lead-in)
/// of the next segment and of the raw data.
pub(super) struct LeadIn {
    toc: u32,
    next: u64,
    raw: u64,
}

/// The state of the walk over the segments at `open`.
pub(super) struct Walk<'a> {
    pub(super) path: &'a Path,
    pub(super) len: u64,
    pub(super) objects: Vec<Object>,
    pub(super) by_path: HashMap<String, usize>,
    /// The object list: objects and their index in the current segment (`None`: no data).
    pub(super) list: Vec<(usize, Option<Index>)>,
    pub(super) segments: Vec<Segment>,
    pub(super) previous: Option<Arc<Layout>>,
}

impl Walk<'_> {
    pub(super) fn read_at(
        &self,
        file: &mut BufReader<Input>,
        at: u64,
        buf: &mut [u8],
    ) -> Result<()> {
        file.seek(SeekFrom::Start(at))
            .and_then(|_| file.read_exact(buf))
            .map_err(|e| ReadError::io(self.path, Some(at), e))
    }

    /// Walk every segment; `Some(cut)` where the file ends inside one.
    pub(super) fn run(&mut self, file: &mut BufReader<Input>) -> Result<Option<Cut>> {
        let path = self.path;
        let mut pos = 0u64;
        let mut first = true;
        while pos < self.len {
            let LeadIn { toc, next, raw } = match self.lead_in(file, pos, first)? {
                Some(lead_in) => lead_in,
                None => return Ok(Some(self.cut(pos, "lead-in"))),
            };
            let meta_start = pos + LEAD_IN;
            let interrupted = next == u64::MAX;
            if !interrupted && raw > next {
                return Err(ReadError::corrupt(
                    path,
                    pos + 20,
                    format!(
                        "the raw data offset ({raw}) points past the segment's end \
                         (next segment offset {next})"
                    ),
                ));
            }
            let declared_end = meta_start.checked_add(next).filter(|_| !interrupted);
            let incomplete = declared_end.is_none_or(|end| end > self.len);
            let end = if incomplete {
                self.len
            } else {
                meta_start + next
            };
            let data = match meta_start.checked_add(raw) {
                Some(d) if d <= end => d,
                _ => return Ok(Some(self.cut(meta_start, "metadata"))),
            };

            if toc & TOC_META_DATA != 0 {
                let mut bytes = vec![0u8; (data - meta_start) as usize];
                self.read_at(file, meta_start, &mut bytes)?;
                self.metadata(&bytes, meta_start, toc)?;
            } else if first {
                return Err(ReadError::corrupt(
                    path,
                    pos + 4,
                    "the first segment has no metadata (kTocMetaData is not set)",
                ));
            }

            let layout = self.layout(pos, toc)?;
            let bytes = end - data;
            let chunks = self.raw_chunks(toc, &layout, data, bytes, incomplete)?;
            for entry in &layout.entries {
                let object = &mut self.objects[entry.object];
                object.total = entry
                    .count
                    .checked_mul(chunks)
                    .and_then(|n| n.checked_add(object.total))
                    .ok_or_else(|| ReadError::corrupt(path, pos, "sample count overflows"))?;
            }
            let layout = match &self.previous {
                Some(p) if **p == layout => Arc::clone(p),
                _ => Arc::new(layout),
            };
            self.previous = Some(Arc::clone(&layout));
            if chunks > 0 {
                self.segments.push(Segment {
                    data,
                    chunks,
                    layout: Arc::clone(&layout),
                });
            }
            if incomplete {
                return Ok(Some(Cut {
                    byte: data + chunks * layout.chunk_bytes,
                    object: layout.entries.first().map(|e| e.object),
                    what: "raw data",
                }));
            }
            pos = end;
            first = false;
        }
        Ok(None)
    }

    /// The lead-in of the segment at `pos` (the first segment when `first`): its table of
    /// contents and the offsets of the next segment and of the raw data, after the magic,
    /// the version and the DAQmx flag are checked; `None` when the file ends inside it.
    fn lead_in(
        &self,
        file: &mut BufReader<Input>,
        pos: u64,
        first: bool,
    ) -> Result<Option<LeadIn>> {
        let path = self.path;
        let remaining = self.len - pos;
        let mut lead = [0u8; LEAD_IN as usize];
        let have = remaining.min(LEAD_IN) as usize;
        self.read_at(file, pos, &mut lead[..have])?;
        if lead[..have.min(4)] != b"TDSm"[..have.min(4)] {
            if first {
                return Err(ReadError::new(
                    path,
                    Position::byte(0),
                    ErrorKind::BadMagic {
                        format: "TDMS",
                        expected: "\"TDSm\"".into(),
                    },
                ));
            }
            return Err(ReadError::corrupt(
                path,
                pos,
                "the next segment does not start with \"TDSm\"",
            ));
        }
        if have < LEAD_IN as usize {
            return Ok(None);
        }
        let toc = u32::from_le_bytes([lead[4], lead[5], lead[6], lead[7]]);
        let big = toc & TOC_BIG_ENDIAN != 0;
        let word = |a: usize, b: usize| {
            let mut v = 0u64;
            for k in a..b {
                let byte = if big { lead[k] } else { lead[a + b - 1 - k] };
                v = v << 8 | u64::from(byte);
            }
            v
        };
        let (version, next, raw) = (word(8, 12), word(12, 20), word(20, 28));
        if toc & TOC_DAQMX != 0 {
            return Err(ReadError::new(
                path,
                Position::byte(pos + 4),
                ErrorKind::Unsupported(DAQMX_MESSAGE.into()),
            ));
        }
        if version != 4712 && version != 4713 {
            return Err(ReadError::new(
                path,
                Position::byte(pos + 8),
                ErrorKind::Unsupported(format!(
                    "TDMS version {version} (this reader knows 4712 and 4713)"
                )),
            ));
        }
        Ok(Some(LeadIn { toc, next, raw }))
    }

    /// The whole chunks in the `bytes` bytes of raw data at `data` of a segment with `layout`
    /// (none without raw data); in a complete segment they must fill the bytes exactly.
    fn raw_chunks(
        &self,
        toc: u32,
        layout: &Layout,
        data: u64,
        bytes: u64,
        incomplete: bool,
    ) -> Result<u64> {
        let path = self.path;
        Ok(match bytes.checked_div(layout.chunk_bytes) {
            _ if toc & TOC_RAW_DATA == 0 => 0,
            None if bytes != 0 && !incomplete => {
                return Err(ReadError::corrupt(
                    path,
                    data,
                    format!("{bytes} bytes of raw data, but the segment's channels hold none"),
                ));
            }
            None => 0,
            Some(chunks) if !incomplete && chunks * layout.chunk_bytes != bytes => {
                return Err(ReadError::corrupt(
                    path,
                    data,
                    format!(
                        "{bytes} bytes of raw data are not a whole number of {}-byte chunks",
                        layout.chunk_bytes
                    ),
                ));
            }
            Some(chunks) => chunks,
        })
    }

    pub(super) fn cut(&self, byte: u64, what: &'static str) -> Cut {
        Cut {
            byte,
            object: None,
            what,
        }
    }

    /// Read one segment's metadata into the objects and the object list.
    pub(super) fn metadata(&mut self, bytes: &[u8], base: u64, toc: u32) -> Result<()> {
        let path = self.path;
        let mut m = Meta {
            path,
            bytes,
            at: 0,
            base,
            big_endian: toc & TOC_BIG_ENDIAN != 0,
        };
        if toc & TOC_NEW_OBJ_LIST != 0 {
            self.list.clear();
        }
        let mut in_list: HashMap<usize, usize> = self
            .list
            .iter()
            .enumerate()
            .map(|(k, &(o, _))| (o, k))
            .collect();
        let count = m.u32("the object count")?;
        for _ in 0..count {
            let at = m.offset();
            let name = m.string("an object path")?;
            let object = match self.by_path.get(&name) {
                Some(&k) => k,
                None => {
                    let kind = parse_path(&name).ok_or_else(|| {
                        ReadError::corrupt(path, at, format!("'{name}' is not a TDMS object path"))
                    })?;
                    self.objects.push(Object {
                        path: name.clone(),
                        kind,
                        properties: Vec::new(),
                        last_index: None,
                        data_type: None,
                        total: 0,
                    });
                    self.by_path.insert(name, self.objects.len() - 1);
                    self.objects.len() - 1
                }
            };
            let at = m.offset();
            let header = m.u32("a raw data index")?;
            let index = match header {
                NO_DATA => None,
                SAME_AS_BEFORE => Some(self.objects[object].last_index.ok_or_else(|| {
                    ReadError::corrupt(
                        path,
                        at,
                        format!(
                            "'{}' repeats its previous raw data index, but has none",
                            self.objects[object].path
                        ),
                    )
                })?),
                h if DAQMX_INDEXES.contains(&h) => {
                    return Err(ReadError::new(
                        path,
                        Position::byte(at),
                        ErrorKind::Unsupported(DAQMX_MESSAGE.into()),
                    ))
                }
                _ => {
                    let code = m.u32("a data type")?;
                    if code == DAQMX_TYPE {
                        return Err(ReadError::new(
                            path,
                            Position::byte(at + 4),
                            ErrorKind::Unsupported(DAQMX_MESSAGE.into()),
                        ));
                    }
                    let dimension = m.u32("an array dimension")?;
                    if dimension != 1 {
                        return Err(ReadError::corrupt(
                            path,
                            at + 8,
                            format!("array dimension {dimension} (TDMS 2.0 knows only 1)"),
                        ));
                    }
                    let count = m.u64("a value count")?;
                    if code == 0x20 {
                        m.u64("a string data size")?;
                    }
                    Some(Index { code, count })
                }
            };
            if let Some(index) = index {
                self.objects[object].last_index = Some(index);
            }
            match in_list.get(&object) {
                Some(&k) => self.list[k].1 = index,
                None => {
                    in_list.insert(object, self.list.len());
                    self.list.push((object, index));
                }
            }
            let properties = m.u32("a property count")?;
            for _ in 0..properties {
                let name = m.string("a property name")?;
                let code = m.u32("a property type")?;
                let value = m.value(code, &name)?;
                let props = &mut self.objects[object].properties;
                match props.iter_mut().find(|(n, _)| *n == name) {
                    Some(slot) => slot.1 = value,
                    None => props.push((name, value)),
                }
            }
        }
        Ok(())
    }

    /// The raw-data layout of the current object list.
    pub(super) fn layout(&mut self, pos: u64, toc: u32) -> Result<Layout> {
        let path = self.path;
        let interleaved = toc & TOC_INTERLEAVED != 0;
        let mut entries = Vec::new();
        let mut offset = 0u64;
        let overflow = || ReadError::corrupt(path, pos, "the chunk size overflows");
        for &(k, index) in &self.list {
            let Some(index) = index.filter(|i| i.count > 0) else {
                continue;
            };
            let object = &mut self.objects[k];
            if !matches!(object.kind, Kind::Channel(..)) {
                return Err(ReadError::corrupt(
                    path,
                    pos,
                    format!("object '{}' holds raw data, but is no channel", object.path),
                ));
            }
            let Some(data_type) = DataType::from_code(index.code) else {
                return Err(ReadError::new(
                    path,
                    Position::byte(pos),
                    ErrorKind::Unsupported(format!(
                        "channel '{}' holds {} data (this reader reads i8, i16, i32, i64, \
                         u8, u16, u32, u64, f32 and f64)",
                        object.label(),
                        type_code_name(index.code)
                    )),
                ));
            };
            match object.data_type {
                None => object.data_type = Some(data_type),
                Some(t) if t == data_type => {}
                Some(t) => {
                    return Err(ReadError::corrupt(
                        path,
                        pos,
                        format!(
                            "channel '{}' changes its data type from {} to {}",
                            object.label(),
                            t.name(),
                            data_type.name()
                        ),
                    ))
                }
            }
            let width = data_type.width() as u64;
            entries.push(Entry {
                object: k,
                data_type,
                count: index.count,
                offset,
            });
            offset = if interleaved {
                offset + width
            } else {
                index
                    .count
                    .checked_mul(width)
                    .and_then(|b| b.checked_add(offset))
                    .ok_or_else(overflow)?
            };
        }
        let (chunk_bytes, row_bytes) = if interleaved && !entries.is_empty() {
            let rows = entries[0].count;
            if let Some(e) = entries.iter().find(|e| e.count != rows) {
                return Err(ReadError::corrupt(
                    path,
                    pos,
                    format!(
                        "interleaved channels of unequal length: '{}' has {} values a chunk, \
                         '{}' {rows}",
                        self.objects[e.object].label(),
                        e.count,
                        self.objects[entries[0].object].label()
                    ),
                ));
            }
            (rows.checked_mul(offset).ok_or_else(overflow)?, Some(offset))
        } else {
            (offset, None)
        };
        Ok(Layout {
            entries,
            chunk_bytes,
            row_bytes,
            big_endian: toc & TOC_BIG_ENDIAN != 0,
        })
    }
}

/// Append `bytes` (rows of `stride` bytes, the value at `offset` in each) as `f64`.
pub(super) fn decode(
    data_type: DataType,
    big_endian: bool,
    bytes: &[u8],
    stride: usize,
    offset: usize,
    out: &mut Vec<f64>,
) {
    macro_rules! run {
        ($t:ty, $w:expr) => {{
            // A channel's own run of values (not interleaved): chunks of a constant width,
            // a loop the compiler turns into vector loads.
            if stride == $w && offset == 0 {
                let values = bytes
                    .chunks_exact($w)
                    .map(|value| <[u8; $w]>::try_from(value).expect("chunks of the width"));
                if big_endian {
                    out.extend(values.map(|a| <$t>::from_be_bytes(a) as f64));
                } else {
                    out.extend(values.map(|a| <$t>::from_le_bytes(a) as f64));
                }
                return;
            }
            let values = bytes.chunks_exact(stride).map(|row| {
                let mut a = [0u8; $w];
                a.copy_from_slice(&row[offset..offset + $w]);
                a
            });
            if big_endian {
                out.extend(values.map(|a| <$t>::from_be_bytes(a) as f64));
            } else {
                out.extend(values.map(|a| <$t>::from_le_bytes(a) as f64));
            }
        }};
    }
    match data_type {
        DataType::I8 => run!(i8, 1),
        DataType::I16 => run!(i16, 2),
        DataType::I32 => run!(i32, 4),
        DataType::I64 => run!(i64, 8),
        DataType::U8 => run!(u8, 1),
        DataType::U16 => run!(u16, 2),
        DataType::U32 => run!(u32, 4),
        DataType::U64 => run!(u64, 8),
        DataType::F32 => run!(f32, 4),
        DataType::F64 => run!(f64, 8),
    }
}

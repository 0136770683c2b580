//! The file as MDF 4 blocks: positioned reads, block headers and links, and the chains of
//! data blocks (DT, DZ, DL, HL) as fragments.

use super::*;

/// The file, its length, and the reads every parser step needs.
pub(super) struct Source {
    pub(super) path: PathBuf,
    pub(super) file: BufReader<Input>,
    pub(super) len: u64,
}

impl Source {
    pub(super) fn corrupt(&self, byte: u64, what: impl Into<String>) -> ReadError {
        ReadError::corrupt(&self.path, byte, what)
    }

    pub(super) fn error(&self, byte: u64, kind: ErrorKind) -> ReadError {
        ReadError::new(&self.path, Position::byte(byte), kind)
    }

    pub(super) fn seek(&mut self, at: u64) -> Result<()> {
        self.file
            .seek(SeekFrom::Start(at))
            .map(|_| ())
            .map_err(|e| ReadError::io(&self.path, Some(at), e))
    }

    /// Fills `buf` from byte `at`; the range must lie inside the file.
    pub(super) fn read_at(&mut self, at: u64, buf: &mut [u8]) -> Result<()> {
        let inside = at
            .checked_add(buf.len() as u64)
            .is_some_and(|end| end <= self.len);
        if !inside {
            return Err(self.corrupt(
                at,
                format!(
                    "{} bytes from here pass the end of the file ({} bytes)",
                    buf.len(),
                    self.len
                ),
            ));
        }
        self.seek(at)?;
        self.file
            .read_exact(buf)
            .map_err(|e| ReadError::io(&self.path, Some(at), e))
    }

    /// Checks the link stored at byte `from`: `None` for a nil link, else the address of a
    /// block header that lies inside the file.
    pub(super) fn link(&self, from: u64, link: u64, what: &str) -> Result<Option<u64>> {
        if link == 0 {
            return Ok(None);
        }
        let inside = link >= ID_LEN
            && link
                .checked_add(HEADER_LEN)
                .is_some_and(|end| end <= self.len);
        if !inside {
            return Err(self.corrupt(
                from,
                format!(
                    "the {what} link points to byte {link}, outside the file ({} bytes)",
                    self.len
                ),
            ));
        }
        Ok(Some(link))
    }

    /// The header at `at`: block type, block length, link count.
    pub(super) fn header(&mut self, at: u64) -> Result<([u8; 4], u64, u64)> {
        let mut h = [0u8; HEADER_LEN as usize];
        self.read_at(at, &mut h)?;
        let id = [h[0], h[1], h[2], h[3]];
        let length = le_u64(&h, 8);
        let links = le_u64(&h, 16);
        if &id[..2] != b"##" {
            return Err(self.corrupt(
                at,
                format!("no block starts here (found {})", block_name(&id)),
            ));
        }
        if length < HEADER_LEN || links > (length - HEADER_LEN) / 8 {
            return Err(self.corrupt(
                at,
                format!(
                    "the {} block's length {length} cannot hold its header and {links} links",
                    block_name(&id)
                ),
            ));
        }
        Ok((id, length, links))
    }

    /// The metadata block at `at` (already checked by [`Source::link`]), which must be one of
    /// `ids` and lie wholly inside the file.
    pub(super) fn block(&mut self, at: u64, ids: &[&[u8; 4]], what: &str) -> Result<Block> {
        let (id, length, links) = self.header(at)?;
        if !ids.iter().any(|i| **i == id) {
            let wanted: Vec<String> = ids.iter().map(|i| block_name(i)).collect();
            return Err(self.corrupt(
                at,
                format!(
                    "the {what} should be a {} block, but a {} block is here",
                    wanted.join(" or "),
                    block_name(&id)
                ),
            ));
        }
        if at.checked_add(length).is_none_or(|end| end > self.len) {
            return Err(self.corrupt(
                at,
                format!(
                    "the {} block of {length} bytes passes the end of the file ({} bytes)",
                    block_name(&id),
                    self.len
                ),
            ));
        }
        // Bounded by the file's length (checked just above).
        let mut raw = vec![0u8; (length - HEADER_LEN) as usize];
        self.read_at(at + HEADER_LEN, &mut raw)?;
        let split = (links * 8) as usize;
        let link_values = (0..links as usize).map(|i| le_u64(&raw, i * 8)).collect();
        Ok(Block {
            at,
            id,
            links: link_values,
            data: raw.split_off(split),
        })
    }

    /// The text of a TX or MD block (MD: its `<TX>` element); empty for a nil link.
    pub(super) fn text(&mut self, from: u64, link: u64, what: &str) -> Result<String> {
        Ok(match self.raw_text(from, link, what)? {
            None => String::new(),
            Some((true, xml)) => md_text(&xml),
            Some((false, text)) => text.trim().to_string(),
        })
    }

    /// The raw text of a TX or MD block, and whether it is MD (XML).
    pub(super) fn raw_text(
        &mut self,
        from: u64,
        link: u64,
        what: &str,
    ) -> Result<Option<(bool, String)>> {
        let Some(at) = self.link(from, link, what)? else {
            return Ok(None);
        };
        let block = self.block(at, &[b"##TX", b"##MD"], what)?;
        let end = block
            .data
            .iter()
            .position(|&c| c == 0)
            .unwrap_or(block.data.len());
        let text = String::from_utf8_lossy(&block.data[..end]).into_owned();
        Ok(Some((&block.id == b"##MD", text)))
    }
}

/// A metadata block: its address, type, links and data section.
pub(super) struct Block {
    pub(super) at: u64,
    pub(super) id: [u8; 4],
    pub(super) links: Vec<u64>,
    pub(super) data: Vec<u8>,
}

impl Block {
    /// Link `i`, or nil when the block has fewer links.
    pub(super) fn link(&self, i: usize) -> u64 {
        self.links.get(i).copied().unwrap_or(0)
    }

    /// Byte offset of link `i` in the file (for messages).
    pub(super) fn link_at(&self, i: usize) -> u64 {
        self.at + HEADER_LEN + 8 * i as u64
    }

    /// Byte offset of the data section's byte `i`.
    pub(super) fn data_at(&self, i: usize) -> u64 {
        self.at + HEADER_LEN + 8 * self.links.len() as u64 + i as u64
    }

    /// Fails unless the block has at least `links` links and `data` bytes of data.
    pub(super) fn need(&self, src: &Source, links: usize, data: usize) -> Result<()> {
        if self.links.len() < links || self.data.len() < data {
            return Err(src.corrupt(
                self.at,
                format!(
                    "the {} block has {} links and {} data bytes; at least {links} and {data} are needed",
                    block_name(&self.id),
                    self.links.len(),
                    self.data.len()
                ),
            ));
        }
        Ok(())
    }

    pub(super) fn u8(&self, i: usize) -> u8 {
        self.data.get(i).copied().unwrap_or(0)
    }

    pub(super) fn u16(&self, i: usize) -> u16 {
        le_u64(&self.data, i) as u16
    }

    pub(super) fn u32(&self, i: usize) -> u32 {
        le_u64(&self.data, i) as u32
    }

    pub(super) fn u64(&self, i: usize) -> u64 {
        le_u64(&self.data, i)
    }

    pub(super) fn f64(&self, i: usize) -> f64 {
        f64::from_bits(le_u64(&self.data, i))
    }
}

/// A block type for messages: `##DT`, or the bytes escaped when they are not text.
pub(super) fn block_name(id: &[u8; 4]) -> String {
    id.iter()
        .flat_map(|&b| std::ascii::escape_default(b))
        .map(char::from)
        .collect()
}

/// The data blocks of `dg` in order, and the address of the block the end of the file cuts
/// (later blocks are not listed).
pub(super) fn data_blocks(src: &mut Source, dg: &Block) -> Result<(Vec<Fragment>, Option<u64>)> {
    let mut list = Fragments {
        fragments: Vec::new(),
        cut: None,
    };
    let from = dg.link_at(2);
    let link = dg.link(2);
    if link == 0 {
        return Ok((list.fragments, None));
    }
    if link.checked_add(HEADER_LEN).is_none_or(|end| end > src.len) && link >= ID_LEN {
        // The data block never reached the file.
        return Ok((list.fragments, Some(link)));
    }
    let Some(at) = src.link(from, link, "data")? else {
        return Ok((list.fragments, None));
    };
    let (id, _, _) = src.header(at)?;
    match &id {
        b"##DT" | b"##DZ" => list.push(src, from, at)?,
        b"##DL" => list.walk_dl(src, at)?,
        b"##HL" => {
            let hl = src.block(at, &[b"##HL"], "header list (HL)")?;
            hl.need(src, 1, 3)?;
            if let Some(dl) = src.link(hl.link_at(0), hl.link(0), "data list (DL)")? {
                list.walk_dl(src, dl)?;
            }
        }
        _ => {
            return Err(src.error(
                at,
                ErrorKind::Unsupported(format!(
                    "data in a {} block (only DT, DZ, DL and HL are read)",
                    block_name(&id)
                )),
            ))
        }
    }
    Ok((list.fragments, list.cut))
}

/// The data blocks found so far, and the block the end of the file cuts.
pub(super) struct Fragments {
    pub(super) fragments: Vec<Fragment>,
    pub(super) cut: Option<u64>,
}

impl Fragments {
    /// Walks a chain of DL blocks from `first`.
    pub(super) fn walk_dl(&mut self, src: &mut Source, first: u64) -> Result<()> {
        let mut seen = HashSet::new();
        let mut at = first;
        loop {
            if !seen.insert(at) {
                return Err(src.corrupt(at, "the DL chain loops back on itself"));
            }
            let dl = src.block(at, &[b"##DL"], "data list (DL)")?;
            dl.need(src, 1, 8)?;
            let count = dl.u32(4) as usize;
            if count > dl.links.len() - 1 {
                return Err(src.corrupt(
                    dl.data_at(4),
                    format!(
                        "the DL block lists {count} data blocks but has {} links for them",
                        dl.links.len() - 1
                    ),
                ));
            }
            for i in 1..=count {
                if self.cut.is_some() {
                    return Ok(());
                }
                self.push(src, dl.link_at(i), dl.link(i))?;
            }
            match src.link(dl.link_at(0), dl.link(0), "next data list (DL)")? {
                Some(next) => at = next,
                None => return Ok(()),
            }
        }
    }

    /// Adds the DT or DZ block that the link at byte `from` points to.
    pub(super) fn push(&mut self, src: &mut Source, from: u64, at: u64) -> Result<()> {
        if self.cut.is_some() {
            return Ok(());
        }
        if at < ID_LEN {
            return Err(src.corrupt(
                from,
                format!("the data block link points to byte {at}, inside the ID block"),
            ));
        }
        if at.checked_add(HEADER_LEN).is_none_or(|end| end > src.len) {
            // The block never reached the file: the recording stops before it.
            self.cut = Some(at);
            return Ok(());
        }
        let (id, length, links) = src.header(at)?;
        let data_at = at.saturating_add(HEADER_LEN + 8 * links);
        match &id {
            b"##DT" => {
                let len = length - HEADER_LEN - 8 * links;
                let avail = src.len.saturating_sub(data_at);
                if len > avail {
                    self.cut = Some(at);
                }
                self.fragments.push(Fragment {
                    at,
                    data_at,
                    len: len.min(avail),
                    zip: None,
                });
            }
            b"##DZ" => {
                if links != 0 || length < DZ_HEADER_LEN {
                    return Err(src.corrupt(
                        at,
                        format!("a DZ block of {length} bytes with {links} links"),
                    ));
                }
                if at + DZ_HEADER_LEN > src.len {
                    self.cut = Some(at);
                    return Ok(());
                }
                let mut h = [0u8; (DZ_HEADER_LEN - HEADER_LEN) as usize];
                src.read_at(at + HEADER_LEN, &mut h)?;
                let original = [h[0], h[1]];
                let zip_type = h[2];
                let param = le_u64(&h, 4) as u32;
                let org_len = le_u64(&h, 8);
                let zip_len = le_u64(&h, 16);
                if &original != b"DT" {
                    return Err(src.error(
                        at,
                        ErrorKind::Unsupported(format!(
                            "a DZ block of {} data in a data group's record stream",
                            String::from_utf8_lossy(&original)
                        )),
                    ));
                }
                let columns = match zip_type {
                    0 => 0,
                    1 if param == 0 => {
                        return Err(src.corrupt(at, "a transposed DZ block with a row length of 0"))
                    }
                    1 => param as usize,
                    t => {
                        return Err(src.error(
                            at,
                            ErrorKind::Unsupported(format!(
                                "DZ zip type {t} (only 0, deflate, and 1, transposed deflate)"
                            )),
                        ))
                    }
                };
                if zip_len > length - DZ_HEADER_LEN {
                    return Err(src.corrupt(
                        at,
                        format!("the DZ block of {length} bytes states {zip_len} compressed bytes"),
                    ));
                }
                if org_len > zip_len.saturating_mul(MAX_INFLATE_RATIO).saturating_add(64) {
                    return Err(src.corrupt(
                        at,
                        format!(
                            "the DZ block states {org_len} original bytes from {zip_len} compressed ones, more than deflate can give"
                        ),
                    ));
                }
                if (at + DZ_HEADER_LEN)
                    .checked_add(zip_len)
                    .is_none_or(|end| end > src.len)
                {
                    self.cut = Some(at);
                    return Ok(());
                }
                self.fragments.push(Fragment {
                    at,
                    data_at: at + DZ_HEADER_LEN,
                    len: org_len,
                    zip: Some((zip_len, columns)),
                });
            }
            _ => {
                return Err(src.corrupt(
                    from,
                    format!(
                        "a data link points to a {} block, not DT or DZ",
                        block_name(&id)
                    ),
                ))
            }
        }
        Ok(())
    }
}

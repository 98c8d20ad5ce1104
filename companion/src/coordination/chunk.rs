//! Splitting a document (task view, schedule) into numbered chunks and reassembling it.
//!
//! The reassembler accepts chunks in any order, ignores duplicates (also those of a transfer
//! it already completed), and keeps its memory bounded: at most `max_transfers` partial
//! documents, each at most `max_document_len` bytes, dropped when no chunk arrived for
//! `stale_after`.

use std::collections::{HashMap, VecDeque};
use std::hash::Hash;
use std::time::{Duration, Instant};

/// Bytes of document per chunk (the size of the `data` field of COORD_TASK_VIEW / COORD_SCHEDULE).
pub const CHUNK_DATA_LEN: usize = 200;
/// Most chunks a transfer can have (`chunk_count` is a u8).
pub const MAX_CHUNKS: usize = u8::MAX as usize;
/// Largest document that fits in one transfer.
pub const MAX_DOCUMENT_LEN: usize = CHUNK_DATA_LEN * MAX_CHUNKS;

/// One numbered piece of a document.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Chunk {
    /// Transfer id shared by all chunks of one document.
    pub transfer: u16,
    /// Position of this chunk, `0..count`.
    pub index: u8,
    /// Number of chunks of the transfer.
    pub count: u8,
    /// Length of the whole document in bytes.
    pub total_len: u16,
    /// This chunk's bytes (`CHUNK_DATA_LEN` except for the last chunk).
    pub data: Vec<u8>,
}

/// Why a chunk or a document was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ChunkError {
    /// The document does not fit in one transfer.
    #[error("document of {len} bytes exceeds the {max} bytes one transfer can carry")]
    DocumentTooLarge {
        /// Its length.
        len: usize,
        /// The limit.
        max: usize,
    },
    /// The chunk's numbers contradict each other or the rest of its transfer.
    #[error("malformed chunk {index}/{count} of transfer {transfer}: {why}")]
    Malformed {
        /// Transfer id.
        transfer: u16,
        /// Chunk index.
        index: u8,
        /// Chunk count.
        count: u8,
        /// What is wrong.
        why: &'static str,
    },
}

/// Splits `document` into chunks of transfer `transfer`. An empty document is one empty chunk.
pub fn split(transfer: u16, document: &[u8]) -> Result<Vec<Chunk>, ChunkError> {
    if document.len() > MAX_DOCUMENT_LEN {
        return Err(ChunkError::DocumentTooLarge { len: document.len(), max: MAX_DOCUMENT_LEN });
    }
    let count = document.len().div_ceil(CHUNK_DATA_LEN).max(1);
    let total_len = document.len() as u16;
    Ok((0..count)
        .map(|i| {
            let start = i * CHUNK_DATA_LEN;
            let end = (start + CHUNK_DATA_LEN).min(document.len());
            Chunk { transfer, index: i as u8, count: count as u8, total_len, data: document[start..end].to_vec() }
        })
        .collect())
}

/// Bounds of a [`Reassembler`].
#[derive(Debug, Clone, Copy)]
pub struct ReassemblyLimits {
    /// Partial documents kept at once; the least recently updated one is dropped beyond it.
    pub max_transfers: usize,
    /// Largest document accepted.
    pub max_document_len: usize,
    /// A partial document with no new chunk for this long is dropped.
    pub stale_after: Duration,
    /// Completed transfers remembered so that late duplicates are not delivered twice.
    pub remembered_completed: usize,
}

impl Default for ReassemblyLimits {
    fn default() -> Self {
        Self { max_transfers: 16, max_document_len: MAX_DOCUMENT_LEN, stale_after: Duration::from_secs(30), remembered_completed: 64 }
    }
}

#[derive(Debug)]
struct Partial {
    count: u8,
    total_len: u16,
    pieces: Vec<Option<Vec<u8>>>,
    received: usize,
    last_update: Instant,
}

/// Reassembles documents from chunks keyed by `K` (e.g. sender and kind) and transfer id.
#[derive(Debug)]
pub struct Reassembler<K> {
    limits: ReassemblyLimits,
    partial: HashMap<(K, u16), Partial>,
    completed: VecDeque<(K, u16)>,
}

impl<K: Eq + Hash + Clone> Reassembler<K> {
    /// An empty reassembler with these bounds.
    pub fn new(limits: ReassemblyLimits) -> Self {
        Self { limits, partial: HashMap::new(), completed: VecDeque::new() }
    }

    /// Number of documents being reassembled.
    pub fn in_progress(&self) -> usize {
        self.partial.len()
    }

    /// Adds a chunk; returns the whole document when this chunk completes it.
    /// Duplicates return `Ok(None)`; a chunk that contradicts its transfer drops the transfer.
    pub fn insert(&mut self, now: Instant, key: K, chunk: Chunk) -> Result<Option<Vec<u8>>, ChunkError> {
        self.expire(now);
        let malformed = |why| ChunkError::Malformed { transfer: chunk.transfer, index: chunk.index, count: chunk.count, why };
        validate(&chunk, self.limits.max_document_len).map_err(malformed)?;
        let id = (key, chunk.transfer);
        if self.completed.contains(&id) {
            return Ok(None);
        }
        if !self.partial.contains_key(&id) {
            self.make_room();
            let pieces = vec![None; chunk.count as usize];
            self.partial.insert(id.clone(), Partial { count: chunk.count, total_len: chunk.total_len, pieces, received: 0, last_update: now });
        }
        let Some(partial) = self.partial.get_mut(&id) else { return Ok(None) };
        if partial.count != chunk.count || partial.total_len != chunk.total_len {
            self.partial.remove(&id);
            return Err(malformed("count or total length differs from earlier chunks of the transfer"));
        }
        partial.last_update = now;
        let slot = &mut partial.pieces[chunk.index as usize];
        if slot.is_some() {
            return Ok(None);
        }
        *slot = Some(chunk.data);
        partial.received += 1;
        if partial.received < partial.count as usize {
            return Ok(None);
        }
        let Some(done) = self.partial.remove(&id) else { return Ok(None) };
        self.completed.push_back(id);
        while self.completed.len() > self.limits.remembered_completed {
            self.completed.pop_front();
        }
        Ok(Some(done.pieces.into_iter().flatten().flatten().collect()))
    }

    /// Drops partial documents that have been idle longer than `stale_after`.
    pub fn expire(&mut self, now: Instant) {
        let stale_after = self.limits.stale_after;
        self.partial.retain(|_, p| now.saturating_duration_since(p.last_update) < stale_after);
    }

    fn make_room(&mut self) {
        while self.partial.len() >= self.limits.max_transfers.max(1) {
            let Some(oldest) = self.partial.iter().min_by_key(|(_, p)| p.last_update).map(|(k, _)| k.clone()) else { return };
            self.partial.remove(&oldest);
        }
    }
}

/// Checks a chunk's numbers on their own: index within count, lengths consistent.
fn validate(chunk: &Chunk, max_document_len: usize) -> Result<(), &'static str> {
    if chunk.count == 0 {
        return Err("chunk count is 0");
    }
    if chunk.index >= chunk.count {
        return Err("index beyond count");
    }
    let total = chunk.total_len as usize;
    if total > max_document_len {
        return Err("document longer than allowed");
    }
    if total.div_ceil(CHUNK_DATA_LEN).max(1) != chunk.count as usize {
        return Err("count does not match total length");
    }
    let expected = if chunk.index + 1 < chunk.count { CHUNK_DATA_LEN } else { total - CHUNK_DATA_LEN * (chunk.count as usize - 1) };
    if chunk.data.len() != expected {
        return Err("chunk length does not match its position");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn doc(len: usize) -> Vec<u8> {
        (0..len).map(|i| (i * 7 % 251) as u8).collect()
    }

    #[test]
    fn split_sizes() {
        assert_eq!(split(1, &[]).unwrap().len(), 1);
        assert_eq!(split(1, &doc(200)).unwrap().len(), 1);
        assert_eq!(split(1, &doc(201)).unwrap().len(), 2);
        assert!(matches!(split(1, &doc(MAX_DOCUMENT_LEN + 1)), Err(ChunkError::DocumentTooLarge { .. })));
    }

    #[test]
    fn reassembles_reversed_with_duplicates() {
        let now = Instant::now();
        let document = doc(1234);
        let mut r = Reassembler::new(ReassemblyLimits::default());
        let mut chunks = split(9, &document).unwrap();
        chunks.reverse();
        let mut out = None;
        for c in chunks.iter().chain(chunks.iter()) {
            if let Some(d) = r.insert(now, "a", c.clone()).unwrap() {
                assert!(out.is_none(), "delivered twice");
                out = Some(d);
            }
        }
        assert_eq!(out.unwrap(), document);
        assert_eq!(r.in_progress(), 0);
    }

    #[test]
    fn refuses_inconsistent_chunks() {
        let now = Instant::now();
        let mut r = Reassembler::new(ReassemblyLimits::default());
        let mut c = split(1, &doc(450)).unwrap();
        c[0].data.pop();
        assert!(r.insert(now, 0, c[0].clone()).is_err());
        let mut bad = c[1].clone();
        bad.index = 3;
        assert!(r.insert(now, 0, bad).is_err());
    }

    #[test]
    fn memory_stays_bounded() {
        let now = Instant::now();
        let limits = ReassemblyLimits { max_transfers: 4, ..Default::default() };
        let mut r = Reassembler::new(limits);
        for t in 0..100u16 {
            let c = split(t, &doc(500)).unwrap();
            r.insert(now, 0, c[0].clone()).unwrap();
            assert!(r.in_progress() <= 4);
        }
        r.expire(now + Duration::from_secs(31));
        assert_eq!(r.in_progress(), 0);
    }
}

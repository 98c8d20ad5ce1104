//! Telemetry logs (`.tlog`): every frame in and out, as pymavlink and MAVProxy write them.
//!
//! A record is an 8-byte big-endian count of microseconds since the Unix epoch
//! followed by one raw MAVLink frame. As in MAVProxy, the two lowest bits of the
//! timestamp carry the link: 0..=2 for frames received on link 0, 1, 2 (links
//! beyond 2 share 2) and 3 for frames this program sent.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// Which way a recorded frame went.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// Received on the link with this index.
    In(usize),
    /// Sent by this program (on any link).
    Out,
}

impl Direction {
    fn low_bits(self) -> u64 {
        match self {
            Direction::In(link) => link.min(2) as u64,
            Direction::Out => 3,
        }
    }
}

/// Failures writing a tlog.
#[derive(Debug, thiserror::Error)]
pub enum TlogError {
    #[error("cannot create tlog {path}")]
    Create { path: PathBuf, #[source] source: io::Error },
    #[error("cannot write tlog {path}")]
    Write { path: PathBuf, #[source] source: io::Error },
}

/// Appends records to a `.tlog` file; flushes at most every `FLUSH_EVERY` and on drop.
pub struct TlogWriter {
    path: PathBuf,
    out: BufWriter<File>,
    last_flush: Instant,
    last_us: u64,
    records: u64,
}

const FLUSH_EVERY: Duration = Duration::from_millis(500);

impl TlogWriter {
    pub fn create(path: &Path) -> Result<TlogWriter, TlogError> {
        let file = File::create(path).map_err(|source| TlogError::Create { path: path.to_path_buf(), source })?;
        Ok(TlogWriter { path: path.to_path_buf(), out: BufWriter::new(file), last_flush: Instant::now(), last_us: 0, records: 0 })
    }

    /// Records one frame at the current wall-clock time.
    pub fn record(&mut self, direction: Direction, frame: &[u8]) -> Result<(), TlogError> {
        let now_us = SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_micros() as u64).unwrap_or(0);
        // Keep time monotonic so readers that resynchronise on timestamps stay happy.
        let us = now_us.max(self.last_us);
        self.last_us = us;
        let stamp = (us & !3) | direction.low_bits();
        let werr = |source| TlogError::Write { path: self.path.clone(), source };
        self.out.write_all(&stamp.to_be_bytes()).map_err(werr)?;
        self.out.write_all(frame).map_err(|source| TlogError::Write { path: self.path.clone(), source })?;
        self.records += 1;
        if self.last_flush.elapsed() >= FLUSH_EVERY {
            self.flush()?;
        }
        Ok(())
    }

    pub fn flush(&mut self) -> Result<(), TlogError> {
        self.last_flush = Instant::now();
        self.out.flush().map_err(|source| TlogError::Write { path: self.path.clone(), source })
    }

    /// Records written so far.
    pub fn records(&self) -> u64 {
        self.records
    }
}

impl Drop for TlogWriter {
    fn drop(&mut self) {
        if let Err(e) = self.flush() {
            tracing::warn!(error = %e, "tlog flush on close failed");
        }
    }
}

/// One record read back from a tlog.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TlogRecord {
    /// Microseconds since the epoch with the two link bits cleared.
    pub time_us: u64,
    pub direction: Direction,
    pub frame: super::frame::RawFrame,
}

/// Reads every record of a tlog with dialect `M` (records that do not parse are skipped).
pub fn read_tlog<M: mavlink::Message>(bytes: &[u8]) -> Vec<TlogRecord> {
    let mut out = Vec::new();
    let mut at = 0;
    while at + 8 < bytes.len() {
        let stamp = u64::from_be_bytes(bytes[at..at + 8].try_into().expect("8 bytes"));
        let mut decoder = super::frame::FrameDecoder::new();
        let end = (at + 8 + super::frame::MAX_FRAME_LEN).min(bytes.len());
        decoder.push(&bytes[at + 8..end]);
        match decoder.next_frame::<M>() {
            Some(frame) if decoder.stats().garbage_bytes == 0 => {
                let len = frame.bytes().len();
                let direction = if stamp & 3 == 3 { Direction::Out } else { Direction::In((stamp & 3) as usize) };
                out.push(TlogRecord { time_us: stamp & !3, direction, frame });
                at += 8 + len;
            }
            _ => at += 1,
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::RawFrame;
    use mavlink::dialects::ardupilotmega as apm;

    #[test]
    fn writes_records_that_read_back_with_link_bits() {
        let dir = std::env::temp_dir().join(format!("companion-tlog-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("t.tlog");
        let msg = apm::MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA::default());
        let frame = RawFrame::encode_v2(mavlink::MavHeader::default(), &msg);
        {
            let mut w = TlogWriter::create(&path).unwrap();
            w.record(Direction::In(0), frame.bytes()).unwrap();
            w.record(Direction::Out, frame.bytes()).unwrap();
            w.record(Direction::In(5), frame.bytes()).unwrap();
            assert_eq!(w.records(), 3);
        }
        let bytes = std::fs::read(&path).unwrap();
        let recs = read_tlog::<apm::MavMessage>(&bytes);
        assert_eq!(recs.len(), 3);
        assert_eq!(recs[0].direction, Direction::In(0));
        assert_eq!(recs[1].direction, Direction::Out);
        assert_eq!(recs[2].direction, Direction::In(2));
        let now_us = SystemTime::now().duration_since(UNIX_EPOCH).unwrap().as_micros() as u64;
        assert!(recs.iter().all(|r| r.time_us <= now_us && now_us - r.time_us < 60_000_000));
        assert!(recs.windows(2).all(|w| w[0].time_us <= w[1].time_us));
        assert_eq!(recs[0].frame.decode::<apm::MavMessage>().unwrap(), msg);
        std::fs::remove_dir_all(&dir).ok();
    }
}

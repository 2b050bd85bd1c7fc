//! Sequence-number bookkeeping over the wrapping u16 `seq`.

/// What one received `seq` means relative to the newest seen so far.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SeqEvent {
    /// The first seq since creation or reset.
    First,
    /// Exactly the next one.
    InOrder,
    /// Newer, with `missed` seqs skipped (lost or still in flight).
    Gap { missed: u16 },
    /// The same as the newest.
    Duplicate,
    /// Older than the newest by `behind` (reordered or replayed): not newer,
    /// so a receiver must not act on it as the latest.
    Stale { behind: u16 },
}

impl SeqEvent {
    /// Newer than everything seen before (First, InOrder or Gap).
    pub fn is_new(self) -> bool {
        matches!(
            self,
            SeqEvent::First | SeqEvent::InOrder | SeqEvent::Gap { .. }
        )
    }
}

/// Detects gaps, duplicates and reordering of a wrapping u16 sequence:
/// `seq - newest` (mod 2^16) in 1..=32767 is newer, 0 a duplicate, and
/// 32768..=65535 older. Pure and allocation-free.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SequenceTracker {
    newest: Option<u16>,
    /// Frames observed.
    pub received: u32,
    /// Sum of the gaps (seqs skipped over).
    pub missed: u32,
    /// Duplicates of the newest.
    pub duplicates: u32,
    /// Older than the newest.
    pub stale: u32,
}

impl SequenceTracker {
    pub const fn new() -> Self {
        Self {
            newest: None,
            received: 0,
            missed: 0,
            duplicates: 0,
            stale: 0,
        }
    }

    /// The newest seq seen.
    pub fn newest(&self) -> Option<u16> {
        self.newest
    }

    /// Forgets the newest seq (counters kept): the next one is `First`.
    pub fn reset(&mut self) {
        self.newest = None;
    }

    pub fn observe(&mut self, seq: u16) -> SeqEvent {
        self.received = self.received.wrapping_add(1);
        let Some(newest) = self.newest else {
            self.newest = Some(seq);
            return SeqEvent::First;
        };
        let d = seq.wrapping_sub(newest);
        match d {
            0 => {
                self.duplicates = self.duplicates.wrapping_add(1);
                SeqEvent::Duplicate
            }
            1 => {
                self.newest = Some(seq);
                SeqEvent::InOrder
            }
            2..=0x7FFF => {
                self.newest = Some(seq);
                self.missed = self.missed.wrapping_add(d as u32 - 1);
                SeqEvent::Gap { missed: d - 1 }
            }
            _ => {
                self.stale = self.stale.wrapping_add(1);
                SeqEvent::Stale {
                    behind: newest.wrapping_sub(seq),
                }
            }
        }
    }
}

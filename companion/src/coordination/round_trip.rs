//! A peer's round-trip time, smoothed as TCP does (RFC 6298), and the retransmission
//! timeout it gives: fast on loopback, patient on a slow radio.

use std::time::Duration;

/// However fast a peer answers, a message is not sent again sooner than this.
pub const MIN_RETRANSMIT: Duration = Duration::from_millis(50);

/// A peer's round-trip time, smoothed as TCP does (RFC 6298), from the acknowledgements of
/// messages sent once.
#[derive(Debug, Clone, Copy)]
pub struct RoundTrip {
    smoothed: Duration,
    variation: Duration,
}

impl RoundTrip {
    pub fn first(sample: Duration) -> RoundTrip {
        RoundTrip { smoothed: sample, variation: sample / 2 }
    }

    pub fn update(self, sample: Duration) -> RoundTrip {
        let error = if sample > self.smoothed { sample - self.smoothed } else { self.smoothed - sample };
        RoundTrip { smoothed: (self.smoothed * 7 + sample) / 8, variation: (self.variation * 3 + error) / 4 }
    }

    /// The retransmission timeout it gives, within the link's bounds.
    pub fn timeout(self, max: Duration) -> Duration {
        (self.smoothed + self.variation * 4).clamp(MIN_RETRANSMIT, max.max(MIN_RETRANSMIT))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_timeout_follows_the_round_trip_within_its_bounds() {
        let ms = Duration::from_millis;
        let r = RoundTrip::first(ms(100));
        assert_eq!(r.timeout(ms(1000)), ms(300), "100 ms + 4 x 50 ms");
        // A steady 1 ms link: the smoothed time and its variation shrink to the floor.
        let fast = (0..50).fold(r, |r, _| r.update(ms(1)));
        assert_eq!(fast.timeout(ms(1000)), MIN_RETRANSMIT);
        // A slow one is capped at the link's largest timeout.
        assert_eq!(RoundTrip::first(ms(2000)).timeout(ms(1000)), ms(1000));
    }
}

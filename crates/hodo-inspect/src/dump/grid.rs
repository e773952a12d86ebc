//! The period grid of `dump --csv --period` and `export`: which rows a frame's time closes.
//!
//! One row per period P on the grid of its multiples (absolute time, so that two recordings of
//! the same bus line up): the row of `[k·P, (k+1)·P)` is stamped `k·P`. A frame at `t` closes
//! every period that ends at or before `t` ([`GridStep::Row`] for each, also for periods in
//! which no frame came), then counts in its own. A frame earlier than the current period (time
//! going back by less than the silence S) counts in the current one; [`PeriodGrid::advance`]
//! says by how much it was early.
//!
//! A frame more than S after the latest time of the grid, or more than S before it, ends the
//! grid: the row of the period of that latest time, then [`GridStep::Silence`]; the grid starts
//! again at the frame's own period. So the rows between two frames are at most `(S + P) / P`,
//! whatever the timestamps. What a row holds (forward-filled values, rows only once every
//! column has a value) is the caller's: the CSV printer's text cells, `export`'s typed columns.

/// What a frame's time does to the grid, in order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GridStep {
    /// The period starting at this time (ns) is closed: its row.
    Row(u64),
    /// A silence ended the grid (after the row of its last period): `latest` is the latest
    /// frame time of the grid it ended (ns).
    Silence {
        /// The latest frame time of the ended grid (ns).
        latest: u64,
    },
}

/// The grid's state: the period, the silence, the current period and the latest frame time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PeriodGrid {
    /// P (ns), at least 1.
    ns: u64,
    /// S (ns), at least P.
    silence_ns: u64,
    /// Start of the current period (a multiple of P), once a frame has come.
    start: Option<u64>,
    /// The latest frame time of the current grid.
    latest: Option<u64>,
}

impl PeriodGrid {
    /// A grid of `period_ns` (taken as at least 1) that a jump of more than `silence_ns`
    /// (taken as at least the period) ends.
    pub fn new(period_ns: u64, silence_ns: u64) -> Self {
        let ns = period_ns.max(1);
        Self {
            ns,
            silence_ns: silence_ns.max(ns),
            start: None,
            latest: None,
        }
    }

    /// The period P (ns).
    pub fn period_ns(&self) -> u64 {
        self.ns
    }

    /// The start of the current period (ns), once a frame has come: the row still open.
    pub fn current(&self) -> Option<u64> {
        self.start
    }

    /// Forget the grid (after the row of [`PeriodGrid::current`] was written at the end).
    pub fn close(&mut self) {
        self.start = None;
        self.latest = None;
    }

    /// A frame at `t` (ns): `step` for each [`GridStep`] it causes, in order, before the
    /// frame's values are taken. Returns how much earlier than the current period's start the
    /// frame is (time going back by less than the silence), if it is. An error of `step` is
    /// returned at once.
    pub fn advance<E>(
        &mut self,
        t: u64,
        mut step: impl FnMut(GridStep) -> Result<(), E>,
    ) -> Result<Option<u64>, E> {
        if let (Some(start), Some(latest)) = (self.start, self.latest) {
            if t > latest.saturating_add(self.silence_ns)
                || t.saturating_add(self.silence_ns) < latest
            {
                self.close();
                step(GridStep::Row(start))?;
                step(GridStep::Silence { latest })?;
            }
        }
        let mut start = self.start.unwrap_or(t - t % self.ns);
        let early = (t < start).then(|| start - t);
        while t >= start.saturating_add(self.ns) {
            step(GridStep::Row(start))?;
            start += self.ns;
        }
        self.start = Some(start);
        self.latest = Some(self.latest.map_or(t, |l| l.max(t)));
        Ok(early)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn steps(g: &mut PeriodGrid, t: u64) -> (Vec<GridStep>, Option<u64>) {
        let mut v = Vec::new();
        let early = g
            .advance(t, |s| {
                v.push(s);
                Ok::<(), ()>(())
            })
            .unwrap_or(None);
        (v, early)
    }

    #[test]
    fn rows_close_at_period_ends_and_a_silence_restarts_the_grid() {
        let mut g = PeriodGrid::new(10, 100);
        assert_eq!(steps(&mut g, 25), (vec![], None));
        assert_eq!(g.current(), Some(20));
        // 25 → 47: the periods 20 and 30 close (30 without a frame).
        assert_eq!(
            steps(&mut g, 47),
            (vec![GridStep::Row(20), GridStep::Row(30)], None)
        );
        // Back by 5 (less than the silence): counted in the period of 40, early by 3.
        assert_eq!(steps(&mut g, 37), (vec![], Some(3)));
        // 47 → 200: more than the silence after the latest time 47.
        assert_eq!(
            steps(&mut g, 200),
            (
                vec![GridStep::Row(40), GridStep::Silence { latest: 47 }],
                None
            )
        );
        assert_eq!(g.current(), Some(200));
        // A jump back by more than the silence ends the grid too.
        assert_eq!(
            steps(&mut g, 50),
            (
                vec![GridStep::Row(200), GridStep::Silence { latest: 200 }],
                None
            )
        );
        assert_eq!(g.current(), Some(50));
    }

    #[test]
    fn the_silence_is_at_least_the_period() {
        let mut g = PeriodGrid::new(100, 1);
        let _ = steps(&mut g, 0);
        // 100 is within the period-long silence: no silence, one row.
        assert_eq!(steps(&mut g, 100), (vec![GridStep::Row(0)], None));
        // 201 is more than a period after 100: a silence.
        assert_eq!(
            steps(&mut g, 201),
            (
                vec![GridStep::Row(100), GridStep::Silence { latest: 100 }],
                None
            )
        );
    }
}

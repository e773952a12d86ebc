//! The drive's side of the assist loop: the gateway's AssistCommands, queued until their bus
//! time, and the motor torque the drive applies from the one in effect.

use crate::SimOptions;
use hodo_can::frame::Timestamp;
use hodo_model::JointVector;

/// A received AssistCommand.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct AssistCmd {
    /// Bus time it arrived (from then on the drive applies it).
    pub time: Timestamp,
    /// Joint torques (N·m); zero when inactive.
    pub torque: [f64; 3],
    /// Its Active bit.
    pub active: bool,
}

/// Most AssistCommands waiting for their bus time.
pub(crate) const MAX_QUEUED_CMDS: usize = 8;

/// A command older than this is ignored (the drive falls back to zero assist / its hold torque).
const COMMAND_TIMEOUT_NS: u64 = 20_000_000;

/// The received commands not yet in effect (bus-time order) and the one in effect.
#[derive(Debug, Clone, Default)]
pub(crate) struct AssistQueue {
    queued: heapless::Vec<AssistCmd, MAX_QUEUED_CMDS>,
    current: Option<AssistCmd>,
    /// Commands put in effect before their bus time because the queue was full.
    pub early: u64,
}

impl AssistQueue {
    /// Queue `cmd` in bus-time order (after those with the same time). A full queue puts its
    /// oldest command in effect at once (counted in [`AssistQueue::early`]) to make room.
    pub fn push(&mut self, cmd: AssistCmd) {
        if self.queued.is_full() {
            self.current = Some(self.queued.remove(0));
            self.early += 1;
        }
        let pos = self
            .queued
            .iter()
            .rposition(|c| c.time <= cmd.time)
            .map_or(0, |p| p + 1);
        // Room was made above.
        let _ = self.queued.insert(pos, cmd);
    }

    /// Put the queued commands with bus time `≤ t` in effect (in arrival order).
    pub fn advance(&mut self, t: Timestamp) {
        while self.queued.first().is_some_and(|c| c.time <= t) {
            self.current = Some(self.queued.remove(0));
        }
    }

    /// The motor torque the drive applies at `t` from the command in effect, and whether one
    /// is applied: an active command not older than 20 ms, with assist enabled.
    pub fn applied(&self, options: &SimOptions, t: Timestamp) -> (JointVector, bool) {
        let mut assist = JointVector::zeros();
        match self.current {
            Some(c)
                if options.assist && c.active && t.saturating_sub(c.time) <= COMMAND_TIMEOUT_NS =>
            {
                for i in 0..3 {
                    assist[i] = c.torque[i];
                }
                (assist, true)
            }
            _ => (assist, false),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cmd(ms: u64, torque: f64) -> AssistCmd {
        AssistCmd {
            time: Timestamp::from_nanos(ms * 1_000_000),
            torque: [torque; 3],
            active: true,
        }
    }

    #[test]
    fn commands_take_effect_at_their_bus_time_in_time_order() {
        let opts = SimOptions {
            assist: true,
            ..SimOptions::default()
        };
        let mut q = AssistQueue::default();
        q.push(cmd(3, 3.0));
        q.push(cmd(1, 1.0));
        q.push(cmd(2, 2.0));
        q.advance(Timestamp::from_nanos(500_000));
        assert_eq!(
            q.applied(&opts, Timestamp::from_nanos(500_000)),
            (JointVector::zeros(), false)
        );
        q.advance(Timestamp::from_nanos(2_000_000));
        assert_eq!(q.applied(&opts, Timestamp::from_nanos(2_000_000)).0[0], 2.0);
        // 20 ms after its bus time a command no longer applies.
        assert!(q.applied(&opts, Timestamp::from_nanos(22_000_000)).1);
        assert!(!q.applied(&opts, Timestamp::from_nanos(22_000_001)).1);
        q.advance(Timestamp::from_nanos(3_000_000));
        assert_eq!(q.applied(&opts, Timestamp::from_nanos(3_000_000)).0[0], 3.0);
        assert_eq!(q.early, 0);
    }

    #[test]
    fn a_full_queue_puts_its_oldest_command_in_effect_early_and_counts_it() {
        let opts = SimOptions {
            assist: true,
            ..SimOptions::default()
        };
        let mut q = AssistQueue::default();
        for k in 0..MAX_QUEUED_CMDS as u64 + 2 {
            q.push(cmd(10 + k, k as f64));
        }
        assert_eq!(q.early, 2);
        // The second oldest is in effect although its bus time (11 ms) has not come.
        assert_eq!(
            q.applied(&opts, Timestamp::from_nanos(11_000_000)).0[0],
            1.0
        );
        q.advance(Timestamp::from_nanos(12_000_000));
        assert_eq!(
            q.applied(&opts, Timestamp::from_nanos(12_000_000)).0[0],
            2.0
        );
    }
}

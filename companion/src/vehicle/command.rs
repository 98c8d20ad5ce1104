//! The command engine: COMMAND_LONG / COMMAND_INT, matching COMMAND_ACK, IN_PROGRESS,
//! retries, timeouts and cancellation, without I/O.
//!
//! Call order: `submit` (or `cancel`), feed `handle_ack` / `handle_status_text`
//! as messages arrive, call `handle_timeout` when `poll_timeout` is due, and drain
//! `poll_transmit` and `poll_event` after each call. Time is wall time, passed in.
//!
//! MAV_RESULT is mapped to [`CommandOutcome`] here and nowhere else.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use mavlink::dialects::ardupilotmega::{
    COMMAND_ACK_DATA, COMMAND_CANCEL_DATA, COMMAND_INT_DATA, COMMAND_LONG_DATA, MavCmd, MavFrame, MavMessage, MavResult,
    MavSeverity,
};

/// A command to send, with its seven parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct Command {
    pub command: MavCmd,
    pub params: [f32; 7],
    /// Send as COMMAND_INT in this frame (params 5 and 6 as degE7 or local
    /// integers, param 7 as z) instead of COMMAND_LONG.
    pub int_frame: Option<MavFrame>,
}

impl Command {
    /// A COMMAND_LONG with the given parameters.
    pub fn long(command: MavCmd, params: [f32; 7]) -> Command {
        Command { command, params, int_frame: None }
    }
}

/// The system and component a command is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CommandTarget {
    pub system_id: u8,
    pub component_id: u8,
}

/// Identifies one submitted command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct CommandToken(u64);

/// Why the vehicle said no (from MAV_RESULT).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refusal {
    TemporarilyRejected,
    Denied,
    Unsupported,
    Failed,
    CommandLongOnly,
    CommandIntOnly,
    UnsupportedFrame,
    /// A result value this code does not know.
    Other(u32),
}

/// How a command ended.
#[derive(Debug, Clone, PartialEq)]
pub enum CommandOutcome {
    Accepted {
        /// COMMAND_ACK.result_param2 (command-specific detail, usually 0).
        result_param2: i32,
    },
    /// The vehicle refused; `reason` is its own words from STATUSTEXT, if it gave any.
    Rejected { refusal: Refusal, reason: Option<String> },
    /// No final ACK after every retry (or the IN_PROGRESS phase went silent).
    TimedOut { attempts: u32 },
    /// Cancelled by us, or the vehicle answered MAV_RESULT_CANCELLED.
    Cancelled,
    /// The link to the autopilot was lost while the command was pending.
    LinkLost,
}

impl CommandOutcome {
    pub fn is_accepted(&self) -> bool {
        matches!(self, CommandOutcome::Accepted { .. })
    }

    /// The one mapping of MAV_RESULT (final results only; IN_PROGRESS is not final).
    fn from_result(result: MavResult, result_param2: i32, reason: Option<String>) -> CommandOutcome {
        use MavResult::*;
        let refusal = match result {
            MAV_RESULT_ACCEPTED => return CommandOutcome::Accepted { result_param2 },
            MAV_RESULT_CANCELLED => return CommandOutcome::Cancelled,
            MAV_RESULT_TEMPORARILY_REJECTED => Refusal::TemporarilyRejected,
            MAV_RESULT_DENIED => Refusal::Denied,
            MAV_RESULT_UNSUPPORTED => Refusal::Unsupported,
            MAV_RESULT_FAILED => Refusal::Failed,
            MAV_RESULT_COMMAND_LONG_ONLY => Refusal::CommandLongOnly,
            MAV_RESULT_COMMAND_INT_ONLY => Refusal::CommandIntOnly,
            MAV_RESULT_COMMAND_UNSUPPORTED_MAV_FRAME => Refusal::UnsupportedFrame,
            other => Refusal::Other(other as u32),
        };
        CommandOutcome::Rejected { refusal, reason }
    }
}

impl std::fmt::Display for CommandOutcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CommandOutcome::Accepted { .. } => write!(f, "accepted"),
            CommandOutcome::Rejected { refusal, reason: Some(r) } => write!(f, "{refusal:?}: {r}"),
            CommandOutcome::Rejected { refusal, reason: None } => write!(f, "{refusal:?} (the vehicle gave no reason)"),
            CommandOutcome::TimedOut { attempts } => write!(f, "no answer after {attempts} attempts"),
            CommandOutcome::Cancelled => write!(f, "cancelled"),
            CommandOutcome::LinkLost => write!(f, "link to the autopilot lost"),
        }
    }
}

/// What the engine reports.
#[derive(Debug, Clone, PartialEq)]
pub enum CommandEvent {
    /// IN_PROGRESS with a percentage (255 = unknown).
    Progress { token: CommandToken, percent: u8 },
    Finished { token: CommandToken, outcome: CommandOutcome },
}

/// Timing and retry policy.
#[derive(Debug, Clone, Copy)]
pub struct CommandConfig {
    /// Wait this long for an ACK before sending again.
    pub ack_timeout: Duration,
    /// Total sends before giving up.
    pub max_attempts: u32,
    /// After IN_PROGRESS, give up if nothing more arrives for this long.
    pub in_progress_timeout: Duration,
    /// After a refusal without a STATUSTEXT, wait this long for the vehicle's words.
    pub reason_grace: Duration,
    /// Our own ids, to ignore ACKs addressed to someone else.
    pub own_system_id: u8,
    pub own_component_id: u8,
}

impl Default for CommandConfig {
    fn default() -> Self {
        CommandConfig {
            ack_timeout: Duration::from_millis(800),
            max_attempts: 8,
            in_progress_timeout: Duration::from_secs(60),
            reason_grace: Duration::from_millis(300),
            own_system_id: 1,
            own_component_id: 191,
        }
    }
}

#[derive(Debug)]
enum Phase {
    /// Sent, waiting for an ACK; `deadline` is the retransmit time.
    AwaitingAck { deadline: Instant },
    InProgress { deadline: Instant },
    /// Refused; waiting briefly for a STATUSTEXT that explains it.
    AwaitingReason { deadline: Instant, refusal: Refusal },
}

#[derive(Debug)]
struct Pending {
    token: CommandToken,
    target: CommandTarget,
    command: Command,
    attempts: u32,
    first_sent: Instant,
    phase: Phase,
}

/// Texts newer than this may explain a refusal.
const REASON_WINDOW: Duration = Duration::from_secs(3);

/// The sans-IO command engine.
#[derive(Debug)]
pub struct CommandEngine {
    config: CommandConfig,
    next_token: u64,
    active: Vec<Pending>,
    /// Commands waiting because one with the same id is in flight (ACKs only carry the id).
    queued: VecDeque<(CommandToken, CommandTarget, Command)>,
    texts: VecDeque<(Instant, MavSeverity, String)>,
    transmit: VecDeque<MavMessage>,
    events: VecDeque<CommandEvent>,
}

impl CommandEngine {
    pub fn new(config: CommandConfig) -> Self {
        CommandEngine {
            config,
            next_token: 1,
            active: Vec::new(),
            queued: VecDeque::new(),
            texts: VecDeque::new(),
            transmit: VecDeque::new(),
            events: VecDeque::new(),
        }
    }

    pub fn set_own_ids(&mut self, system_id: u8, component_id: u8) {
        self.config.own_system_id = system_id;
        self.config.own_component_id = component_id;
    }

    /// Queues `command` for `target`; the result arrives as [`CommandEvent::Finished`].
    pub fn submit(&mut self, now: Instant, target: CommandTarget, command: Command) -> CommandToken {
        let token = CommandToken(self.next_token);
        self.next_token += 1;
        if self.active.iter().any(|p| p.command.command == command.command && p.target == target) {
            self.queued.push_back((token, target, command));
        } else {
            self.start(now, token, target, command);
        }
        token
    }

    fn start(&mut self, now: Instant, token: CommandToken, target: CommandTarget, command: Command) {
        let mut p = Pending { token, target, command, attempts: 0, first_sent: now, phase: Phase::AwaitingAck { deadline: now } };
        self.send(now, &mut p);
        self.active.push(p);
    }

    fn send(&mut self, now: Instant, p: &mut Pending) {
        let c = &p.command;
        let msg = match c.int_frame {
            None => MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
                param1: c.params[0],
                param2: c.params[1],
                param3: c.params[2],
                param4: c.params[3],
                param5: c.params[4],
                param6: c.params[5],
                param7: c.params[6],
                command: c.command,
                target_system: p.target.system_id,
                target_component: p.target.component_id,
                // Retransmissions say so, so the vehicle can treat them idempotently.
                confirmation: p.attempts.min(255) as u8,
            }),
            Some(frame) => MavMessage::COMMAND_INT(COMMAND_INT_DATA {
                param1: c.params[0],
                param2: c.params[1],
                param3: c.params[2],
                param4: c.params[3],
                x: c.params[4] as i32,
                y: c.params[5] as i32,
                z: c.params[6],
                command: c.command,
                target_system: p.target.system_id,
                target_component: p.target.component_id,
                frame,
                current: 0,
                autocontinue: 0,
            }),
        };
        p.attempts += 1;
        p.phase = Phase::AwaitingAck { deadline: now + self.config.ack_timeout };
        self.transmit.push_back(msg);
    }

    /// Cancels a command: it finishes as `Cancelled`; a long-running one is told to stop.
    pub fn cancel(&mut self, now: Instant, token: CommandToken) {
        if let Some(i) = self.queued.iter().position(|(t, _, _)| *t == token) {
            self.queued.remove(i);
            self.events.push_back(CommandEvent::Finished { token, outcome: CommandOutcome::Cancelled });
            return;
        }
        if let Some(i) = self.active.iter().position(|p| p.token == token) {
            let p = self.active.remove(i);
            if matches!(p.phase, Phase::InProgress { .. }) {
                self.transmit.push_back(MavMessage::COMMAND_CANCEL(COMMAND_CANCEL_DATA {
                    command: p.command.command,
                    target_system: p.target.system_id,
                    target_component: p.target.component_id,
                }));
            }
            self.finish(now, p, CommandOutcome::Cancelled);
        }
    }

    /// Ends every pending command (e.g. the link to the autopilot was lost).
    pub fn fail_all(&mut self, outcome: CommandOutcome) {
        let tokens: Vec<CommandToken> =
            self.active.drain(..).map(|p| p.token).chain(self.queued.drain(..).map(|(t, _, _)| t)).collect();
        for token in tokens {
            self.events.push_back(CommandEvent::Finished { token, outcome: outcome.clone() });
        }
    }

    /// A STATUSTEXT from the vehicle (kept briefly to explain refusals).
    pub fn handle_status_text(&mut self, now: Instant, severity: MavSeverity, text: &str) {
        self.texts.push_back((now, severity, text.to_string()));
        while self.texts.len() > 32 || self.texts.front().is_some_and(|(t, _, _)| now.duration_since(*t) > REASON_WINDOW) {
            self.texts.pop_front();
        }
        // A refusal waiting for words gets them now.
        let waiting: Vec<usize> = self
            .active
            .iter()
            .enumerate()
            .filter(|(_, p)| matches!(p.phase, Phase::AwaitingReason { .. }))
            .map(|(i, _)| i)
            .collect();
        for i in waiting.into_iter().rev() {
            let p = self.active.remove(i);
            let Phase::AwaitingReason { refusal, .. } = p.phase else { unreachable!("filtered above") };
            self.finish(now, p, CommandOutcome::Rejected { refusal, reason: Some(text.to_string()) });
        }
    }

    /// The most relevant recent text since `since`: the most severe, then the newest.
    fn reason_since(&self, since: Instant) -> Option<String> {
        self.texts
            .iter()
            .filter(|(t, _, _)| *t >= since)
            .min_by_key(|(t, sev, _)| (*sev as u32, std::cmp::Reverse(*t)))
            .map(|(_, _, text)| text.clone())
    }

    /// A COMMAND_ACK from `(from_system, from_component)`.
    pub fn handle_ack(&mut self, now: Instant, from_system: u8, ack: &COMMAND_ACK_DATA) {
        // MAVLink 2 ACKs name who they are for; 0 means anyone (and MAVLink 1 has no fields).
        if (ack.target_system != 0 && ack.target_system != self.config.own_system_id)
            || (ack.target_component != 0 && ack.target_component != self.config.own_component_id)
        {
            return;
        }
        let Some(i) = self.active.iter().position(|p| {
            p.command.command == ack.command
                && p.target.system_id == from_system
                && !matches!(p.phase, Phase::AwaitingReason { .. })
        }) else {
            return;
        };
        if ack.result == MavResult::MAV_RESULT_IN_PROGRESS {
            let p = &mut self.active[i];
            p.phase = Phase::InProgress { deadline: now + self.config.in_progress_timeout };
            self.events.push_back(CommandEvent::Progress { token: p.token, percent: ack.progress });
            return;
        }
        let mut p = self.active.remove(i);
        let outcome = CommandOutcome::from_result(ack.result, ack.result_param2, None);
        if let CommandOutcome::Rejected { refusal, .. } = outcome {
            match self.reason_since(p.first_sent) {
                Some(reason) => self.finish(now, p, CommandOutcome::Rejected { refusal, reason: Some(reason) }),
                None => {
                    p.phase = Phase::AwaitingReason { deadline: now + self.config.reason_grace, refusal };
                    self.active.push(p);
                }
            }
        } else {
            self.finish(now, p, outcome);
        }
    }

    fn finish(&mut self, now: Instant, p: Pending, outcome: CommandOutcome) {
        self.events.push_back(CommandEvent::Finished { token: p.token, outcome });
        // The next command with the same id and target may go now.
        if let Some(i) = self.queued.iter().position(|(_, t, c)| c.command == p.command.command && *t == p.target) {
            let (token, target, command) = self.queued.remove(i).expect("index from position");
            self.start(now, token, target, command);
        }
    }

    /// Retransmits, times out and ends refusals whose reason did not come.
    pub fn handle_timeout(&mut self, now: Instant) {
        let mut i = 0;
        while i < self.active.len() {
            let due = match self.active[i].phase {
                Phase::AwaitingAck { deadline } | Phase::InProgress { deadline } | Phase::AwaitingReason { deadline, .. } => {
                    deadline <= now
                }
            };
            if !due {
                i += 1;
                continue;
            }
            let mut p = self.active.remove(i);
            match p.phase {
                Phase::AwaitingAck { .. } if p.attempts < self.config.max_attempts => {
                    tracing::debug!(command = ?p.command.command, attempt = p.attempts + 1, "no ACK yet; sending again");
                    self.send(now, &mut p);
                    self.active.insert(i, p);
                    i += 1;
                }
                Phase::AwaitingAck { .. } | Phase::InProgress { .. } => {
                    let attempts = p.attempts;
                    self.finish(now, p, CommandOutcome::TimedOut { attempts });
                }
                Phase::AwaitingReason { refusal, .. } => {
                    self.finish(now, p, CommandOutcome::Rejected { refusal, reason: None });
                }
            }
        }
    }

    /// When `handle_timeout` should next be called.
    pub fn poll_timeout(&self) -> Option<Instant> {
        self.active
            .iter()
            .map(|p| match p.phase {
                Phase::AwaitingAck { deadline } | Phase::InProgress { deadline } | Phase::AwaitingReason { deadline, .. } => {
                    deadline
                }
            })
            .min()
    }

    /// The next message to send to the vehicle.
    pub fn poll_transmit(&mut self) -> Option<MavMessage> {
        self.transmit.pop_front()
    }

    pub fn poll_event(&mut self) -> Option<CommandEvent> {
        self.events.pop_front()
    }

    /// Commands sent or queued and not finished.
    pub fn pending(&self) -> usize {
        self.active.len() + self.queued.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const AP: CommandTarget = CommandTarget { system_id: 1, component_id: 1 };

    fn arm() -> Command {
        Command::long(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    }

    fn ack(command: MavCmd, result: MavResult) -> COMMAND_ACK_DATA {
        COMMAND_ACK_DATA { command, result, progress: 0, result_param2: 0, target_system: 1, target_component: 191 }
    }

    fn finished(e: &mut CommandEngine) -> Vec<(CommandToken, CommandOutcome)> {
        let mut v = Vec::new();
        while let Some(ev) = e.poll_event() {
            if let CommandEvent::Finished { token, outcome } = ev {
                v.push((token, outcome));
            }
        }
        v
    }

    fn sent(e: &mut CommandEngine) -> Vec<MavMessage> {
        std::iter::from_fn(|| e.poll_transmit()).collect()
    }

    #[test]
    fn accepted_after_one_send() {
        let t0 = Instant::now();
        let mut e = CommandEngine::new(CommandConfig::default());
        let tok = e.submit(t0, AP, arm());
        let out = sent(&mut e);
        assert!(matches!(&out[..], [MavMessage::COMMAND_LONG(c)] if c.confirmation == 0 && c.target_system == 1));
        e.handle_ack(t0 + Duration::from_millis(20), 1, &ack(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, MavResult::MAV_RESULT_ACCEPTED));
        assert_eq!(finished(&mut e), vec![(tok, CommandOutcome::Accepted { result_param2: 0 })]);
        assert_eq!(e.pending(), 0);
        assert_eq!(e.poll_timeout(), None);
    }

    #[test]
    fn retries_with_rising_confirmation_then_times_out() {
        let t0 = Instant::now();
        let cfg = CommandConfig { max_attempts: 3, ..CommandConfig::default() };
        let mut e = CommandEngine::new(cfg);
        let tok = e.submit(t0, AP, arm());
        let mut confirmations = Vec::new();
        let mut now = t0;
        for _ in 0..10 {
            for m in sent(&mut e) {
                if let MavMessage::COMMAND_LONG(c) = m {
                    confirmations.push(c.confirmation);
                }
            }
            let Some(t) = e.poll_timeout() else { break };
            now = t;
            e.handle_timeout(now);
        }
        assert_eq!(confirmations, vec![0, 1, 2]);
        assert_eq!(finished(&mut e), vec![(tok, CommandOutcome::TimedOut { attempts: 3 })]);
        assert!(now - t0 >= cfg.ack_timeout * 3);
    }

    #[test]
    fn refusal_carries_the_vehicles_words_before_or_after_the_ack() {
        let t0 = Instant::now();
        let mut e = CommandEngine::new(CommandConfig::default());
        // Text before the ACK.
        let a = e.submit(t0, AP, arm());
        e.handle_status_text(t0, MavSeverity::MAV_SEVERITY_CRITICAL, "Arm: Need Position Estimate");
        e.handle_ack(t0, 1, &ack(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, MavResult::MAV_RESULT_FAILED));
        assert_eq!(
            finished(&mut e),
            vec![(a, CommandOutcome::Rejected { refusal: Refusal::Failed, reason: Some("Arm: Need Position Estimate".into()) })]
        );
        // Text after the ACK, within the grace period.
        let t1 = t0 + Duration::from_secs(10);
        let b = e.submit(t1, AP, Command::long(MavCmd::MAV_CMD_DO_SET_MODE, [1.0, 4.0, 0.0, 0.0, 0.0, 0.0, 0.0]));
        e.handle_ack(t1, 1, &ack(MavCmd::MAV_CMD_DO_SET_MODE, MavResult::MAV_RESULT_DENIED));
        assert!(finished(&mut e).is_empty(), "waits for the reason");
        e.handle_status_text(t1 + Duration::from_millis(50), MavSeverity::MAV_SEVERITY_WARNING, "Mode change denied");
        assert_eq!(
            finished(&mut e),
            vec![(b, CommandOutcome::Rejected { refusal: Refusal::Denied, reason: Some("Mode change denied".into()) })]
        );
        // No text at all: the refusal still ends after the grace period.
        let t2 = t1 + Duration::from_secs(10);
        let c = e.submit(t2, AP, arm());
        e.handle_ack(t2, 1, &ack(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, MavResult::MAV_RESULT_UNSUPPORTED));
        e.handle_timeout(e.poll_timeout().unwrap());
        assert_eq!(finished(&mut e), vec![(c, CommandOutcome::Rejected { refusal: Refusal::Unsupported, reason: None })]);
    }

    #[test]
    fn in_progress_stops_retries_and_cancel_sends_command_cancel() {
        let t0 = Instant::now();
        let mut e = CommandEngine::new(CommandConfig::default());
        let tok = e.submit(t0, AP, Command::long(MavCmd::MAV_CMD_USER_1, [90.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]));
        sent(&mut e);
        let mut a = ack(MavCmd::MAV_CMD_USER_1, MavResult::MAV_RESULT_IN_PROGRESS);
        a.progress = 40;
        e.handle_ack(t0, 1, &a);
        assert_eq!(e.poll_event(), Some(CommandEvent::Progress { token: tok, percent: 40 }));
        e.handle_timeout(t0 + Duration::from_secs(5));
        assert!(sent(&mut e).is_empty(), "no retransmission while in progress");
        e.cancel(t0 + Duration::from_secs(6), tok);
        assert!(matches!(&sent(&mut e)[..], [MavMessage::COMMAND_CANCEL(c)] if c.command == MavCmd::MAV_CMD_USER_1));
        assert_eq!(finished(&mut e), vec![(tok, CommandOutcome::Cancelled)]);
    }

    #[test]
    fn same_command_id_waits_its_turn_and_foreign_acks_are_ignored() {
        let t0 = Instant::now();
        let mut e = CommandEngine::new(CommandConfig::default());
        let first = e.submit(t0, AP, arm());
        let second = e.submit(t0, AP, Command::long(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [0.0; 7]));
        assert_eq!(sent(&mut e).len(), 1);
        let mut foreign = ack(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, MavResult::MAV_RESULT_ACCEPTED);
        foreign.target_system = 255;
        e.handle_ack(t0, 1, &foreign);
        e.handle_ack(t0, 7, &ack(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, MavResult::MAV_RESULT_ACCEPTED));
        assert!(finished(&mut e).is_empty());
        e.handle_ack(t0, 1, &ack(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, MavResult::MAV_RESULT_ACCEPTED));
        assert_eq!(finished(&mut e), vec![(first, CommandOutcome::Accepted { result_param2: 0 })]);
        let out = sent(&mut e);
        assert!(matches!(&out[..], [MavMessage::COMMAND_LONG(c)] if c.param1 == 0.0), "second goes after the first");
        e.fail_all(CommandOutcome::LinkLost);
        assert_eq!(finished(&mut e), vec![(second, CommandOutcome::LinkLost)]);
    }
}

//! Runs one `taems` GPGP [`Agent`] over a [`CoordinationLink`].
//!
//! The session moves envelopes both ways (the agent's `Transmit`s to the link, the link's
//! received envelopes to the agent), runs the agent's timers on the mission clock (seconds
//! since the session was made, wall time), and turns a lost peer into a call of the
//! agent's `peer_lost`: the survivors replan without it (or fail clearly when nothing is
//! left they can do), instead of hanging. The owner reads the
//! agent's events with [`AgentSession::next_event`] and reports method progress through
//! [`AgentSession::agent_mut`].

use std::collections::{HashMap, VecDeque};
use std::time::{Duration, Instant};

use taems::gpgp::{Agent, Envelope, Event};

use super::driver::{CoordinationLink, DriverError};
use super::link::{LinkError, LinkEvent};

/// Envelopes kept per agent while its peer link is not up yet.
const MAX_PENDING_PER_AGENT: usize = 1024;

/// Why a session stopped.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    /// The link task stopped.
    #[error(transparent)]
    Link(#[from] DriverError),
}

/// An agent driven over a coordination link.
pub struct AgentSession {
    agent: Agent,
    link: CoordinationLink,
    clock_zero: Instant,
    pending: HashMap<String, VecDeque<Envelope>>,
    events: VecDeque<Event>,
}

impl AgentSession {
    /// A session whose mission clock starts now.
    pub fn new(agent: Agent, link: CoordinationLink) -> Self {
        Self { agent, link, clock_zero: Instant::now(), pending: HashMap::new(), events: VecDeque::new() }
    }

    /// Seconds on the mission clock.
    pub fn now_s(&self) -> f64 {
        self.clock_zero.elapsed().as_secs_f64()
    }

    /// The agent (to report `method_started` / `method_finished`, or `abort`).
    pub fn agent_mut(&mut self) -> &mut Agent {
        &mut self.agent
    }

    /// The agent.
    pub fn agent(&self) -> &Agent {
        &self.agent
    }

    /// The link (counters, peers).
    pub fn link(&self) -> &CoordinationLink {
        &self.link
    }

    /// Makes this agent the initiator: it broadcasts the goal.
    pub fn start(&mut self) {
        let now = self.now_s();
        self.agent.start(now);
    }

    /// The next agent event. Sends what the agent wants sent and feeds it what arrives
    /// meanwhile. A lost peer is reported to the agent, which replans without it.
    pub async fn next_event(&mut self) -> Result<Event, SessionError> {
        loop {
            self.flush_transmits().await?;
            while let Some(e) = self.agent.poll_event() {
                self.events.push_back(e);
            }
            if let Some(e) = self.events.pop_front() {
                return Ok(e);
            }
            let wake_s = self.agent.poll_timeout().unwrap_or(self.now_s() + 1.0);
            let wake = self.clock_zero + Duration::from_secs_f64(wake_s.max(0.0));
            tokio::select! {
                event = self.link.next_event() => match event {
                    None => return Err(DriverError::Stopped.into()),
                    Some(e) => self.handle_link_event(e).await?,
                },
                _ = tokio::time::sleep_until(tokio::time::Instant::from_std(wake)) => {
                    let now = self.now_s();
                    self.agent.handle_timeout(now);
                }
            }
        }
    }

    async fn handle_link_event(&mut self, event: LinkEvent) -> Result<(), SessionError> {
        match event {
            LinkEvent::PeerUp { agent, .. } => {
                if let Some(queue) = self.pending.remove(&agent) {
                    for envelope in queue {
                        self.send(&agent, envelope).await?;
                    }
                }
            }
            LinkEvent::Received { agent, envelope, .. } => {
                let now = self.now_s();
                self.agent.handle_message(now, &agent, envelope);
            }
            LinkEvent::PeerLost { peer, agent, reason } => {
                let who = agent.unwrap_or_else(|| peer.to_string());
                tracing::error!(peer = %who, %reason, "coordination peer lost; replanning without it");
                let now = self.now_s();
                self.agent.peer_lost(now, &who, &reason.to_string());
            }
        }
        Ok(())
    }

    async fn flush_transmits(&mut self) -> Result<(), SessionError> {
        while let Some(t) = self.agent.poll_transmit() {
            self.send(&t.to, t.envelope).await?;
        }
        Ok(())
    }

    async fn send(&mut self, to: &str, envelope: Envelope) -> Result<(), SessionError> {
        match self.link.send_to_agent(to, envelope.clone()).await {
            Ok(()) => Ok(()),
            // Not connected yet (or lost): keep it for when the peer comes up; the agent's
            // own retransmission and stage timeout bound how long that matters.
            Err(DriverError::Link(LinkError::UnknownAgent(_) | LinkError::UnknownPeer(_))) => {
                let queue = self.pending.entry(to.to_string()).or_default();
                if queue.len() < MAX_PENDING_PER_AGENT {
                    queue.push_back(envelope);
                }
                Ok(())
            }
            Err(DriverError::Link(e)) => {
                tracing::error!(to, error = %e, "cannot send envelope");
                Ok(())
            }
            Err(e) => Err(e.into()),
        }
    }
}

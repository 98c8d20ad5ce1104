//! The coordination options of `companion run` and the one call that starts the link.
//!
//! `companion run` flattens [`CoordinationArgs`] into its own arguments and calls
//! [`start_link`] with the vehicle's agent name and system id.

use std::net::SocketAddr;
use std::path::PathBuf;

use super::driver::{CoordinationLink, DriverError};
use super::link::{DEFAULT_COMPONENT_ID, LinkConfig, PeerId};
use super::signing_key::{SigningKeyError, load_signing_key};

/// Options of the coordination link.
#[derive(Debug, Clone, clap::Args)]
pub struct CoordinationArgs {
    /// Other companions (or a router such as MAVProxy) to announce ourselves to, as IP:PORT;
    /// peers that reach us first are learned from their traffic.
    #[arg(long = "peers", value_name = "ADDR", num_args = 1..)]
    pub peers: Vec<SocketAddr>,
    /// Local UDP address of the coordination link; a fixed port (not 0) joins the
    /// mission even without --peers, learning the peers from their heartbeats.
    #[arg(long = "coord-bind", value_name = "ADDR", default_value = "127.0.0.1:0")]
    pub bind: SocketAddr,
    /// MAVLink component id of this companion on the coordination link (191 = onboard computer).
    #[arg(long = "coord-component", value_name = "ID", default_value_t = DEFAULT_COMPONENT_ID)]
    pub component_id: u8,
    /// MAVLink 2 signing key for the coordination link: a file of 32 raw bytes, or a
    /// passphrase whose SHA-256 is the key (as MAVProxy's `signing key`).
    #[arg(long = "signing-key", value_name = "FILE")]
    pub signing_key: Option<PathBuf>,
    /// Record every coordination frame to this .tlog (decodable with pymavlink and
    /// companion/mavlink/coordination.xml).
    #[arg(long = "coord-tlog", value_name = "FILE")]
    pub tlog: Option<PathBuf>,
}

/// Why the link did not start.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    /// The key file is unusable.
    #[error(transparent)]
    Key(#[from] SigningKeyError),
    /// The socket or capture could not be opened.
    #[error(transparent)]
    Driver(#[from] DriverError),
}

/// A random-enough link epoch: wall clock nanoseconds mixed with the process id.
fn fresh_epoch() -> u32 {
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos());
    let mixed = (nanos as u64) ^ (u64::from(std::process::id()) << 32) ^ ((nanos >> 64) as u64);
    (mixed ^ (mixed >> 32)) as u32
}

/// Starts the coordination link of agent `agent` on the vehicle with system id `system_id`.
pub async fn start_link(args: &CoordinationArgs, agent: &str, system_id: u8) -> Result<CoordinationLink, StartError> {
    let id = PeerId { system_id, component_id: args.component_id };
    let mut config = LinkConfig::new(id, agent, fresh_epoch());
    config.announce_to = args.peers.clone();
    config.signing_key = args.signing_key.as_deref().map(load_signing_key).transpose()?;
    let link = CoordinationLink::bind_with_capture(args.bind, config, args.tlog.clone()).await?;
    tracing::info!(addr = %link.local_addr(), %id, agent, signed = args.signing_key.is_some(), "coordination link up");
    Ok(link)
}

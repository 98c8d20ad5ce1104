//! Link addresses: the one textual form of every transport the companion speaks.

use std::fmt;
use std::str::FromStr;

/// Where a link goes. `Display` and `FromStr` round-trip.
///
/// ```
/// use companion::link::LinkAddress;
/// let a: LinkAddress = "udpout:127.0.0.1:5760".parse().unwrap();
/// assert_eq!(a.to_string(), "udpout:127.0.0.1:5760");
/// ```
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum LinkAddress {
    /// Bind a UDP port and answer every peer that sends to it.
    UdpIn { host: String, port: u16 },
    /// Send UDP to a fixed host and port (and read what comes back).
    UdpOut { host: String, port: u16 },
    /// Listen for TCP clients (any number).
    TcpIn { host: String, port: u16 },
    /// Connect to a TCP server, reconnecting when it drops.
    TcpOut { host: String, port: u16 },
    /// A serial device at a baud rate.
    Serial { device: String, baud: u32 },
}

/// Why a link address did not parse.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum AddressError {
    #[error("link address {0:?} has no scheme; expected udpin:, udpout:, tcpin:, tcpout: or serial:")]
    MissingScheme(String),
    #[error("unknown link scheme {0:?}; expected udpin, udpout, tcpin, tcpout or serial")]
    UnknownScheme(String),
    #[error("link address {0:?} needs HOST:PORT")]
    MissingPort(String),
    #[error("bad port {port:?} in link address {address:?}")]
    BadPort { address: String, port: String },
    #[error("bad baud rate {baud:?} in serial address {address:?} (expected serial:DEVICE:BAUD)")]
    BadBaud { address: String, baud: String },
    #[error("empty host or device in link address {0:?}")]
    EmptyHost(String),
}

impl LinkAddress {
    /// The scheme word, as written before the first colon.
    pub fn scheme(&self) -> &'static str {
        match self {
            LinkAddress::UdpIn { .. } => "udpin",
            LinkAddress::UdpOut { .. } => "udpout",
            LinkAddress::TcpIn { .. } => "tcpin",
            LinkAddress::TcpOut { .. } => "tcpout",
            LinkAddress::Serial { .. } => "serial",
        }
    }

    /// `host:port` for the network transports.
    pub fn socket_addr_text(&self) -> Option<String> {
        match self {
            LinkAddress::UdpIn { host, port }
            | LinkAddress::UdpOut { host, port }
            | LinkAddress::TcpIn { host, port }
            | LinkAddress::TcpOut { host, port } => Some(join_host_port(host, *port)),
            LinkAddress::Serial { .. } => None,
        }
    }
}

/// IPv6 literals need brackets when a port follows.
fn join_host_port(host: &str, port: u16) -> String {
    if host.contains(':') { format!("[{host}]:{port}") } else { format!("{host}:{port}") }
}

/// Splits `HOST:PORT` at the last colon, accepting `[v6]:port`.
fn split_host_port(address: &str, rest: &str) -> Result<(String, u16), AddressError> {
    let (host, port) = rest.rsplit_once(':').ok_or_else(|| AddressError::MissingPort(address.to_string()))?;
    let host = host.strip_prefix('[').and_then(|h| h.strip_suffix(']')).unwrap_or(host);
    if host.is_empty() {
        return Err(AddressError::EmptyHost(address.to_string()));
    }
    let port = port
        .parse::<u16>()
        .map_err(|_| AddressError::BadPort { address: address.to_string(), port: port.to_string() })?;
    Ok((host.to_string(), port))
}

impl FromStr for LinkAddress {
    type Err = AddressError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let (scheme, rest) = s.split_once(':').ok_or_else(|| AddressError::MissingScheme(s.to_string()))?;
        match scheme {
            "udpin" | "udpout" | "tcpin" | "tcpout" => {
                let (host, port) = split_host_port(s, rest)?;
                Ok(match scheme {
                    "udpin" => LinkAddress::UdpIn { host, port },
                    "udpout" => LinkAddress::UdpOut { host, port },
                    "tcpin" => LinkAddress::TcpIn { host, port },
                    _ => LinkAddress::TcpOut { host, port },
                })
            }
            "serial" => {
                let (device, baud) = rest.rsplit_once(':').ok_or_else(|| AddressError::BadBaud {
                    address: s.to_string(),
                    baud: String::new(),
                })?;
                if device.is_empty() {
                    return Err(AddressError::EmptyHost(s.to_string()));
                }
                let baud = baud
                    .parse::<u32>()
                    .ok()
                    .filter(|b| *b > 0)
                    .ok_or_else(|| AddressError::BadBaud { address: s.to_string(), baud: baud.to_string() })?;
                Ok(LinkAddress::Serial { device: device.to_string(), baud })
            }
            other => Err(AddressError::UnknownScheme(other.to_string())),
        }
    }
}

impl fmt::Display for LinkAddress {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LinkAddress::Serial { device, baud } => write!(f, "serial:{device}:{baud}"),
            other => write!(f, "{}:{}", other.scheme(), other.socket_addr_text().unwrap_or_default()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_scheme_round_trips() {
        for text in [
            "udpin:0.0.0.0:14550",
            "udpout:127.0.0.1:5760",
            "tcpin:127.0.0.1:5762",
            "tcpout:localhost:5760",
            "serial:/dev/ttyACM0:921600",
            "udpout:[::1]:5760",
        ] {
            let a: LinkAddress = text.parse().unwrap();
            assert_eq!(a.to_string(), text);
            assert_eq!(a.to_string().parse::<LinkAddress>().unwrap(), a);
        }
    }

    #[test]
    fn bad_addresses_say_why() {
        assert_eq!("127.0.0.1".parse::<LinkAddress>(), Err(AddressError::MissingScheme("127.0.0.1".into())));
        assert!(matches!("udp:1.2.3.4:5".parse::<LinkAddress>(), Err(AddressError::UnknownScheme(_))));
        assert!(matches!("udpin:1.2.3.4".parse::<LinkAddress>(), Err(AddressError::MissingPort(_))));
        assert!(matches!("tcpout:h:99999".parse::<LinkAddress>(), Err(AddressError::BadPort { .. })));
        assert!(matches!("serial:/dev/ttyS0:fast".parse::<LinkAddress>(), Err(AddressError::BadBaud { .. })));
        assert!(matches!("tcpin::5760".parse::<LinkAddress>(), Err(AddressError::EmptyHost(_))));
    }
}

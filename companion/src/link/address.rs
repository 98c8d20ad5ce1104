//! Link addresses in the spellings users type (those of MAVProxy and pymavlink:
//! `tcp:` connects out, `udp:` listens; serial ports as bare device names with an
//! optional baud rate), with one canonical form that `Display` writes.

use std::fmt;
use std::str::FromStr;

/// Where a link goes. `FromStr` takes every spelling in [`ACCEPTED_FORMS`];
/// `Display` writes the canonical one, and the two round-trip.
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

/// Every spelling [`LinkAddress`] accepts, for error messages and `--help`.
pub const ACCEPTED_FORMS: &str = "tcp:HOST:PORT or tcpout:HOST:PORT (connect), tcpin:HOST:PORT (listen), \
    udp:HOST:PORT or udpin:HOST:PORT (listen), udpout:HOST:PORT (send to), \
    /dev/DEVICE, /dev/DEVICE:BAUD, /dev/DEVICE,BAUD, serial:DEVICE[:BAUD], COM3 or COM3:BAUD";

/// The baud rate of a serial address that names none.
pub const DEFAULT_BAUD: u32 = 115_200;

/// Why a link address did not parse.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum AddressError {
    #[error("link address {0:?} has no scheme; accepted forms: {ACCEPTED_FORMS}")]
    MissingScheme(String),
    #[error("unknown link scheme {0:?}; accepted forms: {ACCEPTED_FORMS}")]
    UnknownScheme(String),
    #[error("link address {0:?} needs HOST:PORT; accepted forms: {ACCEPTED_FORMS}")]
    MissingPort(String),
    #[error("bad port {port:?} in link address {address:?}; accepted forms: {ACCEPTED_FORMS}")]
    BadPort { address: String, port: String },
    #[error("bad baud rate {baud:?} in serial address {address:?}; accepted forms: {ACCEPTED_FORMS}")]
    BadBaud { address: String, baud: String },
    #[error("empty host or device in link address {0:?}; accepted forms: {ACCEPTED_FORMS}")]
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

/// Whether `s` is a Windows serial port name (`COM3`, any case).
fn is_com_port(s: &str) -> bool {
    s.len() > 3 && s[..3].eq_ignore_ascii_case("com") && s[3..].bytes().all(|b| b.is_ascii_digit())
}

/// `DEVICE`, `DEVICE:BAUD` or `DEVICE,BAUD` (baud 115200 when none). A tail after
/// the last `:` or `,` that is not a word (a `/dev/serial/by-path` name) belongs to the device.
fn parse_serial(address: &str, rest: &str) -> Result<LinkAddress, AddressError> {
    let (device, baud) = match rest.rfind([':', ',']) {
        Some(i) if rest[i + 1..].bytes().all(|b| b.is_ascii_alphanumeric()) => (&rest[..i], Some(&rest[i + 1..])),
        _ => (rest, None),
    };
    if device.is_empty() {
        return Err(AddressError::EmptyHost(address.to_string()));
    }
    let baud = match baud {
        None => DEFAULT_BAUD,
        Some(b) => b
            .parse::<u32>()
            .ok()
            .filter(|b| *b > 0)
            .ok_or_else(|| AddressError::BadBaud { address: address.to_string(), baud: b.to_string() })?,
    };
    Ok(LinkAddress::Serial { device: device.to_string(), baud })
}

impl FromStr for LinkAddress {
    type Err = AddressError;

    /// The spellings of MAVProxy and pymavlink: `tcp:` connects out and `udp:` listens.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s.starts_with('/') {
            return parse_serial(s, s);
        }
        if is_com_port(s.split([':', ',']).next().unwrap_or(s)) {
            return parse_serial(s, s);
        }
        let (scheme, rest) = s.split_once(':').ok_or_else(|| AddressError::MissingScheme(s.to_string()))?;
        let net = |make: fn(String, u16) -> LinkAddress| split_host_port(s, rest).map(|(host, port)| make(host, port));
        match scheme.to_ascii_lowercase().as_str() {
            "tcp" | "tcpout" => net(|host, port| LinkAddress::TcpOut { host, port }),
            "tcpin" => net(|host, port| LinkAddress::TcpIn { host, port }),
            "udp" | "udpin" => net(|host, port| LinkAddress::UdpIn { host, port }),
            "udpout" => net(|host, port| LinkAddress::UdpOut { host, port }),
            "serial" => parse_serial(s, rest),
            _ => Err(AddressError::UnknownScheme(scheme.to_string())),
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

    fn parse(s: &str) -> LinkAddress {
        s.parse().unwrap_or_else(|e| panic!("{s:?}: {e}"))
    }

    fn net(kind: fn(String, u16) -> LinkAddress, host: &str, port: u16) -> LinkAddress {
        kind(host.to_string(), port)
    }

    fn serial(device: &str, baud: u32) -> LinkAddress {
        LinkAddress::Serial { device: device.into(), baud }
    }

    #[test]
    fn every_canonical_form_round_trips() {
        for text in [
            "udpin:0.0.0.0:14550",
            "udpout:127.0.0.1:5760",
            "tcpin:127.0.0.1:5762",
            "tcpout:localhost:5760",
            "serial:/dev/ttyACM0:921600",
            "serial:COM3:57600",
            "udpout:[::1]:5760",
        ] {
            let a = parse(text);
            assert_eq!(a.to_string(), text);
            assert_eq!(parse(&a.to_string()), a);
        }
    }

    #[test]
    fn network_spellings_mean_what_mavproxy_means() {
        let tcp_out = |host, port| LinkAddress::TcpOut { host, port };
        let tcp_in = |host, port| LinkAddress::TcpIn { host, port };
        let udp_in = |host, port| LinkAddress::UdpIn { host, port };
        let udp_out = |host, port| LinkAddress::UdpOut { host, port };
        assert_eq!(parse("tcp:127.0.0.1:5760"), net(tcp_out, "127.0.0.1", 5760), "tcp: connects out");
        assert_eq!(parse("tcpout:127.0.0.1:5760"), net(tcp_out, "127.0.0.1", 5760));
        assert_eq!(parse("tcpin:0.0.0.0:5762"), net(tcp_in, "0.0.0.0", 5762));
        assert_eq!(parse("udp:127.0.0.1:14550"), net(udp_in, "127.0.0.1", 14550), "udp: listens");
        assert_eq!(parse("udpin:127.0.0.1:14550"), net(udp_in, "127.0.0.1", 14550));
        assert_eq!(parse("udpout:127.0.0.1:14550"), net(udp_out, "127.0.0.1", 14550));
        assert_eq!(parse("TCP:localhost:5760"), net(tcp_out, "localhost", 5760));
        assert_eq!(parse("tcp:[::1]:5760"), net(tcp_out, "::1", 5760));
    }

    #[test]
    fn serial_spellings_with_and_without_a_baud_rate() {
        assert_eq!(parse("/dev/ttyACM0"), serial("/dev/ttyACM0", DEFAULT_BAUD));
        assert_eq!(parse("/dev/ttyACM0:57600"), serial("/dev/ttyACM0", 57600));
        assert_eq!(parse("/dev/ttyACM0,57600"), serial("/dev/ttyACM0", 57600));
        assert_eq!(parse("serial:/dev/ttyUSB1:921600"), serial("/dev/ttyUSB1", 921600));
        assert_eq!(parse("serial:/dev/ttyUSB1"), serial("/dev/ttyUSB1", DEFAULT_BAUD));
        assert_eq!(parse("COM3"), serial("COM3", DEFAULT_BAUD));
        assert_eq!(parse("COM3:57600"), serial("COM3", 57600));
        assert_eq!(parse("com12,57600"), serial("com12", 57600));
        let by_path = "/dev/serial/by-path/pci-0000:00:14.0-usb-0:2:1.0";
        assert_eq!(parse(by_path), serial(by_path, DEFAULT_BAUD), "colons inside a device name");
        assert_eq!(parse(&format!("{by_path}:57600")), serial(by_path, 57600));
    }

    #[test]
    fn bad_addresses_say_why_and_list_the_accepted_forms() {
        let err = |s: &str| s.parse::<LinkAddress>().unwrap_err();
        assert_eq!(err("127.0.0.1"), AddressError::MissingScheme("127.0.0.1".into()));
        assert!(matches!(err("udq:1.2.3.4:5"), AddressError::UnknownScheme(s) if s == "udq"));
        assert!(matches!(err("udpin:1.2.3.4"), AddressError::MissingPort(_)));
        assert!(matches!(err("tcp:h:99999"), AddressError::BadPort { .. }));
        assert!(matches!(err("tcpout:h:port"), AddressError::BadPort { .. }));
        assert!(matches!(err("serial:/dev/ttyS0:fast"), AddressError::BadBaud { .. }));
        assert!(matches!(err("/dev/ttyS0:0"), AddressError::BadBaud { .. }));
        assert!(matches!(err("COM3:"), AddressError::BadBaud { .. }));
        assert!(matches!(err("tcpin::5760"), AddressError::EmptyHost(_)));
        assert!(matches!(err("serial::57600"), AddressError::EmptyHost(_)));
        for e in [err("127.0.0.1"), err("udq:1:2"), err("tcp:h:x"), err("serial:/dev/x:fast")] {
            let text = e.to_string();
            for form in ["tcp:HOST:PORT", "tcpin:", "udp:HOST:PORT", "udpout:", "/dev/DEVICE,BAUD", "serial:DEVICE", "COM3"] {
                assert!(text.contains(form), "{text:?} lacks {form}");
            }
        }
    }
}

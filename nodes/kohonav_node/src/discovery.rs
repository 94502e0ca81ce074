//! ROS 2's discovery environment, read as rcl (Kilted) reads it: `ROS_AUTOMATIC_DISCOVERY_RANGE`
//! and `ROS_STATIC_PEERS` (`ROS_DOMAIN_ID` is [`crate::names::default_domain`]), applied to the
//! rustdds participant.
//!
//! | `ROS_AUTOMATIC_DISCOVERY_RANGE` | rcl + rmw (Fast DDS, Cyclone DDS) | a kohonav participant (rustdds 0.15.1) |
//! |---|---|---|
//! | unset or empty | LOCALHOST | LOCALHOST (the project's default) |
//! | `LOCALHOST` | this host only (and the static peers) | announces and multicasts on 127.0.0.1 only, SPDP also to 127.0.0.1's well-known ports; with a static peer on another host it announces every interface's address (multicast still on 127.0.0.1 only) |
//! | `SUBNET` | multicast on the network | every interface, as `--network` |
//! | `SYSTEM_DEFAULT` | the DDS's own default, static peers ignored | rustdds's defaults: every interface; static peers ignored |
//! | `OFF` | no discovery, static peers ignored | announces no address, joins no multicast group, sends SPDP nowhere; static peers ignored |
//! | anything else | a warning, then LOCALHOST | an error |
//!
//! `ROS_STATIC_PEERS` is a `;`-separated list of addresses or host names. With LOCALHOST and
//! SUBNET each becomes an initial peer of the participant (the vendored rustdds's
//! `DomainParticipantBuilder::with_initial_peers`, vendor/PATCHES.md 13): SPDP goes to its first
//! IPv4 address at the ports of participant ids 0..32, as rmw_fastrtps adds a peer without a
//! port to Fast DDS's `initialPeersList`. With LOCALHOST and a peer on another host (not
//! 127.0.0.0/8, `localhost` or a name that resolves only to those), the participant announces
//! the unicast address of every interface, so that the peer can answer, while it multicasts on
//! 127.0.0.1 only (vendor/PATCHES.md 15): as rmw_fastrtps, whose LOCALHOST participant has no
//! multicast locator and a UDP transport without an interface whitelist, its initial peers
//! 127.0.0.1 and the static peers. Such a participant says so in a warning at start-up.
//!
//! What OFF cannot do with rustdds 0.15.1: refuse a peer that contacts it. Its unicast sockets
//! still bind 0.0.0.0, and an SPDP announcement that reaches them (a LOCALHOST peer probing
//! 127.0.0.1's ports) is answered, as rustdds answers every new participant; rmw_fastrtps
//! limits such a participant to itself (`allocation().participants.maximum = 1`).

use std::net::{IpAddr, ToSocketAddrs};

use rustdds::DomainParticipantBuilder;
use thiserror::Error;

pub const RANGE_VAR: &str = "ROS_AUTOMATIC_DISCOVERY_RANGE";
pub const PEERS_VAR: &str = "ROS_STATIC_PEERS";

/// rcl's `RMW_DISCOVERY_OPTIONS_STATIC_PEERS_MAX_LENGTH` less the terminating NUL.
const MAX_PEER_LEN: usize = 255;

/// rmw's automatic discovery range.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Range {
    Off,
    Localhost,
    Subnet,
    SystemDefault,
}

impl Range {
    /// rcl's names; `None` (unset) and `""` are LOCALHOST.
    pub fn parse(value: Option<&str>) -> Result<Range, DiscoveryError> {
        match value.unwrap_or("") {
            "" | "LOCALHOST" => Ok(Range::Localhost),
            "OFF" => Ok(Range::Off),
            "SUBNET" => Ok(Range::Subnet),
            "SYSTEM_DEFAULT" => Ok(Range::SystemDefault),
            other => Err(DiscoveryError::InvalidRange(other.to_string())),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Range::Off => "OFF",
            Range::Localhost => "LOCALHOST",
            Range::Subnet => "SUBNET",
            Range::SystemDefault => "SYSTEM_DEFAULT",
        }
    }

    /// Whether the participant uses every network interface.
    pub fn opens_network(self) -> bool {
        matches!(self, Range::Subnet | Range::SystemDefault)
    }
}

#[derive(Debug, Error, PartialEq, Eq)]
pub enum DiscoveryError {
    #[error(
        "{RANGE_VAR}={0:?} is not a discovery range: use SUBNET, LOCALHOST, OFF or SYSTEM_DEFAULT (unset: LOCALHOST)"
    )]
    InvalidRange(String),
    #[error("{PEERS_VAR}: {peer:?} {why}")]
    InvalidPeer { peer: String, why: String },
}

/// The discovery environment of a process.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Discovery {
    pub range: Range,
    /// The static peers as given (with LOCALHOST, all on this host).
    pub static_peers: Vec<String>,
    /// The IPv4 address of each static peer (its first one).
    pub peer_addrs: Vec<IpAddr>,
    /// The static peers that are not on this host.
    pub remote_peers: Vec<String>,
}

impl Discovery {
    /// From `ROS_AUTOMATIC_DISCOVERY_RANGE` and `ROS_STATIC_PEERS`.
    pub fn from_env() -> Result<Discovery, DiscoveryError> {
        let range = std::env::var(RANGE_VAR).ok();
        let peers = std::env::var(PEERS_VAR).ok();
        Discovery::parse(range.as_deref(), peers.as_deref())
    }

    /// From the two variables' values (`None`: unset).
    pub fn parse(range: Option<&str>, peers: Option<&str>) -> Result<Discovery, DiscoveryError> {
        let range = Range::parse(range)?;
        let mut static_peers = Vec::new();
        let mut peer_addrs = Vec::new();
        let mut remote_peers = Vec::new();
        // rcutils_split drops empty tokens.
        for peer in peers.unwrap_or("").split(';').filter(|p| !p.is_empty()) {
            let (addr, on_this_host) = check_peer(peer)?;
            peer_addrs.push(addr);
            static_peers.push(peer.to_string());
            if !on_this_host {
                remote_peers.push(peer.to_string());
            }
        }
        Ok(Discovery {
            range,
            static_peers,
            peer_addrs,
            remote_peers,
        })
    }

    /// LOCALHOST with a static peer on another host: multicast on 127.0.0.1, the unicast
    /// address of every interface announced.
    pub fn announces_every_interface_to_peers(&self) -> bool {
        self.range == Range::Localhost && !self.remote_peers.is_empty()
    }

    /// Where a participant built by [`Discovery::builder`] looks for peers, in words, for the
    /// lines that say it found none: `discovery LOCALHOST (127.0.0.1 only), no static peers`.
    pub fn describe(&self, open_network: bool) -> String {
        let range = self.range.name();
        let reach = match self.range {
            Range::Subnet | Range::SystemDefault => format!("discovery {range} (every interface)"),
            _ if open_network => format!("discovery {range}, every interface (--network)"),
            Range::Off => format!("discovery {range} (finds no peer)"),
            Range::Localhost if self.announces_every_interface_to_peers() => format!(
                "discovery {range} (multicast on 127.0.0.1, every interface's address announced to static peers on other hosts)"
            ),
            Range::Localhost => format!("discovery {range} (127.0.0.1 only)"),
        };
        let peers = if self.static_peers.is_empty() {
            "no static peers".to_string()
        } else if matches!(self.range, Range::Localhost | Range::Subnet) {
            format!("static peers {}", self.static_peers.join(";"))
        } else {
            format!("static peers ignored with {range}")
        };
        format!("{reach}, {peers}")
    }

    /// The participant builder for `domain`: `open_network` (`--network`) uses every
    /// interface whatever the range says.
    pub fn builder(&self, domain: u16, open_network: bool) -> DomainParticipantBuilder {
        let builder = DomainParticipantBuilder::new(domain);
        if !self.static_peers.is_empty() && matches!(self.range, Range::Off | Range::SystemDefault)
        {
            log::warn!(
                "{PEERS_VAR} is ignored with {RANGE_VAR}={} (as rcl ignores it)",
                self.range.name()
            );
        }
        // rcl passes the static peers with LOCALHOST and SUBNET only.
        let builder = if matches!(self.range, Range::Localhost | Range::Subnet) {
            builder.with_initial_peers(self.peer_addrs.iter().copied())
        } else {
            builder
        };
        if open_network || self.range.opens_network() {
            return builder;
        }
        match self.range {
            Range::Off => {
                log::info!(
                    "{RANGE_VAR}=OFF: this participant announces no address and sends no discovery; it finds no peer"
                );
                builder
                    .with_only_networks(std::iter::empty::<IpAddr>())
                    .same_host_loopback(false)
            }
            Range::Localhost if self.announces_every_interface_to_peers() => builder
                .with_multicast_networks([IpAddr::V4(std::net::Ipv4Addr::LOCALHOST)])
                .same_host_loopback(true),
            _ => builder
                .with_only_networks([IpAddr::V4(std::net::Ipv4Addr::LOCALHOST)])
                .same_host_loopback(true),
        }
    }
}

/// A static peer kohonav can honour (an address or a name): its IPv4 address, and whether it
/// is on this host.
fn check_peer(peer: &str) -> Result<(IpAddr, bool), DiscoveryError> {
    let invalid = |why: &str| {
        Err(DiscoveryError::InvalidPeer {
            peer: peer.to_string(),
            why: why.to_string(),
        })
    };
    if peer.len() > MAX_PEER_LEN {
        return invalid("is longer than 255 characters");
    }
    if peer.trim() != peer || peer.contains(char::is_whitespace) {
        return invalid("contains white space (entries are separated by ';')");
    }
    let addrs: Vec<IpAddr> = match peer.parse::<IpAddr>() {
        Ok(ip) => vec![ip],
        Err(_) if peer.eq_ignore_ascii_case("localhost") => {
            return Ok((IpAddr::V4(std::net::Ipv4Addr::LOCALHOST), true));
        }
        Err(_) => match (peer, 0).to_socket_addrs() {
            Ok(a) => a.map(|s| s.ip()).collect(),
            Err(e) => return invalid(&format!("is neither an IP address nor a known host ({e})")),
        },
    };
    // rustdds' unicast transport is IPv4 only: ::1 is not reachable either.
    let on_this_host = |ip: &IpAddr| matches!(ip, IpAddr::V4(v4) if v4.is_loopback());
    let local = !addrs.is_empty() && addrs.iter().all(on_this_host);
    // As rmw_fastrtps: the first IPv4 address.
    match addrs.iter().find(|ip| ip.is_ipv4()) {
        Some(ip) if !ip.is_unspecified() => Ok((*ip, local)),
        _ => invalid("has no IPv4 address (kohonav's DDS unicast is IPv4 only)"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn describe_says_range_and_static_peers() {
        let d = |r: Option<&str>, p: Option<&str>| Discovery::parse(r, p).unwrap();
        assert_eq!(
            d(None, None).describe(false),
            "discovery LOCALHOST (127.0.0.1 only), no static peers"
        );
        assert_eq!(
            d(Some("SUBNET"), Some("127.0.0.1;localhost")).describe(false),
            "discovery SUBNET (every interface), static peers 127.0.0.1;localhost"
        );
        assert_eq!(
            d(Some("OFF"), Some("127.0.0.1")).describe(false),
            "discovery OFF (finds no peer), static peers ignored with OFF"
        );
        assert_eq!(
            d(None, None).describe(true),
            "discovery LOCALHOST, every interface (--network), no static peers"
        );
        assert_eq!(
            d(Some("SUBNET"), None).describe(true),
            "discovery SUBNET (every interface), no static peers"
        );
    }

    #[test]
    fn ranges_as_rcl_names_them() {
        for (v, r) in [
            (None, Range::Localhost),
            (Some(""), Range::Localhost),
            (Some("LOCALHOST"), Range::Localhost),
            (Some("OFF"), Range::Off),
            (Some("SUBNET"), Range::Subnet),
            (Some("SYSTEM_DEFAULT"), Range::SystemDefault),
        ] {
            assert_eq!(Range::parse(v).unwrap(), r, "{v:?}");
        }
        // rcl compares exactly: a lower-case or padded name is not a range.
        for bad in ["localhost", "subnet ", "ON", "1"] {
            let e = Range::parse(Some(bad)).unwrap_err();
            assert_eq!(e, DiscoveryError::InvalidRange(bad.into()));
            assert!(
                e.to_string()
                    .contains("SUBNET, LOCALHOST, OFF or SYSTEM_DEFAULT")
            );
        }
        assert!(Range::Subnet.opens_network() && Range::SystemDefault.opens_network());
        assert!(!Range::Localhost.opens_network() && !Range::Off.opens_network());
    }

    #[test]
    fn static_peers_here_and_on_other_hosts() {
        let d = Discovery::parse(Some("OFF"), Some("127.0.0.1;;localhost;127.0.0.2;")).unwrap();
        assert_eq!(d.range, Range::Off);
        assert_eq!(d.static_peers, ["127.0.0.1", "localhost", "127.0.0.2"]);
        assert!(
            Discovery::parse(None, None)
                .unwrap()
                .static_peers
                .is_empty()
        );
        // LOCALHOST: a peer on another host is an initial peer too, and every interface's
        // address is announced (multicast stays on 127.0.0.1).
        let d = Discovery::parse(None, Some("10.1.2.3;127.0.0.1")).unwrap();
        assert_eq!(d.remote_peers, ["10.1.2.3"]);
        assert!(d.announces_every_interface_to_peers());
        assert_eq!(
            d.describe(false),
            "discovery LOCALHOST (multicast on 127.0.0.1, every interface's address announced to \
             static peers on other hosts), static peers 10.1.2.3;127.0.0.1"
        );
        let local = Discovery::parse(None, Some("localhost;127.0.0.2")).unwrap();
        assert!(local.remote_peers.is_empty() && !local.announces_every_interface_to_peers());
        let subnet = Discovery::parse(Some("SUBNET"), Some("10.1.2.3")).unwrap();
        assert!(!subnet.announces_every_interface_to_peers());
        // SUBNET: peers on other hosts are initial peers; IPv4 only.
        let d = Discovery::parse(Some("SUBNET"), Some("10.1.2.3;localhost;192.168.0.7")).unwrap();
        assert_eq!(
            d.peer_addrs,
            ["10.1.2.3", "127.0.0.1", "192.168.0.7"].map(|a| a.parse::<IpAddr>().unwrap())
        );
        for bad in ["::1", "0.0.0.0"] {
            assert!(
                matches!(
                    Discovery::parse(Some("SUBNET"), Some(bad)),
                    Err(DiscoveryError::InvalidPeer { .. })
                ),
                "{bad}"
            );
        }
        for bad in ["127.0.0.1 ", "a b", &"x".repeat(300)] {
            assert!(
                matches!(
                    Discovery::parse(None, Some(bad)),
                    Err(DiscoveryError::InvalidPeer { .. })
                ),
                "{bad}"
            );
        }
    }
}

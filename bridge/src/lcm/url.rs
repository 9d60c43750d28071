//! `udpm://` LCM URLs: `udpm://GROUP:PORT?ttl=N&recv_buf_size=N`, the `LCM_DEFAULT_URL`
//! environment variable and liblcm's default `udpm://239.255.76.67:7667?ttl=0`.

use std::net::{Ipv4Addr, SocketAddrV4};

use thiserror::Error;

/// liblcm's default URL: multicast group 239.255.76.67, port 7667, TTL 0 (stays on the host).
pub const DEFAULT_URL: &str = "udpm://239.255.76.67:7667?ttl=0";

/// The environment variable liblcm reads when no URL is given.
pub const URL_ENV: &str = "LCM_DEFAULT_URL";

/// A parsed `udpm://` URL.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LcmUrl {
    /// Multicast group and UDP port.
    pub group: SocketAddrV4,
    /// Multicast TTL: 0 keeps traffic on this host, 1 reaches the lab subnet.
    pub ttl: u8,
    /// SO_RCVBUF for the receive socket, bytes; `None` keeps the kernel default.
    pub recv_buf_size: Option<usize>,
}

/// Why a URL was refused.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum UrlError {
    /// Only `udpm` is implemented.
    #[error("unsupported LCM provider {0:?} (only udpm:// is supported)")]
    Provider(String),
    /// No `://`.
    #[error("not an LCM URL: {0:?}")]
    Syntax(String),
    /// The address is not an IPv4 multicast `GROUP:PORT`.
    #[error("bad udpm address {0:?}: need an IPv4 multicast group and a port")]
    Address(String),
    /// An option has a bad value or is unknown.
    #[error("bad udpm option {0:?}")]
    Option(String),
}

impl Default for LcmUrl {
    fn default() -> Self {
        Self {
            group: SocketAddrV4::new(Ipv4Addr::new(239, 255, 76, 67), 7667),
            ttl: 0,
            recv_buf_size: None,
        }
    }
}

impl LcmUrl {
    /// Parses `udpm://GROUP[:PORT][?ttl=N&recv_buf_size=N]`. An empty network part means the
    /// default group and port, as in liblcm. `transmit_only` is accepted and ignored (liblcm
    /// calls it obsolete); unknown options are refused rather than silently ignored.
    pub fn parse(url: &str) -> Result<Self, UrlError> {
        let (provider, rest) = url
            .split_once("://")
            .ok_or_else(|| UrlError::Syntax(url.into()))?;
        if provider != "udpm" {
            return Err(UrlError::Provider(provider.into()));
        }
        let (network, options) = rest.split_once('?').unwrap_or((rest, ""));
        let mut out = Self::default();
        if !network.is_empty() {
            let (host, port) = match network.split_once(':') {
                Some((h, p)) => (
                    h,
                    p.parse::<u16>()
                        .map_err(|_| UrlError::Address(network.into()))?,
                ),
                None => (network, out.group.port()),
            };
            let ip: Ipv4Addr = host
                .parse()
                .map_err(|_| UrlError::Address(network.into()))?;
            if !ip.is_multicast() {
                return Err(UrlError::Address(network.into()));
            }
            out.group = SocketAddrV4::new(ip, port);
        }
        for opt in options.split('&').filter(|o| !o.is_empty()) {
            let (k, v) = opt.split_once('=').unwrap_or((opt, ""));
            match k {
                "ttl" => out.ttl = v.parse().map_err(|_| UrlError::Option(opt.into()))?,
                "recv_buf_size" => {
                    out.recv_buf_size = Some(v.parse().map_err(|_| UrlError::Option(opt.into()))?);
                }
                "transmit_only" => {}
                _ => return Err(UrlError::Option(opt.into())),
            }
        }
        Ok(out)
    }

    /// The URL in `LCM_DEFAULT_URL` if set, else [`DEFAULT_URL`].
    pub fn from_env() -> Result<Self, UrlError> {
        match std::env::var(URL_ENV) {
            Ok(u) if !u.is_empty() => Self::parse(&u),
            _ => Ok(Self::default()),
        }
    }
}

impl std::fmt::Display for LcmUrl {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "udpm://{}?ttl={}", self.group, self.ttl)?;
        if let Some(n) = self.recv_buf_size {
            write!(f, "&recv_buf_size={n}")?;
        }
        Ok(())
    }
}

impl std::str::FromStr for LcmUrl {
    type Err = UrlError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::parse(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_default_and_options() {
        assert_eq!(LcmUrl::parse(DEFAULT_URL).unwrap(), LcmUrl::default());
        let u = LcmUrl::parse("udpm://239.255.76.68:7700?ttl=1&recv_buf_size=4194304").unwrap();
        assert_eq!(u.group, "239.255.76.68:7700".parse().unwrap());
        assert_eq!((u.ttl, u.recv_buf_size), (1, Some(4194304)));
        assert_eq!(LcmUrl::parse(&u.to_string()).unwrap(), u);
        assert_eq!(LcmUrl::parse("udpm://").unwrap(), LcmUrl::default());
        assert_eq!(
            LcmUrl::parse("udpm://239.1.2.3").unwrap().group.port(),
            7667
        );
    }

    #[test]
    fn refuses_what_it_cannot_honour() {
        assert!(matches!(
            LcmUrl::parse("file:///tmp/x.lcmlog"),
            Err(UrlError::Provider(_))
        ));
        assert!(matches!(
            LcmUrl::parse("udpm://127.0.0.1:7667"),
            Err(UrlError::Address(_))
        ));
        assert!(matches!(
            LcmUrl::parse("udpm://239.1.2.3:99999"),
            Err(UrlError::Address(_))
        ));
        assert!(matches!(
            LcmUrl::parse("udpm://239.1.2.3:1?ttl=300"),
            Err(UrlError::Option(_))
        ));
        assert!(matches!(
            LcmUrl::parse("udpm://239.1.2.3:1?speed=2"),
            Err(UrlError::Option(_))
        ));
        assert!(matches!(
            LcmUrl::parse("239.1.2.3"),
            Err(UrlError::Syntax(_))
        ));
    }
}

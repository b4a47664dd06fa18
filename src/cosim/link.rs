//! The choice of transport: a server's ports (`open_server`) and a client's [`Link`] on
//! iceoryx2 ([`super::transport`]) or zenoh (`super::zenoh_link`, feature `zenoh`). Both
//! transports sit below this module; neither knows the other.

use std::time::Duration;

use super::protocol::{Request, Response};
use super::transport::{
    ClientLink, ServerPorts, ServerTransport, TransportConfig, TransportError, TransportKind,
    WaitMode,
};

/// Opens the server side of `instance` on the configured transport.
///
/// # Errors
/// Bad instance name, a transport this build lacks, or the transport's failures.
pub(crate) fn open_server(
    config: &TransportConfig,
    instance: &str,
) -> Result<Box<dyn ServerTransport>, TransportError> {
    config.check()?;
    match config.kind {
        TransportKind::Iceoryx2 => Ok(Box::new(ServerPorts::open(instance)?)),
        #[cfg(feature = "zenoh")]
        TransportKind::Zenoh => Ok(Box::new(super::zenoh_link::ZenohServer::open(
            instance,
            super::zenoh_link::ConfigSource::File(config.zenoh_config.as_deref()),
        )?)),
        #[cfg(not(feature = "zenoh"))]
        TransportKind::Zenoh => unreachable!("checked by TransportConfig::check"),
    }
}

/// A client's link to a server on either transport.
#[derive(Debug)]
pub enum Link {
    /// iceoryx2 shared memory.
    Iceoryx2(Box<ClientLink>),
    /// zenoh.
    #[cfg(feature = "zenoh")]
    Zenoh(Box<super::zenoh_link::ZenohLink>),
}

impl Link {
    /// Opens the client side of `instance` on the configured transport.
    ///
    /// # Errors
    /// Bad instance name, a transport this build lacks, or the transport's failures.
    pub fn open(
        config: &TransportConfig,
        instance: &str,
        wait: WaitMode,
        timeout: Duration,
    ) -> Result<Self, TransportError> {
        config.check()?;
        match config.kind {
            TransportKind::Iceoryx2 => Ok(Self::Iceoryx2(Box::new(ClientLink::open(
                instance, wait, timeout,
            )?))),
            #[cfg(feature = "zenoh")]
            TransportKind::Zenoh => Ok(Self::Zenoh(Box::new(super::zenoh_link::ZenohLink::open(
                instance,
                config.zenoh_config.as_deref(),
                wait,
                timeout,
            )?))),
            #[cfg(not(feature = "zenoh"))]
            TransportKind::Zenoh => unreachable!("checked by TransportConfig::check"),
        }
    }

    /// Waits until a server listens to the request service.
    ///
    /// # Errors
    /// [`TransportError::Timeout`] if none appears within `timeout`.
    pub fn wait_for_server(&self, timeout: Duration) -> Result<(), TransportError> {
        match self {
            Self::Iceoryx2(l) => l.wait_for_server(timeout),
            #[cfg(feature = "zenoh")]
            Self::Zenoh(l) => l.wait_for_server(timeout),
        }
    }

    /// Whether a server listens to the request service now.
    ///
    /// # Errors
    /// Transport failures (zenoh).
    pub fn server_ready(&self) -> Result<bool, TransportError> {
        match self {
            Self::Iceoryx2(l) => Ok(l.server_ready()),
            #[cfg(feature = "zenoh")]
            Self::Zenoh(l) => l.server_ready(),
        }
    }

    /// Sends `request` (with a fresh sequence number) and waits for the matching response.
    ///
    /// # Errors
    /// [`TransportError::Timeout`] if no answer arrives within the timeout.
    pub fn round_trip(&mut self, request: &Request) -> Result<&Response, TransportError> {
        match self {
            Self::Iceoryx2(l) => l.round_trip(request),
            #[cfg(feature = "zenoh")]
            Self::Zenoh(l) => l.round_trip(request),
        }
    }
}

impl super::vehicle_client::Exchange for Link {
    type Error = TransportError;
    fn exchange(&mut self, request: &Request) -> Result<&Response, TransportError> {
        self.round_trip(request)
    }
}

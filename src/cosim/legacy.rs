//! Answers clients of protocol 2 with a readable VERSION_MISMATCH.
//!
//! A protocol-2 client opens `railtrack/<instance>/request` with the payload type
//! `railtrack_cosim_request_v2` (5 448 bytes) and waits on
//! `railtrack/<instance>/response/<its id>` for `railtrack_cosim_response_v2` (71 920 bytes).
//! Protocol 3 lives on other service names (`…/v3/…`), so neither can disturb the other; a
//! server also opens the protocol-2 names and answers every request there with status
//! VERSION_MISMATCH and a text that says what to do. When those names are held with yet other
//! types (a protocol-1 client) the server goes on without this answerer.

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;

use super::protocol::{status, wait, PROTOCOL_VERSION};
use super::transport::{open_event, retry_transient, TransportError};

type Ipc = ipc::Service;

const REQUEST_V2_BYTES: usize = 5448;
const RESPONSE_V2_BYTES: usize = 71920;
/// Offset of `wait` in a protocol-2 request, of `wait` and `message` in its response.
const REQUEST_V2_WAIT: usize = 68;
const RESPONSE_V2_WAIT: usize = 76;
const RESPONSE_V2_MESSAGE: usize = RESPONSE_V2_BYTES - 160;

/// A protocol-2 request, as bytes.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("railtrack_cosim_request_v2")]
#[repr(C)]
struct RequestV2 {
    words: [u64; REQUEST_V2_BYTES / 8],
}

/// A protocol-2 response, as bytes.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("railtrack_cosim_response_v2")]
#[repr(C)]
struct ResponseV2 {
    words: [u64; RESPONSE_V2_BYTES / 8],
}

fn pubsub<T: std::fmt::Debug + ZeroCopySend>(
    node: &Node<Ipc>,
    name: &str,
) -> Result<PubSubFactory<Ipc, T, ()>, TransportError> {
    let name: ServiceName = name
        .try_into()
        .map_err(|e| TransportError::Iceoryx(format!("service name: {e:?}")))?;
    retry_transient("open protocol-2 service", || {
        node.service_builder(&name)
            .publish_subscribe::<T>()
            .max_publishers(4)
            .max_subscribers(4)
            .history_size(0)
            .subscriber_max_buffer_size(4)
            .open_or_create()
    })
}

/// The protocol-2 request service of an instance and its answerer.
pub(crate) struct LegacyAnswerer {
    instance: String,
    _service: PubSubFactory<Ipc, RequestV2, ()>,
    subscriber: Subscriber<Ipc, RequestV2, ()>,
    text: String,
    /// The answer ports of each protocol-2 client, kept while it is there (a publisher that
    /// left at once could take its answer with it).
    answers: std::collections::HashMap<u128, Answer>,
}

struct Answer {
    _service: PubSubFactory<Ipc, ResponseV2, ()>,
    publisher: Publisher<Ipc, ResponseV2, ()>,
}

impl LegacyAnswerer {
    /// Opens the protocol-2 request service of `instance`.
    ///
    /// # Errors
    /// The service is held with other types, or iceoryx2 failed.
    pub fn open(node: &Node<Ipc>, instance: &str) -> Result<Self, TransportError> {
        let service = pubsub::<RequestV2>(node, &format!("railtrack/{instance}/request"))?;
        let subscriber = service
            .subscriber_builder()
            .create()
            .map_err(|e| TransportError::Iceoryx(format!("subscriber: {e:?}")))?;
        Ok(Self {
            instance: instance.to_string(),
            _service: service,
            subscriber,
            answers: std::collections::HashMap::new(),
            // A protocol-2 client shows at most 159 bytes: what to do comes first.
            text: format!(
                "protocol 2 client, protocol {PROTOCOL_VERSION} server: rebuild the client \
                 against interfaces/ of this release (services railtrack/{instance}/v3/…)"
            ),
        })
    }

    /// Closes the answer ports of protocol-2 clients that left (idle housekeeping).
    pub fn forget_gone(&mut self) {
        if self.answers.is_empty() {
            return;
        }
        let mut present = std::collections::HashSet::new();
        self._service.dynamic_config().list_publishers(|p| {
            present.insert(p.publisher_id.value());
            CallbackProgression::Continue
        });
        self.answers.retain(|id, _| present.contains(id));
    }

    /// Answers every waiting protocol-2 request (nothing to allocate when none waits); the
    /// number answered.
    pub fn answer_waiting(&mut self, node: &Node<Ipc>) -> usize {
        let mut answered = 0;
        while let Ok(Some(sample)) = self.subscriber.receive() {
            let client = sample.header().publisher_id().value();
            let req: &[u8] = bytemuck::cast_slice(&sample.payload().words);
            if self.answer(node, client, req).is_ok() {
                answered += 1;
            }
        }
        answered
    }

    fn answer(&mut self, node: &Node<Ipc>, client: u128, req: &[u8]) -> Result<(), TransportError> {
        let ice = |what: &'static str| {
            move |e: &dyn std::fmt::Debug| TransportError::Iceoryx(format!("{what}: {e:?}"))
        };
        if !self.answers.contains_key(&client) {
            let service = pubsub::<ResponseV2>(
                node,
                &format!("railtrack/{}/response/{client:032x}", self.instance),
            )?;
            let publisher = service
                .publisher_builder()
                .create()
                .map_err(|e| ice("publisher")(&e))?;
            self.answers.insert(
                client,
                Answer {
                    _service: service,
                    publisher,
                },
            );
        }
        let publisher = &self.answers[&client].publisher;
        let mut sample = publisher.loan_uninit().map_err(|e| ice("loan")(&e))?;
        let out = sample.payload_mut().write(ResponseV2 {
            words: [0; RESPONSE_V2_BYTES / 8],
        });
        let b: &mut [u8] = bytemuck::cast_slice_mut(&mut out.words);
        b[0..4].copy_from_slice(&PROTOCOL_VERSION.to_ne_bytes());
        b[4..16].copy_from_slice(&req[4..16]); // kind, sequence
        b[36..40].copy_from_slice(&status::VERSION_MISMATCH.to_ne_bytes());
        b[RESPONSE_V2_WAIT..RESPONSE_V2_WAIT + 4].copy_from_slice(&wait::BLOCK.to_ne_bytes());
        let text = self.text.as_bytes();
        let n = text.len().min(159);
        b[RESPONSE_V2_MESSAGE..RESPONSE_V2_MESSAGE + n].copy_from_slice(&text[..n]);
        // SAFETY: the payload was fully initialized by the `write` above.
        let sample = unsafe { sample.assume_init() };
        sample.send().map_err(|e| ice("send")(&e))?;
        let client_wait = u32::from_ne_bytes(
            req[REQUEST_V2_WAIT..REQUEST_V2_WAIT + 4]
                .try_into()
                .unwrap_or([0; 4]),
        );
        if client_wait != wait::BUSY {
            let name: ServiceName =
                format!("railtrack/{}/response_event/{client:032x}", self.instance)
                    .as_str()
                    .try_into()
                    .map_err(|e| ice("service name")(&e))?;
            let event = open_event(node, &name)?;
            let notifier = event
                .notifier_builder()
                .create()
                .map_err(|e| ice("notifier")(&e))?;
            notifier.notify().map_err(|e| ice("notify")(&e))?;
        }
        Ok(())
    }
}

//! One DDS participant as a ROS 2 node: typed publications and subscriptions on tagnav's
//! CDR structs.
//!
//! A sample's bytes are the message's CDR with the encapsulation header taken off (RTPS
//! puts the representation identifier in the serialized payload's own header): writing,
//! `to_cdr(m)[4..]` with identifier `CDR_LE`; reading, the identifier tells the byte order
//! and the codec gets the header back (`00 01 00 00` or `00 00 00 00`).

use crate::discovery::{
    Gid, GidSize, NodeEntitiesInfo, ParticipantEntitiesInfo, DISCOVERY_TOPIC, DISCOVERY_TYPE,
};
use crate::names::{dds_topic_name, dds_type_name, resolve_name};
use crate::qos::QosProfile;
use crate::RosError;
use rustdds::no_key::{
    DataReader, DataWriter, DefaultDecoder, DeserializerAdapter, SerializerAdapter,
};
use rustdds::{
    DomainParticipant, DomainParticipantBuilder, Publisher, RTPSEntity, RepresentationIdentifier,
    Subscriber, TopicKind,
};
use std::marker::PhantomData;
use std::time::Instant;
use tagnav_io::ros::{from_cdr, to_cdr, RosMessage};

/// Largest domain id RTPS's default port mapping allows (`7400 + 250 * domain` below
/// 65535 with room for the participants' ports): 232, as ROS 2 documents.
pub const MAX_DOMAIN_ID: u16 = 232;

/// Where the node lives on the DDS network.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct NodeConfig {
    /// The DDS domain (`ROS_DOMAIN_ID`).
    pub domain: u16,
    /// The namespace relative topic names resolve under (`""`: the root).
    pub namespace: String,
    /// The only network interfaces (by address) used for discovery and data; empty: all.
    /// `[127.0.0.1]` keeps the node on this machine.
    pub interfaces: Vec<std::net::IpAddr>,
}

/// The payload a sample carries: CDR bytes without the encapsulation header.
#[derive(Debug, Clone)]
pub struct CdrBody {
    bytes: Vec<u8>,
    big_endian: bool,
}

/// RustDDS's adapter for [`CdrBody`]: the bytes go through as they are.
pub struct CdrBodyAdapter;

/// The codec error of a raw adapter (it never fails).
#[derive(Debug, thiserror::Error)]
#[error("raw CDR adapter")]
pub struct RawError;

impl SerializerAdapter<CdrBody> for CdrBodyAdapter {
    type Error = RawError;
    fn output_encoding() -> RepresentationIdentifier {
        RepresentationIdentifier::CDR_LE
    }
    fn to_bytes(value: &CdrBody) -> Result<rustdds::bytes::Bytes, RawError> {
        Ok(rustdds::bytes::Bytes::copy_from_slice(&value.bytes))
    }
}

const ENCODINGS: [RepresentationIdentifier; 2] = [
    RepresentationIdentifier::CDR_LE,
    RepresentationIdentifier::CDR_BE,
];

impl DeserializerAdapter<CdrBody> for CdrBodyAdapter {
    type Error = RawError;
    type Decoded = CdrBody;
    fn supported_encodings() -> &'static [RepresentationIdentifier] {
        &ENCODINGS
    }
    fn transform_decoded(decoded: CdrBody) -> CdrBody {
        decoded
    }
}

/// Decodes a payload into a [`CdrBody`].
#[derive(Clone, Copy)]
pub struct CdrBodyDecoder;

impl<'de> rustdds::no_key::Decode<'de, CdrBody> for CdrBodyDecoder {
    type Error = RawError;
    fn decode_bytes(
        self,
        input_bytes: &'de [u8],
        encoding: RepresentationIdentifier,
    ) -> Result<CdrBody, RawError> {
        Ok(CdrBody {
            bytes: input_bytes.to_vec(),
            big_endian: encoding == RepresentationIdentifier::CDR_BE,
        })
    }
}

impl DefaultDecoder<CdrBody> for CdrBodyAdapter {
    type Decoder = CdrBodyDecoder;
    const DECODER: CdrBodyDecoder = CdrBodyDecoder;
}

/// A ROS 2 node: one DDS participant, its publisher and subscriber.
pub struct Node {
    participant: DomainParticipant,
    publisher: Publisher,
    subscriber: Subscriber,
    config: NodeConfig,
    /// The gids of the readers and writers made so far (for [`Node::announce`]).
    readers: std::cell::RefCell<Vec<Gid>>,
    writers: std::cell::RefCell<Vec<Gid>>,
    /// The `ros_discovery_info` writer, once announced.
    discovery: Option<DataWriter<CdrBody, CdrBodyAdapter>>,
}

/// A topic tagnav publishes, typed by its message.
pub struct Publication<M: RosMessage> {
    writer: DataWriter<CdrBody, CdrBodyAdapter>,
    topic: String,
    matched: std::cell::Cell<usize>,
    _type: PhantomData<M>,
}

/// A topic tagnav subscribes to, typed by its message.
pub struct Subscription<M: RosMessage> {
    reader: DataReader<CdrBody, CdrBodyAdapter>,
    topic: String,
    _type: PhantomData<M>,
}

/// A sample taken from a [`Subscription`].
#[derive(Debug, Clone)]
pub struct Received<M> {
    /// The message.
    pub message: M,
    /// When this process took it.
    pub taken: Instant,
}

fn create_err(what: impl Into<String>) -> impl FnOnce(rustdds::dds::CreateError) -> RosError {
    let what = what.into();
    move |e| RosError::Create {
        what,
        reason: format!("{e:?}"),
    }
}

impl Node {
    /// Joins the DDS domain of `config`.
    pub fn new(config: NodeConfig) -> Result<Node, RosError> {
        if config.domain > MAX_DOMAIN_ID {
            return Err(RosError::Domain {
                domain: config.domain,
                max: MAX_DOMAIN_ID,
            });
        }
        // the namespace is checked once here, so topics fail only on their own names
        resolve_name(&config.namespace, "x")?;
        let mut builder = DomainParticipantBuilder::new(config.domain);
        if !config.interfaces.is_empty() {
            builder = builder.with_only_networks(config.interfaces.clone());
        }
        let participant = builder.build().map_err(create_err("participant"))?;
        let qos = QosProfile::Default.policies();
        let publisher = participant
            .create_publisher(&qos)
            .map_err(create_err("publisher"))?;
        let subscriber = participant
            .create_subscriber(&qos)
            .map_err(create_err("subscriber"))?;
        Ok(Node {
            participant,
            publisher,
            subscriber,
            config,
            readers: Default::default(),
            writers: Default::default(),
            discovery: None,
        })
    }

    /// The node's configuration.
    pub fn config(&self) -> &NodeConfig {
        &self.config
    }

    /// The fully qualified name of a topic of this node.
    pub fn resolve(&self, name: &str) -> Result<String, RosError> {
        resolve_name(&self.config.namespace, name)
    }

    fn topic<M: RosMessage>(
        &self,
        name: &str,
        qos: QosProfile,
    ) -> Result<(String, rustdds::Topic), RosError> {
        let resolved = self.resolve(name)?;
        let dds = dds_topic_name(&resolved);
        let topic = self
            .participant
            .create_topic(
                dds.clone(),
                dds_type_name(M::TYPE_NAME)?,
                &qos.policies(),
                TopicKind::NoKey,
            )
            .map_err(create_err(format!("topic {dds}")))?;
        Ok((resolved, topic))
    }

    /// Publishes `M` on `name` with `qos`.
    pub fn publish<M: RosMessage>(
        &self,
        name: &str,
        qos: QosProfile,
    ) -> Result<Publication<M>, RosError> {
        let (resolved, topic) = self.topic::<M>(name, qos)?;
        let writer = self
            .publisher
            .create_datawriter_no_key::<CdrBody, CdrBodyAdapter>(&topic, Some(qos.policies()))
            .map_err(create_err(format!("writer of {resolved}")))?;
        self.writers
            .borrow_mut()
            .push(Gid(RTPSEntity::guid(&writer).to_bytes()));
        Ok(Publication {
            writer,
            topic: resolved,
            matched: std::cell::Cell::new(0),
            _type: PhantomData,
        })
    }

    /// Subscribes to `M` on `name` with `qos`.
    pub fn subscribe<M: RosMessage>(
        &self,
        name: &str,
        qos: QosProfile,
    ) -> Result<Subscription<M>, RosError> {
        let (resolved, topic) = self.topic::<M>(name, qos)?;
        let reader = self
            .subscriber
            .create_datareader_no_key::<CdrBody, CdrBodyAdapter>(&topic, Some(qos.policies()))
            .map_err(create_err(format!("reader of {resolved}")))?;
        self.readers
            .borrow_mut()
            .push(Gid(RTPSEntity::guid(&reader).to_bytes()));
        Ok(Subscription {
            reader,
            topic: resolved,
            _type: PhantomData,
        })
    }
}

impl Node {
    /// Announces the node on `ros_discovery_info` ([`crate::discovery`]) as `name` in the
    /// node's namespace, with every reader and writer made so far, so that `ros2 node
    /// list` shows it; called again after more endpoints, it replaces the announcement.
    pub fn announce(&mut self, name: &str, size: GidSize) -> Result<(), RosError> {
        if self.discovery.is_none() {
            let qos = QosProfile::Latched.policies();
            let topic = self
                .participant
                .create_topic(
                    DISCOVERY_TOPIC.to_string(),
                    DISCOVERY_TYPE.to_string(),
                    &qos,
                    TopicKind::NoKey,
                )
                .map_err(create_err(format!("topic {DISCOVERY_TOPIC}")))?;
            let writer = self
                .publisher
                .create_datawriter_no_key::<CdrBody, CdrBodyAdapter>(&topic, Some(qos))
                .map_err(create_err(format!("writer of {DISCOVERY_TOPIC}")))?;
            self.discovery = Some(writer);
        }
        let ns = self.config.namespace.trim_matches('/');
        let info = ParticipantEntitiesInfo {
            size,
            gid: Gid(RTPSEntity::guid(&self.participant).to_bytes()),
            node_entities_info_seq: vec![NodeEntitiesInfo {
                node_namespace: format!("/{ns}"),
                node_name: name.to_string(),
                reader_gid_seq: self.readers.borrow().clone(),
                writer_gid_seq: self.writers.borrow().clone(),
            }],
        };
        let cdr = info.to_cdr();
        let body = CdrBody {
            bytes: cdr.get(4..).unwrap_or_default().to_vec(),
            big_endian: false,
        };
        match &self.discovery {
            Some(w) => w.write(body, None).map_err(|e| RosError::Write {
                topic: DISCOVERY_TOPIC.to_string(),
                reason: format!("{e:?}"),
            }),
            None => Ok(()),
        }
    }

    /// The participant's GUID, as a gid.
    pub fn gid(&self) -> Gid {
        Gid(RTPSEntity::guid(&self.participant).to_bytes())
    }
}

impl<M: RosMessage> Publication<M> {
    /// The resolved ROS topic.
    pub fn topic(&self) -> &str {
        &self.topic
    }

    /// How many readers (of any DDS) this publication has matched.
    /// (From the writer's status events: RustDDS's matched-subscriptions list is a
    /// placeholder.)
    pub fn matched(&self) -> usize {
        use rustdds::StatusEvented;
        while let Some(status) = self.writer.try_recv_status() {
            if let rustdds::DataWriterStatus::PublicationMatched { current, .. } = status {
                self.matched.set(current.count().max(0) as usize);
            }
        }
        self.matched.get()
    }

    /// Sends one message.
    pub fn send(&self, message: &M) -> Result<(), RosError> {
        let cdr = to_cdr(message);
        let body = CdrBody {
            bytes: cdr.get(4..).unwrap_or_default().to_vec(),
            big_endian: false,
        };
        self.writer.write(body, None).map_err(|e| RosError::Write {
            topic: self.topic.clone(),
            reason: format!("{e:?}"),
        })
    }
}

impl<M: RosMessage> Subscription<M> {
    /// The resolved ROS topic.
    pub fn topic(&self) -> &str {
        &self.topic
    }

    /// The next sample, if one is waiting: `Some(Err)` for a sample that does not decode
    /// (the next call goes on with the following one).
    pub fn take(&mut self) -> Option<Result<Received<M>, RosError>> {
        let sample = match self.reader.take_next_sample() {
            Ok(Some(s)) => s,
            Ok(None) => return None,
            Err(e) => {
                return Some(Err(RosError::Read {
                    topic: self.topic.clone(),
                    reason: format!("{e:?}"),
                }))
            }
        };
        let taken = Instant::now();
        let body = sample.into_value();
        let mut cdr = Vec::with_capacity(body.bytes.len() + 4);
        cdr.extend_from_slice(&[0, if body.big_endian { 0 } else { 1 }, 0, 0]);
        cdr.extend_from_slice(&body.bytes);
        Some(
            from_cdr::<M>(&cdr)
                .map(|message| Received { message, taken })
                .map_err(|source| RosError::Decode {
                    topic: self.topic.clone(),
                    type_name: M::TYPE_NAME,
                    source: Box::new(source),
                }),
        )
    }

    /// Makes the subscription wake `registry`'s poll with `token` when samples arrive.
    pub fn register(
        &mut self,
        registry: &rustdds::mio1::Registry,
        token: rustdds::mio1::Token,
    ) -> Result<(), RosError> {
        registry
            .register(&mut self.reader, token, rustdds::mio1::Interest::READABLE)
            .map_err(|source| RosError::Poll {
                topic: self.topic.clone(),
                source,
            })
    }
}

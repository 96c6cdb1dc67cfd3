//! The ONE concrete iceoryx2 module of exoteach. Every iceoryx2 generic is instantiated here, once,
//! for the concrete `ipc::Service` and the concrete messages; other crates call non-generic
//! functions and port types, so they do not compile iceoryx2 again.
//!
//! - [`IpcSettings`]: instance and root path; [`IpcSettings::config`] builds the iceoryx2
//!   `Config` explicitly (never `Config::global_config()`, which reads `./config/iceoryx2.toml`
//!   relative to the current directory). The instance isolates everything: its service names are
//!   `<instance>/...`, its files start with `<instance>.` in `/dev/shm` and under the root path.
//! - [`Ipc`]: a node with iceoryx2's signal handling disabled (processes install their own).
//!   `create_*` (the daemon creates every service with the QoS of [`crate::services`]) and
//!   `open_*` (plant and clients: only the payload type is required, so any QoS the daemon
//!   chose is accepted).
//! - Ports copy each message out of shared memory and hand it out validated
//!   ([`Checked`]): nothing read is trusted. Copying is sound for any bytes another process
//!   wrote, because every message is made of integers, floats and byte arrays only.
//! - Ports of `ipc::Service` are not `Send`: create them on the thread that uses them (a
//!   `Node` is `Send`; one node per thread is simplest).
//!   `open_or_create_*` (the daemon at start-up: a plant that outlived a crashed daemon still holds
//!   its services, which the new daemon opens with the same QoS).
//! - [`Ipc::live_nodes_named`] finds a live process of a role (a second daemon);
//!   [`Ipc::close`] removes iceoryx2's per-instance global segment when the last node goes.
//! - [`remove_instance_files`] deletes every file of an instance (for tests and `exoteach sim`).

use std::path::{Path, PathBuf};

use iceoryx2::active_request::ActiveRequest;
use iceoryx2::config::Config;
use iceoryx2::node::{Node, NodeBuilder, NodeState, NodeView};
use iceoryx2::pending_response::PendingResponse;
use iceoryx2::port::client::Client;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::publisher::PublisherCreateError;
use iceoryx2::port::server::Server;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::subscriber::SubscriberCreateError;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::ZeroCopySend;
use iceoryx2::prelude::{
    CallbackProgression, FileName, LogLevel, NodeName, PortFactory, SemanticString, ServiceName,
    SignalHandlingMode, set_log_level_from_env_or,
};
use iceoryx2::service::builder::Builder as ServiceBuilder;
use iceoryx2::service::builder::publish_subscribe::{
    Builder as PubSubBuilder, PublishSubscribeCreateError, PublishSubscribeOpenError,
};
use iceoryx2::service::builder::request_response::{
    Builder as ReqRespBuilder, RequestResponseCreateError, RequestResponseOpenError,
};
use iceoryx2::service::port_factory::client::ClientCreateError;
use iceoryx2::service::port_factory::server::ServerCreateError;
use iceoryx2::service::port_factory::{publish_subscribe, request_response};

use crate::runtime::{self, TrustError};
use crate::services::{self, InstanceError, PubSubQos, ReqRespQos, ServiceNames};
use crate::validate::{Validate, ValidationError};
use crate::{
    ControlRequest, ControlResponse, DaemonStatus, DemoAck, DemoChunk, InteractionTorque,
    JointCommand, JointState, TrackingSample,
};

/// The iceoryx2 service type used by every exoteach process.
pub type Service = iceoryx2::service::ipc::Service;

/// A message as read: the copy if it passed `validate`, else the rule it broke.
pub type Checked<T> = Result<T, ValidationError>;

/// Where iceoryx2 puts shared memory on Linux.
pub const SHM_DIR: &str = "/dev/shm";

/// An iceoryx2 operation failed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum IpcError {
    /// The instance name breaks its rule.
    #[error(transparent)]
    Instance(#[from] InstanceError),
    /// The root path is not usable.
    #[error("iceoryx2 root path {path:?}: {rule}")]
    RootPath {
        /// The path given.
        path: PathBuf,
        /// The rule broken.
        rule: &'static str,
    },
    /// A folder or file of the instance could be changed by another user: not trusted.
    #[error("refusing the instance's files: {0}")]
    Untrusted(#[from] TrustError),
    /// The service's QoS is not the one this version creates (someone else created it).
    #[error(
        "service {service:?} has QoS {found}, this version creates it with {expected}: \
         it was not created by this installation's exoteachd"
    )]
    Foreign {
        /// The service name.
        service: String,
        /// Its QoS.
        found: String,
        /// The QoS this version creates it with.
        expected: String,
    },
    /// The service does not exist (yet): the daemon creates it.
    #[error("service {service:?} does not exist (is exoteachd running on this instance?)")]
    DoesNotExist {
        /// The service name.
        service: String,
    },
    /// The service exists already (another daemon runs on this instance, or a crashed one left it).
    #[error("service {service:?} exists already (is another exoteachd running on this instance?)")]
    AlreadyExists {
        /// The service name.
        service: String,
    },
    /// The service already has as many ports of this kind as its QoS allows (for example a second
    /// plant publishing `plant/state`, or a second daemon serving `control`).
    #[error(
        "service {service:?} already has its maximum number of {port}s (is another process of this role running on the instance?)"
    )]
    PortLimit {
        /// The service name.
        service: String,
        /// "publisher", "subscriber", "client" or "server".
        port: &'static str,
    },
    /// Any other iceoryx2 failure.
    #[error("{operation} {subject:?} failed: {detail}")]
    Failed {
        /// What was attempted, for example "create publisher".
        operation: &'static str,
        /// On what (a service or node name).
        subject: String,
        /// iceoryx2's error.
        detail: String,
    },
}

fn failed(operation: &'static str, subject: &str, detail: impl core::fmt::Debug) -> IpcError {
    IpcError::Failed {
        operation,
        subject: subject.to_owned(),
        detail: format!("{detail:?}"),
    }
}

/// iceoryx2's error of creating or opening a service or creating a port, as an [`IpcError`].
trait IntoIpcError {
    /// The error of the operation on the service `service`.
    fn into_ipc_error(self, service: &str) -> IpcError;
}

/// Implements [`IntoIpcError`] for iceoryx2's error enums, one row `Enum::Case => Variant
/// { fields }, "operation";` each: `Case` maps to its own [`IpcError`] variant (with the
/// `service`), any other failure to [`IpcError::Failed`] of `operation`.
macro_rules! into_ipc_error {
    ($($error:ident::$case:ident => $variant:ident { $($field:ident: $value:expr),* }, $operation:literal;)+) => {$(
        impl IntoIpcError for $error {
            fn into_ipc_error(self, service: &str) -> IpcError {
                if self == $error::$case {
                    IpcError::$variant { service: service.to_owned(), $($field: $value),* }
                } else {
                    failed($operation, service, self)
                }
            }
        }
    )+};
}

into_ipc_error! {
    PublishSubscribeCreateError::AlreadyExists => AlreadyExists {}, "create service";
    RequestResponseCreateError::AlreadyExists => AlreadyExists {}, "create service";
    PublishSubscribeOpenError::DoesNotExist => DoesNotExist {}, "open service";
    RequestResponseOpenError::DoesNotExist => DoesNotExist {}, "open service";
    PublisherCreateError::ExceedsMaxSupportedPublishers => PortLimit { port: "publisher" }, "create publisher";
    SubscriberCreateError::ExceedsMaxSupportedSubscribers => PortLimit { port: "subscriber" }, "create subscriber";
    ClientCreateError::ExceedsMaxSupportedClients => PortLimit { port: "client" }, "create client";
    ServerCreateError::ExceedsMaxSupportedServers => PortLimit { port: "server" }, "create server";
}

/// A message as read: `msg` if it passes `validate`, else the rule it broke.
fn checked<T: Validate>(msg: T) -> Checked<T> {
    msg.validate().map(|()| msg)
}

/// Which iceoryx2 instance to join: the instance name and the root path of its files.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IpcSettings {
    names: ServiceNames,
    root_path: PathBuf,
}

impl IpcSettings {
    /// Settings for `instance` (see [`services::check_instance`]) with files under `root_path`
    /// (absolute, valid UTF-8, no more than 200 bytes).
    pub fn new(instance: &str, root_path: impl Into<PathBuf>) -> Result<Self, IpcError> {
        let names = ServiceNames::new(instance)?;
        let root_path = root_path.into();
        let bad = |rule| IpcError::RootPath {
            path: root_path.clone(),
            rule,
        };
        let text = root_path
            .to_str()
            .ok_or_else(|| bad("must be valid UTF-8"))?;
        if !root_path.is_absolute() {
            return Err(bad("must be absolute"));
        }
        if text.len() > 200 {
            return Err(bad("must have at most 200 bytes"));
        }
        Ok(IpcSettings { names, root_path })
    }

    /// The default instance and root path ([`runtime::default_root_path`]).
    pub fn default_instance() -> Self {
        IpcSettings {
            names: ServiceNames::new(services::DEFAULT_INSTANCE)
                .expect("the default instance is valid"),
            root_path: runtime::default_root_path(),
        }
    }

    /// The instance.
    pub fn instance(&self) -> &str {
        self.names.instance()
    }

    /// The service names of the instance.
    pub fn names(&self) -> &ServiceNames {
        &self.names
    }

    /// The root path of the instance's node and service files.
    pub fn root_path(&self) -> &Path {
        &self.root_path
    }

    /// The prefix of every file of the instance: `<instance>.`.
    pub fn file_prefix(&self) -> String {
        format!("{}.", self.names.instance())
    }

    /// The iceoryx2 configuration of the instance, built from defaults and these settings only.
    pub fn config(&self) -> Result<Config, IpcError> {
        let mut config = Config::default();
        let prefix = self.file_prefix();
        config.global.prefix =
            FileName::new(prefix.as_bytes()).map_err(|e| failed("set prefix", &prefix, e))?;
        let mut root = self.root_path.to_string_lossy().into_owned();
        if !root.ends_with('/') {
            root.push('/');
        }
        let path = iceoryx2::prelude::Path::new(root.as_bytes())
            .map_err(|e| failed("set root path", &root, e))?;
        config.global.set_root_path(&path);
        Ok(config)
    }
}

/// The level of iceoryx2's own log (its console logger, on standard error): warnings and
/// errors, unless `IOX2_LOG_LEVEL` (iceoryx2's variable) says otherwise. Set once per process.
pub const ICEORYX2_LOG_LEVEL: LogLevel = LogLevel::Warn;

fn set_iceoryx2_log_level() {
    static SET: std::sync::Once = std::sync::Once::new();
    SET.call_once(|| set_log_level_from_env_or(ICEORYX2_LOG_LEVEL));
}

/// A node of an instance: the factory of its services.
#[derive(Debug)]
pub struct Ipc {
    node: Node<Service>,
    settings: IpcSettings,
}

/// What [`Ipc::cleanup_dead_nodes`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Cleanup {
    /// Dead nodes whose resources were removed.
    pub cleaned: u64,
    /// Dead nodes that could not be cleaned (permissions, or another process cleans them).
    pub failed: u64,
}

impl Ipc {
    /// Creates a node named `node_name` (a client) in the instance, with iceoryx2's signal
    /// handling disabled; a missing root path is created 0700 and the files of this user that
    /// others could write are made private (best effort). Creating a node also removes the
    /// resources of dead nodes of the instance (iceoryx2's default).
    pub fn new(settings: &IpcSettings, node_name: &str) -> Result<Ipc, IpcError> {
        let _ = runtime::prepare_private_dir(settings.root_path());
        let ipc = Self::create_node(settings, node_name)?;
        let _ = ipc.check_files();
        Ok(ipc)
    }

    /// [`Ipc::new`] for the daemon and the plant, which trust nothing another user could change:
    /// the root path and every folder above it ([`runtime::check_private_dir`]) and every file of
    /// the instance ([`Ipc::check_files`]), before and after the node is created.
    pub fn new_checked(settings: &IpcSettings, node_name: &str) -> Result<Ipc, IpcError> {
        runtime::prepare_private_dir(settings.root_path())?;
        runtime::check_files(&instance_files(settings))?;
        let ipc = Self::create_node(settings, node_name)?;
        ipc.check_files()?;
        Ok(ipc)
    }

    /// Checks every file of the instance ([`runtime::check_files`]): each belongs to this user
    /// or root and only its owner can write it (this user's are made private first).
    pub fn check_files(&self) -> Result<(), IpcError> {
        Ok(runtime::check_files(&instance_files(&self.settings))?)
    }

    fn create_node(settings: &IpcSettings, node_name: &str) -> Result<Ipc, IpcError> {
        set_iceoryx2_log_level();
        let config = settings.config()?;
        let name = NodeName::new(node_name).map_err(|e| failed("name node", node_name, e))?;
        let node = NodeBuilder::new()
            .name(&name)
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Service>()
            .map_err(|e| failed("create node", node_name, e))?;
        Ok(Ipc {
            node,
            settings: settings.clone(),
        })
    }

    /// The settings of the instance.
    pub fn settings(&self) -> &IpcSettings {
        &self.settings
    }

    /// Removes the stale resources of dead nodes (processes killed without cleaning up).
    pub fn cleanup_dead_nodes(&self) -> Cleanup {
        let state = self.node.try_cleanup_dead_nodes();
        Cleanup {
            cleaned: state.cleanups,
            failed: state.failed_cleanups,
        }
    }

    /// The process ids of the OTHER live nodes of the instance named `node_name` (for example a
    /// running "exoteachd"); dead nodes are not counted (clean them first, see
    /// [`Ipc::cleanup_dead_nodes`]). A node whose state cannot be read counts as live, with pid 0.
    pub fn live_nodes_named(&self, node_name: &str) -> Result<Vec<u32>, IpcError> {
        let own = self.node.id().value();
        let mut pids = Vec::new();
        Node::<Service>::list(self.node.config(), |state| {
            if let NodeState::Alive(view) = &state {
                let named = view
                    .details()
                    .as_ref()
                    .is_some_and(|d| d.name().as_str() == node_name);
                if named && view.id().value() != own {
                    pids.push(view.id().pid::<Service>().map_or(0, |p| p.value() as u32));
                }
            }
            CallbackProgression::Continue
        })
        .map_err(|e| failed("list nodes", node_name, e))?;
        Ok(pids)
    }

    /// Drops the node and, if no other node of the instance is left (live or dead), removes the
    /// one file iceoryx2 keeps after the last one (`<instance>.…global_mgmt` in /dev/shm). For
    /// short-lived clients; returns whether it was removed.
    pub fn close(self) -> bool {
        let config = self.node.config().clone();
        drop(self.node);
        let mut others = false;
        let listed = Node::<Service>::list(&config, |_| {
            others = true;
            CallbackProgression::Stop
        });
        if listed.is_err() || others {
            return false;
        }
        // SAFETY: iceoryx2 requires that no process uses the instance while its segment is
        // removed. No node of the instance exists (just listed). A process creating a node at
        // this very moment keeps its mapping of the old segment and a later one creates a new
        // segment whose counter starts again at 0; node ids stay unique because they also hold
        // the process id and creation time, so the race costs nothing.
        unsafe { iceoryx2::testing::remove_global_mgmt_segment::<Service>(&config) }
            .unwrap_or(false)
    }

    /// The builder of the service `name`.
    fn service_builder(&self, name: &str) -> Result<ServiceBuilder<Service>, IpcError> {
        let name = ServiceName::new(name).map_err(|e| failed("name service", name, e))?;
        Ok(self.node.service_builder(&name))
    }
}

/// `builder` with the daemon's pub-sub QoS: exact when creating, minimum when opening.
fn with_pub_sub_qos<T: core::fmt::Debug + ZeroCopySend>(
    builder: PubSubBuilder<T, (), Service>,
    qos: PubSubQos,
) -> PubSubBuilder<T, (), Service> {
    builder
        .history_size(qos.history)
        .subscriber_max_buffer_size(qos.subscriber_buffer)
        .max_publishers(qos.max_publishers)
        .max_subscribers(qos.max_subscribers)
        .max_nodes(qos.max_nodes)
        .enable_safe_overflow(qos.safe_overflow)
}

/// The QoS a pub-sub service was created with.
fn pub_sub_qos(
    config: &iceoryx2::service::static_config::publish_subscribe::StaticConfig,
) -> PubSubQos {
    PubSubQos {
        history: config.history_size(),
        subscriber_buffer: config.subscriber_max_buffer_size(),
        max_publishers: config.max_publishers(),
        max_subscribers: config.max_subscribers(),
        max_nodes: config.max_nodes(),
        safe_overflow: config.has_safe_overflow(),
    }
}

/// The QoS a request-response service was created with.
fn req_resp_qos(
    config: &iceoryx2::service::static_config::request_response::StaticConfig,
) -> ReqRespQos {
    ReqRespQos {
        max_clients: config.max_clients(),
        max_servers: config.max_servers(),
        max_active_requests_per_client: config.max_active_requests_per_client(),
        max_response_buffer: config.max_response_buffer_size(),
        max_nodes: config.max_nodes(),
    }
}

/// `builder` with the daemon's request-response QoS: exact when creating, minimum when opening.
fn with_req_resp_qos<Q: core::fmt::Debug + ZeroCopySend, R: core::fmt::Debug + ZeroCopySend>(
    builder: ReqRespBuilder<Q, (), R, (), Service>,
    qos: ReqRespQos,
) -> ReqRespBuilder<Q, (), R, (), Service> {
    builder
        .max_clients(qos.max_clients)
        .max_servers(qos.max_servers)
        .max_active_requests_per_client(qos.max_active_requests_per_client)
        .max_response_buffer_size(qos.max_response_buffer)
        .max_nodes(qos.max_nodes)
}

/// Declares the concrete service, publisher and subscriber types of a pub-sub service, and the
/// `create_*`/`open_*` methods of [`Ipc`].
macro_rules! pub_sub {
    ($msg:ty, $qos:path, $names_fn:ident, $create:ident, $ensure:ident, $open:ident,
     $service:ident, $publisher:ident, $subscriber:ident) => {
        #[doc = concat!("The `", stringify!($names_fn), "` service (`", stringify!($msg), "`).")]
        #[derive(Debug)]
        pub struct $service {
            factory: publish_subscribe::PortFactory<Service, $msg, ()>,
            name: String,
            qos: PubSubQos,
        }

        #[doc = concat!("Publishes `", stringify!($msg), "`.")]
        #[derive(Debug)]
        pub struct $publisher {
            inner: Publisher<Service, $msg, ()>,
            name: String,
        }

        #[doc = concat!("Receives `", stringify!($msg), "`, validated.")]
        #[derive(Debug)]
        pub struct $subscriber {
            inner: Subscriber<Service, $msg, ()>,
            name: String,
        }

        impl Ipc {
            #[doc = concat!("Creates the `", stringify!($names_fn), "` service with its QoS (the daemon).")]
            pub fn $create(&self) -> Result<$service, IpcError> {
                let name = self.settings.names.$names_fn();
                let qos = $qos;
                let factory = with_pub_sub_qos(
                    self.service_builder(&name)?.publish_subscribe::<$msg>(),
                    qos,
                )
                .create()
                .map_err(|e| e.into_ipc_error(&name))?;
                Ok($service { factory, name, qos })
            }

            #[doc = concat!("Opens the `", stringify!($names_fn), "` service if it exists (a live plant or client keeps it after a daemon crash), else creates it; either way with the daemon's `qos` (`", stringify!($qos), "`, or the one its clock needs).")]
            pub fn $ensure(&self, qos: PubSubQos) -> Result<$service, IpcError> {
                let name = self.settings.names.$names_fn();
                let factory = with_pub_sub_qos(
                    self.service_builder(&name)?.publish_subscribe::<$msg>(),
                    qos,
                )
                .open_or_create()
                .map_err(|e| failed("open or create service (with the QoS of this version)", &name, e))?;
                let service = $service { qos: pub_sub_qos(factory.static_config()), factory, name };
                service.require_qos(qos)?;
                Ok(service)
            }

            #[doc = concat!("Opens the `", stringify!($names_fn), "` service (plant and clients): only the payload type is required.")]
            pub fn $open(&self) -> Result<$service, IpcError> {
                let name = self.settings.names.$names_fn();
                let factory = self
                    .service_builder(&name)?
                    .publish_subscribe::<$msg>()
                    .open()
                    .map_err(|e| e.into_ipc_error(&name))?;
                Ok($service { qos: pub_sub_qos(factory.static_config()), factory, name })
            }
        }

        impl $service {
            /// The service's name.
            pub fn name(&self) -> &str {
                &self.name
            }

            /// The service's QoS (as created).
            pub fn qos(&self) -> PubSubQos {
                self.qos
            }

            /// [`IpcError::Foreign`] unless the service has exactly the QoS `expected` (the
            /// plant: a command service with room for a second publisher is not the daemon's).
            pub fn require_qos(&self, expected: PubSubQos) -> Result<(), IpcError> {
                if self.qos == expected {
                    return Ok(());
                }
                Err(IpcError::Foreign {
                    service: self.name.clone(),
                    found: format!("{:?}", self.qos),
                    expected: format!("{expected:?}"),
                })
            }

            /// A publisher.
            pub fn publisher(&self) -> Result<$publisher, IpcError> {
                let inner = self
                    .factory
                    .publisher_builder()
                    .create()
                    .map_err(|e| e.into_ipc_error(&self.name))?;
                Ok($publisher { inner, name: self.name.clone() })
            }

            /// A subscriber with the service's full buffer.
            pub fn subscriber(&self) -> Result<$subscriber, IpcError> {
                let inner = self
                    .factory
                    .subscriber_builder()
                    .buffer_size(self.qos.subscriber_buffer)
                    .create()
                    .map_err(|e| e.into_ipc_error(&self.name))?;
                Ok($subscriber { inner, name: self.name.clone() })
            }
        }

        impl $publisher {
            /// Sends a copy of `msg` to every connected subscriber; returns how many received it.
            pub fn send(&self, msg: &$msg) -> Result<usize, IpcError> {
                self.inner.send_copy(*msg).map_err(|e| failed("send", &self.name, e))
            }

            /// Connects subscribers that appeared since the last send (and delivers the history to
            /// them); `send` does it too.
            pub fn update_connections(&self) -> Result<(), IpcError> {
                self.inner
                    .update_connections()
                    .map_err(|e| failed("update connections", &self.name, e))
            }
        }

        impl $subscriber {
            /// The oldest message not yet received, copied out and validated.
            pub fn receive(&self) -> Result<Option<Checked<$msg>>, IpcError> {
                match self.inner.receive() {
                    Ok(Some(sample)) => Ok(Some(checked(*sample.payload()))),
                    Ok(None) => Ok(None),
                    Err(e) => Err(failed("receive", &self.name, e)),
                }
            }

            /// Whether a message is waiting.
            pub fn has_samples(&self) -> Result<bool, IpcError> {
                self.inner.has_samples().map_err(|e| failed("poll", &self.name, e))
            }
        }
    };
}

pub_sub!(
    JointState,
    services::PLANT_STATE_QOS,
    plant_state,
    create_plant_state,
    open_or_create_plant_state,
    open_plant_state,
    PlantStateService,
    StatePublisher,
    StateSubscriber
);
pub_sub!(
    JointCommand,
    services::PLANT_COMMAND_QOS,
    plant_command,
    create_plant_command,
    open_or_create_plant_command,
    open_plant_command,
    PlantCommandService,
    CommandPublisher,
    CommandSubscriber
);
pub_sub!(
    InteractionTorque,
    services::PLANT_INTERACTION_QOS,
    plant_interaction,
    create_plant_interaction,
    open_or_create_plant_interaction,
    open_plant_interaction,
    PlantInteractionService,
    InteractionPublisher,
    InteractionSubscriber
);
pub_sub!(
    DaemonStatus,
    services::STATUS_QOS,
    status,
    create_status,
    open_or_create_status,
    open_status,
    StatusService,
    StatusPublisher,
    StatusSubscriber
);
pub_sub!(
    TrackingSample,
    services::TRACKING_QOS,
    tracking,
    create_tracking,
    open_or_create_tracking,
    open_tracking,
    TrackingService,
    TrackingPublisher,
    TrackingSubscriber
);

/// Declares the concrete service, client, pending-response, server and active-request types of a
/// request-response service, and the `create_*`/`open_*` methods of [`Ipc`].
macro_rules! req_resp {
    ($req:ty, $resp:ty, $qos:path, $names_fn:ident, $create:ident, $ensure:ident, $open:ident,
     $service:ident, $client:ident, $pending:ident, $server:ident, $active:ident) => {
        #[doc = concat!("The `", stringify!($names_fn), "` service (`", stringify!($req), "` -> `", stringify!($resp), "`).")]
        #[derive(Debug)]
        pub struct $service {
            factory: request_response::PortFactory<Service, $req, (), $resp, ()>,
            name: String,
        }

        #[doc = concat!("Sends `", stringify!($req), "`.")]
        #[derive(Debug)]
        pub struct $client {
            inner: Client<Service, $req, (), $resp, ()>,
            name: String,
        }

        #[doc = concat!("A sent `", stringify!($req), "` awaiting its `", stringify!($resp), "`.")]
        #[derive(Debug)]
        pub struct $pending {
            inner: PendingResponse<Service, $req, (), $resp, ()>,
            name: String,
        }

        #[doc = concat!("Serves `", stringify!($req), "`.")]
        #[derive(Debug)]
        pub struct $server {
            inner: Server<Service, $req, (), $resp, ()>,
            name: String,
        }

        #[doc = concat!("A received `", stringify!($req), "` to answer.")]
        #[derive(Debug)]
        pub struct $active {
            inner: ActiveRequest<Service, $req, (), $resp, ()>,
            name: String,
        }

        impl Ipc {
            #[doc = concat!("Creates the `", stringify!($names_fn), "` service with its QoS (the daemon).")]
            pub fn $create(&self) -> Result<$service, IpcError> {
                let name = self.settings.names.$names_fn();
                let factory = with_req_resp_qos(
                    self.service_builder(&name)?.request_response::<$req, $resp>(),
                    $qos,
                )
                .create()
                .map_err(|e| e.into_ipc_error(&name))?;
                Ok($service { factory, name })
            }

            #[doc = concat!("Opens the `", stringify!($names_fn), "` service if it exists, else creates it; either way with the daemon's QoS (the daemon).")]
            pub fn $ensure(&self) -> Result<$service, IpcError> {
                let name = self.settings.names.$names_fn();
                let factory = with_req_resp_qos(
                    self.service_builder(&name)?.request_response::<$req, $resp>(),
                    $qos,
                )
                .open_or_create()
                .map_err(|e| failed("open or create service (with the QoS of this version)", &name, e))?;
                let found = req_resp_qos(factory.static_config());
                if found != $qos {
                    return Err(IpcError::Foreign {
                        service: name,
                        found: format!("{found:?}"),
                        expected: format!("{:?}", $qos),
                    });
                }
                Ok($service { factory, name })
            }

            #[doc = concat!("Opens the `", stringify!($names_fn), "` service (clients): only the payload types are required.")]
            pub fn $open(&self) -> Result<$service, IpcError> {
                let name = self.settings.names.$names_fn();
                let factory = self
                    .service_builder(&name)?
                    .request_response::<$req, $resp>()
                    .open()
                    .map_err(|e| e.into_ipc_error(&name))?;
                Ok($service { factory, name })
            }
        }

        impl $service {
            /// The service's name.
            pub fn name(&self) -> &str {
                &self.name
            }

            /// A client.
            pub fn client(&self) -> Result<$client, IpcError> {
                let inner = self
                    .factory
                    .client_builder()
                    .create()
                    .map_err(|e| e.into_ipc_error(&self.name))?;
                Ok($client { inner, name: self.name.clone() })
            }

            /// A server.
            pub fn server(&self) -> Result<$server, IpcError> {
                let inner = self
                    .factory
                    .server_builder()
                    .create()
                    .map_err(|e| e.into_ipc_error(&self.name))?;
                Ok($server { inner, name: self.name.clone() })
            }
        }

        impl $client {
            /// Sends a copy of `request`; the answer arrives on the returned pending response.
            pub fn send(&self, request: &$req) -> Result<$pending, IpcError> {
                let inner = self.inner.send_copy(*request).map_err(|e| failed("send request", &self.name, e))?;
                Ok($pending { inner, name: self.name.clone() })
            }
        }

        impl $pending {
            /// The next response, copied out and validated.
            pub fn receive(&self) -> Result<Option<Checked<$resp>>, IpcError> {
                match self.inner.receive() {
                    Ok(Some(response)) => Ok(Some(checked(*response.payload()))),
                    Ok(None) => Ok(None),
                    Err(e) => Err(failed("receive response", &self.name, e)),
                }
            }

            /// Whether a server is still connected to answer.
            pub fn is_connected(&self) -> bool {
                self.inner.is_connected()
            }
        }

        impl $server {
            /// The next request, if any.
            pub fn receive(&self) -> Result<Option<$active>, IpcError> {
                match self.inner.receive() {
                    Ok(Some(inner)) => Ok(Some($active { inner, name: self.name.clone() })),
                    Ok(None) => Ok(None),
                    Err(e) => Err(failed("receive request", &self.name, e)),
                }
            }
        }

        impl $active {
            /// The request, copied out and validated.
            pub fn request(&self) -> Checked<$req> {
                checked(*self.inner.payload())
            }

            /// The request as received, not validated (to echo ids in an answer to an invalid one).
            pub fn raw(&self) -> $req {
                *self.inner.payload()
            }

            /// Answers the request (dropping the `ActiveRequest` ends it).
            pub fn respond(&self, response: &$resp) -> Result<(), IpcError> {
                self.inner.send_copy(*response).map_err(|e| failed("send response", &self.name, e))
            }
        }
    };
}

req_resp!(
    ControlRequest,
    ControlResponse,
    services::CONTROL_QOS,
    control,
    create_control,
    open_or_create_control,
    open_control,
    ControlService,
    ControlClient,
    ControlPending,
    ControlServer,
    ControlActiveRequest
);
req_resp!(
    DemoChunk,
    DemoAck,
    services::DEMOS_QOS,
    demos,
    create_demos,
    open_or_create_demos,
    open_demos,
    DemosService,
    DemosClient,
    DemosPending,
    DemosServer,
    DemosActiveRequest
);

/// Every file of an instance: in [`SHM_DIR`] and under its root path, the files whose name starts
/// with the instance's prefix `<instance>.`.
pub fn instance_files(settings: &IpcSettings) -> Vec<PathBuf> {
    let prefix = settings.file_prefix();
    let mut out = Vec::new();
    collect(Path::new(SHM_DIR), &prefix, false, &mut out);
    collect(settings.root_path(), &prefix, true, &mut out);
    out.sort();
    out
}

fn collect(dir: &Path, prefix: &str, recurse: bool, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        let matches = entry.file_name().to_string_lossy().starts_with(prefix);
        let is_dir = entry.file_type().map(|t| t.is_dir()).unwrap_or(false);
        if matches {
            out.push(path);
        } else if recurse && is_dir {
            collect(&path, prefix, true, out);
        }
    }
}

/// Removes every file of an instance ([`instance_files`]); returns how many were removed. Call it
/// only when no process of the instance runs (tests' teardown, `exoteach sim` after its children
/// exited): it does not ask iceoryx2. Folders under the root path that end up empty are removed.
pub fn remove_instance_files(settings: &IpcSettings) -> std::io::Result<usize> {
    let files = instance_files(settings);
    let mut removed = 0;
    for path in &files {
        // symlink_metadata: a link is removed as a link, never followed.
        let is_dir = std::fs::symlink_metadata(path)
            .map(|m| m.is_dir())
            .unwrap_or(false);
        let result = if is_dir {
            std::fs::remove_dir_all(path)
        } else {
            std::fs::remove_file(path)
        };
        match result {
            Ok(()) => removed += 1,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(e),
        }
    }
    remove_empty_dirs(settings.root_path());
    Ok(removed)
}

/// Removes the empty folders below and including `dir` (best effort: a folder another instance
/// still uses is not empty and stays).
fn remove_empty_dirs(dir: &Path) {
    if let Ok(entries) = std::fs::read_dir(dir) {
        for entry in entries.flatten() {
            if entry.file_type().map(|t| t.is_dir()).unwrap_or(false) {
                remove_empty_dirs(&entry.path());
            }
        }
    }
    let _ = std::fs::remove_dir(dir);
}

#[cfg(test)]
mod tests {
    use super::*;

    const SERVICE: &str = "inst/plant/state";

    /// `case` maps to `own`; `other` to `Failed`, whose message names `operation`, the service and
    /// iceoryx2's error.
    fn check<E: IntoIpcError + core::fmt::Debug + Copy>(
        case: E,
        own: IpcError,
        other: E,
        operation: &str,
    ) {
        assert_eq!(case.into_ipc_error(SERVICE), own);
        let failed = other.into_ipc_error(SERVICE);
        assert!(matches!(failed, IpcError::Failed { .. }), "{failed:?}");
        let message = format!("{operation} \"{SERVICE}\" failed: {other:?}");
        assert_eq!(failed.to_string(), message);
    }

    /// The failure of each iceoryx2 operation that has a variant of its own maps to it, naming
    /// the service (and the port); any other is `Failed` with the operation in its message.
    #[test]
    fn iceoryx2_errors_map_to_their_own_variant_or_to_failed() {
        let exists = || IpcError::AlreadyExists {
            service: SERVICE.into(),
        };
        let missing = || IpcError::DoesNotExist {
            service: SERVICE.into(),
        };
        let limit = |port| IpcError::PortLimit {
            service: SERVICE.into(),
            port,
        };
        check(
            PublishSubscribeCreateError::AlreadyExists,
            exists(),
            PublishSubscribeCreateError::Interrupt,
            "create service",
        );
        check(
            RequestResponseCreateError::AlreadyExists,
            exists(),
            RequestResponseCreateError::InternalFailure,
            "create service",
        );
        check(
            PublishSubscribeOpenError::DoesNotExist,
            missing(),
            PublishSubscribeOpenError::IncompatibleTypes,
            "open service",
        );
        check(
            RequestResponseOpenError::DoesNotExist,
            missing(),
            RequestResponseOpenError::Interrupt,
            "open service",
        );
        check(
            PublisherCreateError::ExceedsMaxSupportedPublishers,
            limit("publisher"),
            PublisherCreateError::UnableToCreateDataSegment,
            "create publisher",
        );
        check(
            SubscriberCreateError::ExceedsMaxSupportedSubscribers,
            limit("subscriber"),
            SubscriberCreateError::UnableToCreatePortTag,
            "create subscriber",
        );
        check(
            ClientCreateError::ExceedsMaxSupportedClients,
            limit("client"),
            ClientCreateError::UnableToCreateDataSegment,
            "create client",
        );
        check(
            ServerCreateError::ExceedsMaxSupportedServers,
            limit("server"),
            ServerCreateError::UnableToCreatePortTag,
            "create server",
        );
        assert_eq!(
            limit("client").to_string(),
            "service \"inst/plant/state\" already has its maximum number of clients (is another \
             process of this role running on the instance?)"
        );
    }
}

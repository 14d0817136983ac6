//! iceoryx2 ports of one stack: a node with the stack's own resource prefix, and typed
//! publishers, subscribers and events on `fjstack/<stack-id>/<service>`.

use fjstack_contract::messages::services;
use iceoryx2::node::NodeView;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use std::fmt::Debug;
use std::time::Duration;

/// A failure to set up or use a port.
#[derive(Debug, thiserror::Error)]
#[error("{what}: {message}")]
pub struct PortError {
    what: String,
    message: String,
}

fn err(what: impl Into<String>) -> impl FnOnce(&dyn std::fmt::Display) -> PortError {
    let what = what.into();
    move |e| PortError {
        what,
        message: e.to_string(),
    }
}

/// Checks a stack id: 1-32 characters of `[A-Za-z0-9_-]` (it becomes part of file names).
pub fn valid_stack_id(id: &str) -> bool {
    (1..=32).contains(&id.len())
        && id
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
}

/// The iceoryx2 resource prefix of a stack: its shared-memory and lock files start with it,
/// which isolates stacks from each other and lets the supervisor remove exactly its own.
pub fn resource_prefix(stack_id: &str) -> String {
    format!("{}{stack_id}_", services::RESOURCE_PREFIX)
}

/// The iceoryx2 configuration of a stack.
pub fn iceoryx_config(stack_id: &str) -> Result<Config, PortError> {
    let mut config = Config::default();
    let prefix = resource_prefix(stack_id);
    config.global.prefix =
        FileName::new(prefix.as_bytes()).map_err(|e| err("resource prefix")(&format!("{e:?}")))?;
    Ok(config)
}

/// Publisher of `T` on iceoryx2 IPC.
pub type Pub<T> = Publisher<ipc::Service, T, ()>;
/// Subscriber of `T` on iceoryx2 IPC.
pub type Sub<T> = Subscriber<ipc::Service, T, ()>;
/// Listener of an iceoryx2 IPC event service.
pub type EventListener = Listener<ipc::Service>;
/// Notifier of an iceoryx2 IPC event service.
pub type EventNotifier = Notifier<ipc::Service>;

/// One process's view of a stack.
pub struct Stack {
    node: Node<ipc::Service>,
    id: String,
}

impl Stack {
    /// Joins stack `id` as node `name`. Signals are left to the caller.
    pub fn join(id: &str, name: &str) -> Result<Self, PortError> {
        if !valid_stack_id(id) {
            return Err(err("stack id")(&format!(
                "'{id}' is not 1-32 characters of [A-Za-z0-9_-]"
            )));
        }
        let config = iceoryx_config(id)?;
        let node_name = NodeName::new(name).map_err(|e| err("node name")(&format!("{e:?}")))?;
        let node = NodeBuilder::new()
            .name(&node_name)
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| err(format!("node {name}"))(&e))?;
        Ok(Self {
            node,
            id: id.to_owned(),
        })
    }

    /// The node.
    pub fn node(&self) -> &Node<ipc::Service> {
        &self.node
    }

    /// Whether a live node named `name` is in this stack (its owner process holds the node's
    /// lock); how the supervisor watches a role it did not start.
    pub fn node_alive(&self, name: &str) -> Result<bool, PortError> {
        let mut alive = false;
        Node::<ipc::Service>::list(self.node.config(), |state| {
            if let NodeState::Alive(view) = state {
                if view
                    .details()
                    .as_ref()
                    .is_some_and(|d| d.name().as_str() == name)
                {
                    alive = true;
                    return CallbackProgression::Stop;
                }
            }
            CallbackProgression::Continue
        })
        .map_err(|e| err("node list")(&e))?;
        Ok(alive)
    }

    /// The stack id.
    pub fn id(&self) -> &str {
        &self.id
    }

    fn service_name(&self, service: &str) -> Result<ServiceName, PortError> {
        let full = services::name(&self.id, service);
        ServiceName::new(&full).map_err(|e| err(format!("service name {full}"))(&format!("{e:?}")))
    }

    fn pubsub<T: Debug + Copy + ZeroCopySend + 'static>(
        &self,
        service: &str,
    ) -> Result<
        iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>,
        PortError,
    > {
        self.node
            .service_builder(&self.service_name(service)?)
            .publish_subscribe::<T>()
            .max_publishers(services::MAX_PUBLISHERS)
            .max_subscribers(services::MAX_SUBSCRIBERS)
            .max_nodes(services::MAX_NODES)
            .history_size(services::HISTORY_SIZE)
            .subscriber_max_buffer_size(if services::DATA.contains(&service) {
                services::DATA_MAX_BUFFER_SIZE
            } else {
                services::SUBSCRIBER_MAX_BUFFER_SIZE
            })
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| err(format!("service {service}"))(&e))
    }

    /// A publisher on `service`.
    pub fn publisher<T: Debug + Copy + ZeroCopySend + 'static>(
        &self,
        service: &str,
    ) -> Result<Pub<T>, PortError> {
        self.pubsub::<T>(service)?
            .publisher_builder()
            .max_loaned_samples(2)
            .create()
            .map_err(|e| err(format!("publisher {service}"))(&e))
    }

    /// A subscriber on `service` that queues [`services::SUBSCRIBER_MAX_BUFFER_SIZE`] samples.
    pub fn subscriber<T: Debug + Copy + ZeroCopySend + 'static>(
        &self,
        service: &str,
    ) -> Result<Sub<T>, PortError> {
        self.subscriber_queued(service, services::SUBSCRIBER_MAX_BUFFER_SIZE)
    }

    /// A subscriber on `service` that queues `depth` samples (at most the service's maximum).
    pub fn subscriber_queued<T: Debug + Copy + ZeroCopySend + 'static>(
        &self,
        service: &str,
        depth: usize,
    ) -> Result<Sub<T>, PortError> {
        self.pubsub::<T>(service)?
            .subscriber_builder()
            .buffer_size(depth)
            .create()
            .map_err(|e| err(format!("subscriber {service}"))(&e))
    }

    /// A subscriber on `service` that keeps only the newest sample: a consumer that holds
    /// the latest value (a sensor reading, a switch command) need not receive the stale ones.
    pub fn subscriber_newest<T: Debug + Copy + ZeroCopySend + 'static>(
        &self,
        service: &str,
    ) -> Result<Sub<T>, PortError> {
        self.pubsub::<T>(service)?
            .subscriber_builder()
            .buffer_size(1)
            .create()
            .map_err(|e| err(format!("subscriber {service}"))(&e))
    }

    fn event(
        &self,
        service: &str,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>, PortError> {
        // A small id range keeps each wake-up's bitset drain cheap (iceoryx2.md).
        self.node
            .service_builder(&self.service_name(service)?)
            .event()
            .event_id_max_value(services::EVENT_ID_MAX_VALUE)
            .max_notifiers(services::MAX_NOTIFIERS)
            .max_listeners(services::MAX_LISTENERS)
            .max_nodes(services::MAX_NODES)
            .open_or_create()
            .map_err(|e| err(format!("event {service}"))(&e))
    }

    /// A notifier on event service `service`.
    pub fn notifier(&self, service: &str) -> Result<Notifier<ipc::Service>, PortError> {
        self.event(service)?
            .notifier_builder()
            .create()
            .map_err(|e| err(format!("notifier {service}"))(&e))
    }

    /// A listener on event service `service`.
    pub fn listener(&self, service: &str) -> Result<Listener<ipc::Service>, PortError> {
        self.event(service)?
            .listener_builder()
            .create()
            .map_err(|e| err(format!("listener {service}"))(&e))
    }
}

/// Publishes a copy of `value`. iceoryx2 0.10 makes one heap allocation per loan
/// (iceoryx2.md, upstream issue 101); it is the only allocation on a loop's hot path and is
/// counted separately by the allocation tests.
#[inline]
pub fn publish<T: Debug + Copy + ZeroCopySend>(p: &Pub<T>, value: T) -> Result<(), PortError> {
    crate::alloc_count::note_publish();
    let sample = p.loan_uninit().map_err(|e| err("loan")(&e))?;
    sample
        .write_payload(value)
        .send()
        .map_err(|e| err("send")(&e))?;
    Ok(())
}

/// Stamps `value`'s header with CLOCK_MONOTONIC now and publishes it.
#[inline]
pub fn publish_stamped<T>(p: &Pub<T>, mut value: T) -> Result<(), PortError>
where
    T: Debug + Copy + ZeroCopySend + fjstack_contract::messages::WithHeader,
{
    value.header_mut().stamp_ns = crate::clock::monotonic_ns();
    publish(p, value)
}

/// Drains `s`, calling `f` for each sample in arrival order; returns how many there were.
#[inline]
pub fn drain<T: Debug + Copy + ZeroCopySend>(
    s: &Sub<T>,
    mut f: impl FnMut(&T),
) -> Result<usize, PortError> {
    let mut n = 0;
    while let Some(sample) = s.receive().map_err(|e| err("receive")(&e))? {
        f(&*sample);
        n += 1;
    }
    Ok(n)
}

/// The newest sample of `s`, draining the rest.
#[inline]
pub fn latest<T: Debug + Copy + ZeroCopySend>(s: &Sub<T>) -> Result<Option<T>, PortError> {
    let mut last = None;
    drain(s, |v| last = Some(*v))?;
    Ok(last)
}

/// Waits on `l` up to `timeout`; returns the event ids that arrived (bit i set for id i).
pub fn wait_events(l: &Listener<ipc::Service>, timeout: Duration) -> Result<u8, PortError> {
    let mut bits = 0u8;
    l.timed_wait(|e| bits |= 1 << (e.id.as_value() & 7), timeout)
        .map_err(|e| err("wait")(&e))?;
    Ok(bits)
}

/// Takes the events already pending on `l` without blocking.
pub fn take_events(l: &Listener<ipc::Service>) -> Result<u8, PortError> {
    let mut bits = 0u8;
    l.try_wait(|e| bits |= 1 << (e.id.as_value() & 7))
        .map_err(|e| err("wait")(&e))?;
    Ok(bits)
}

/// Notifies `n` with event id `id` (0-7).
#[inline]
pub fn notify(n: &Notifier<ipc::Service>, id: usize) -> Result<(), PortError> {
    notify_count(n, id).map(|_| ())
}

/// Notifies `n` with event id `id` (0-7); returns how many listeners were notified.
#[inline]
pub fn notify_count(n: &Notifier<ipc::Service>, id: usize) -> Result<usize, PortError> {
    n.notify_with_custom_event_id(EventId::new(id))
        .map_err(|e| err("notify")(&e))
}

/// Directories where iceoryx2 keeps a stack's files.
const RESOURCE_DIRS: [&str; 4] = [
    "/dev/shm",
    "/tmp/iceoryx2",
    "/tmp/iceoryx2/nodes",
    "/tmp/iceoryx2/services",
];

/// Lists the stack's iceoryx2 files still present, and the per-node directories (under
/// `/tmp/iceoryx2/nodes/<node-id>/`, whose names carry no prefix) that hold such files.
pub fn stack_files(stack_id: &str) -> Vec<std::path::PathBuf> {
    let prefix = resource_prefix(stack_id);
    let ours = |e: &std::fs::DirEntry| e.file_name().to_string_lossy().starts_with(&prefix);
    let mut out: Vec<_> = RESOURCE_DIRS
        .iter()
        .filter_map(|d| std::fs::read_dir(d).ok())
        .flat_map(|entries| entries.flatten())
        .filter(ours)
        .map(|e| e.path())
        .collect();
    if let Ok(nodes) = std::fs::read_dir("/tmp/iceoryx2/nodes") {
        for node in nodes.flatten().filter(|e| e.path().is_dir()) {
            let holds_ours = std::fs::read_dir(node.path())
                .is_ok_and(|mut es| es.any(|e| e.is_ok_and(|e| ours(&e))));
            if holds_ours {
                out.push(node.path());
            }
        }
    }
    out
}

/// Removes this stack's iceoryx2 files (shared memory and lock files); returns how many.
/// Only for a stack whose processes have all exited.
pub fn remove_stack_files(stack_id: &str) -> usize {
    stack_files(stack_id)
        .iter()
        .filter(|p| {
            if p.is_dir() {
                std::fs::remove_dir_all(p)
            } else {
                std::fs::remove_file(p)
            }
            .is_ok()
        })
        .count()
}

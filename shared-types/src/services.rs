//! Service names under an instance prefix, and the quality of service of every service, in one
//! place: the daemon creates each service with these settings, the plant and the clients open it.

/// The instance used when none is configured.
pub const DEFAULT_INSTANCE: &str = "exoteach";
/// The longest instance name, in bytes (it is also a file-name prefix).
pub const INSTANCE_NAME_MAX: usize = 48;

/// Why an instance name is not usable.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("instance name {name:?}: {rule}")]
pub struct InstanceError {
    /// The name given.
    pub name: String,
    /// The rule broken.
    pub rule: &'static str,
}

/// Checks an instance name: 1..=INSTANCE_NAME_MAX bytes of `[A-Za-z0-9_-]`. (No `.` and no `/`:
/// the name followed by `.` is the prefix of the instance's files, which must not be the prefix
/// of another instance's files.)
pub fn check_instance(name: &str) -> Result<(), InstanceError> {
    let err = |rule| InstanceError {
        name: name.to_owned(),
        rule,
    };
    if name.is_empty() {
        return Err(err("must not be empty"));
    }
    if name.len() > INSTANCE_NAME_MAX {
        return Err(err("must have at most 48 bytes"));
    }
    if !name
        .bytes()
        .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
    {
        return Err(err("may use only A-Z a-z 0-9 _ -"));
    }
    Ok(())
}

/// The names of an instance's services: `"<instance>/plant/state"` and so on.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServiceNames {
    instance: String,
}

impl ServiceNames {
    /// The names under `instance` (checked by [`check_instance`]).
    pub fn new(instance: &str) -> Result<Self, InstanceError> {
        check_instance(instance)?;
        Ok(ServiceNames {
            instance: instance.to_owned(),
        })
    }

    /// The instance.
    pub fn instance(&self) -> &str {
        &self.instance
    }

    fn name(&self, service: &str) -> String {
        format!("{}/{service}", self.instance)
    }

    /// pub-sub `JointState`, plant -> daemon, monitors.
    pub fn plant_state(&self) -> String {
        self.name("plant/state")
    }

    /// pub-sub `JointCommand`, daemon -> plant.
    pub fn plant_command(&self) -> String {
        self.name("plant/command")
    }

    /// pub-sub `InteractionTorque`, teacher -> plant.
    pub fn plant_interaction(&self) -> String {
        self.name("plant/interaction")
    }

    /// req-resp `ControlRequest` -> `ControlResponse`.
    pub fn control(&self) -> String {
        self.name("control")
    }

    /// req-resp `DemoChunk` -> `DemoAck`.
    pub fn demos(&self) -> String {
        self.name("demos")
    }

    /// pub-sub `DaemonStatus`, about 50 Hz, history 1.
    pub fn status(&self) -> String {
        self.name("status")
    }

    /// pub-sub `TrackingSample`, every control cycle.
    pub fn tracking(&self) -> String {
        self.name("tracking")
    }
}

/// Quality of service of a publish-subscribe service.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PubSubQos {
    /// Samples a subscriber receives on connection (the newest ones).
    pub history: usize,
    /// Samples a subscriber's buffer holds.
    pub subscriber_buffer: usize,
    /// Publishers at most.
    pub max_publishers: usize,
    /// Subscribers at most.
    pub max_subscribers: usize,
    /// Nodes that may open the service at most.
    pub max_nodes: usize,
    /// A full subscriber buffer drops its oldest sample (true), instead of making the publisher
    /// wait (the notes: waiting blocked forever even after the subscriber died).
    pub safe_overflow: bool,
}

/// Quality of service of a request-response service.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReqRespQos {
    /// Clients at most.
    pub max_clients: usize,
    /// Servers at most.
    pub max_servers: usize,
    /// Requests a client may have in flight.
    pub max_active_requests_per_client: usize,
    /// Responses buffered per request.
    pub max_response_buffer: usize,
    /// Nodes that may open the service at most.
    pub max_nodes: usize,
}

/// `plant/state`: the newest states matter; history 1 lets a late subscriber (the daemon in
/// lockstep, a monitor) get the current state at once. One publisher: a second plant on the same
/// instance is refused.
pub const PLANT_STATE_QOS: PubSubQos = PubSubQos {
    history: 1,
    subscriber_buffer: 8,
    max_publishers: 1,
    max_subscribers: 8,
    max_nodes: 32,
    safe_overflow: true,
};

/// `plant/command`: the plant applies the newest; history 1 so that a command sent before the
/// plant's subscriber connected still arrives (lockstep start-up).
pub const PLANT_COMMAND_QOS: PubSubQos = PubSubQos {
    history: 1,
    subscriber_buffer: 8,
    max_publishers: 1,
    max_subscribers: 4,
    max_nodes: 32,
    safe_overflow: true,
};

/// `plant/interaction`: the plant applies the newest.
pub const PLANT_INTERACTION_QOS: PubSubQos = PubSubQos {
    history: 1,
    subscriber_buffer: 8,
    max_publishers: 2,
    max_subscribers: 4,
    max_nodes: 32,
    safe_overflow: true,
};

/// `status`: only the newest matters; history 1 so that `exoteach status` gets it at once.
pub const STATUS_QOS: PubSubQos = PubSubQos {
    history: 1,
    subscriber_buffer: 2,
    max_publishers: 1,
    max_subscribers: 16,
    max_nodes: 32,
    safe_overflow: true,
};

/// `tracking` on the realtime clock: every cycle; 1024 samples are 1 s at 1 kHz, room for a
/// recorder's stalls (the `seq` tells a recorder what it lost). The publisher's segment holds
/// every subscriber's buffer (368 bytes a sample) and is locked with the daemon's memory:
/// 4 x 1024 samples are 1.5 MiB, where 8 x 4096 were 13 MiB (docs/decisions.md, Memory).
pub const TRACKING_QOS: PubSubQos = PubSubQos {
    history: 0,
    subscriber_buffer: 1024,
    max_publishers: 1,
    max_subscribers: 4,
    max_nodes: 32,
    safe_overflow: true,
};

/// `tracking` on the lockstep clock, which runs many times faster than real time: 4096 samples
/// a subscriber (a reader descheduled for 40 ms on a loaded machine loses none).
pub const TRACKING_LOCKSTEP_QOS: PubSubQos = PubSubQos {
    subscriber_buffer: 4096,
    max_subscribers: 8,
    ..TRACKING_QOS
};

/// The `tracking` QoS the daemon creates on `clock`.
pub fn tracking_qos(clock: crate::Clock) -> PubSubQos {
    match clock {
        crate::Clock::Realtime => TRACKING_QOS,
        crate::Clock::Lockstep => TRACKING_LOCKSTEP_QOS,
    }
}

/// `control`: a few clients with a few requests each.
pub const CONTROL_QOS: ReqRespQos = ReqRespQos {
    max_clients: 16,
    max_servers: 1,
    max_active_requests_per_client: 4,
    max_response_buffer: 4,
    max_nodes: 32,
};

/// `demos`: stop and wait (one chunk in flight per upload), a few uploaders.
pub const DEMOS_QOS: ReqRespQos = ReqRespQos {
    max_clients: 8,
    max_servers: 1,
    max_active_requests_per_client: 2,
    max_response_buffer: 2,
    max_nodes: 32,
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_under_the_instance() {
        let n = ServiceNames::new(DEFAULT_INSTANCE).unwrap();
        assert_eq!(n.plant_state(), "exoteach/plant/state");
        assert_eq!(n.plant_command(), "exoteach/plant/command");
        assert_eq!(n.plant_interaction(), "exoteach/plant/interaction");
        assert_eq!(n.control(), "exoteach/control");
        assert_eq!(n.demos(), "exoteach/demos");
        assert_eq!(n.status(), "exoteach/status");
        assert_eq!(n.tracking(), "exoteach/tracking");
        assert_eq!(ServiceNames::new("t-1_x").unwrap().status(), "t-1_x/status");
    }

    #[test]
    fn instance_names_follow_the_rule() {
        for bad in [
            "",
            "a/b",
            "a.b",
            "a b",
            "é",
            &"x".repeat(INSTANCE_NAME_MAX + 1),
        ] {
            assert!(ServiceNames::new(bad).is_err(), "{bad:?}");
        }
        assert!(check_instance(&"x".repeat(INSTANCE_NAME_MAX)).is_ok());
    }

    #[test]
    fn qos_follows_the_notes() {
        for qos in [
            PLANT_STATE_QOS,
            PLANT_COMMAND_QOS,
            PLANT_INTERACTION_QOS,
            STATUS_QOS,
            TRACKING_QOS,
            TRACKING_LOCKSTEP_QOS,
        ] {
            assert!(
                qos.safe_overflow,
                "safe overflow must stay on (a full buffer blocked forever)"
            );
            assert!(qos.history <= qos.subscriber_buffer);
        }
        assert_eq!(STATUS_QOS.history, 1);
    }
}

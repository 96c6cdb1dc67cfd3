//! The control loop's seams to the outside: the robot ([`PlantPort`]: joint states in, torque
//! commands out) and the tracking stream ([`TrackingPort`]). The iceoryx2 services are one
//! implementation of each; a hardware driver would be another plant port.

use std::rc::Rc;

use shared_types::ipc::{
    Checked, CommandPublisher, Ipc, IpcError, IpcSettings, StateSubscriber, TrackingPublisher,
};
use shared_types::{JointCommand, JointState, TrackingSample};

/// The robot as the control loop sees it. Both calls are made on the loop thread, every cycle:
/// they must not block, allocate or lock.
pub trait PlantPort {
    /// Why a call failed.
    type Error;
    /// The oldest joint state not read yet, validated; `Ok(None)` when none waits.
    fn receive_state(&mut self) -> Result<Option<Checked<JointState>>, Self::Error>;
    /// Sends a torque command.
    fn send_command(&mut self, command: &JointCommand) -> Result<(), Self::Error>;
}

/// Where the control loop's tracking samples go, one per cycle (same rules as [`PlantPort`]).
pub trait TrackingPort {
    /// Why a send failed.
    type Error;
    /// Sends a tracking sample.
    fn send_tracking(&mut self, sample: &TrackingSample) -> Result<(), Self::Error>;
}

/// The plant over iceoryx2: `plant/state` in, `plant/command` out.
pub struct IpcPlant {
    states: StateSubscriber,
    commands: CommandPublisher,
    _node: Rc<Ipc>,
}

/// The `tracking` service.
pub struct IpcTracking {
    tracking: TrackingPublisher,
    _node: Rc<Ipc>,
}

/// Opens the loop's iceoryx2 ports on one node of its own (ports of `ipc::Service` are not
/// `Send`: call this on the loop thread).
pub fn open_ipc(settings: &IpcSettings) -> Result<(IpcPlant, IpcTracking), IpcError> {
    let node = Rc::new(Ipc::new(settings, "exoteachd-loop")?);
    let states = node.open_plant_state().and_then(|s| s.subscriber())?;
    let commands = node.open_plant_command().and_then(|s| s.publisher())?;
    let tracking = node.open_tracking().and_then(|s| s.publisher())?;
    Ok((
        IpcPlant {
            states,
            commands,
            _node: Rc::clone(&node),
        },
        IpcTracking {
            tracking,
            _node: node,
        },
    ))
}

impl PlantPort for IpcPlant {
    type Error = IpcError;

    fn receive_state(&mut self) -> Result<Option<Checked<JointState>>, IpcError> {
        self.states.receive()
    }

    fn send_command(&mut self, command: &JointCommand) -> Result<(), IpcError> {
        self.commands.send(command).map(|_| ())
    }
}

impl TrackingPort for IpcTracking {
    type Error = IpcError;

    fn send_tracking(&mut self, sample: &TrackingSample) -> Result<(), IpcError> {
        self.tracking.send(sample).map(|_| ())
    }
}

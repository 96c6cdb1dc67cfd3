//! The plant process, `exoteach-plant run`: publishes a `JointState` every step and applies the
//! newest valid command and interaction torque ([`drive`]) on the realtime or the lockstep clock
//! (sim-plant/README.md); SIGTERM or SIGINT stops it cleanly with a one-line report.

pub mod config;
pub mod drive;
pub mod sensor;

use std::path::PathBuf;
use std::time::{Duration, Instant};

use shared_types::JointState;
use shared_types::ipc::{
    CommandSubscriber, InteractionSubscriber, Ipc, IpcError, IpcSettings, StatePublisher,
};
use shared_types::{services, signals};

use crate::simulator::{SimError, Simulator, State, StepError};
use config::{ConfigError, PlantConfig};
use drive::Drive;
use sensor::Sensor;
use shared_types::Clock;
use shared_types::ticker::{Lateness, Ticker};
use shared_types::time::{Backoff, monotonic_ns};

/// Arguments of `exoteach-plant run`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The plant's configuration (TOML).
    #[arg(long)]
    pub config: PathBuf,
    /// The iceoryx2 instance (service prefix); overrides the configuration.
    #[arg(long)]
    pub instance: Option<String>,
    /// The clock; overrides the configuration.
    #[arg(long, value_enum)]
    pub clock: Option<Clock>,
}

/// Why the plant process stopped with an error.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PlantError {
    /// The configuration cannot be used.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// SIGTERM or SIGINT cannot be caught (the message names the signal).
    #[error(transparent)]
    Signals(#[from] shared_types::signals::SignalError),
    /// An iceoryx2 operation failed.
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// The daemon did not create its services in time.
    #[error(
        "service {service:?} still does not exist after {timeout} s (connect_timeout): \
         start exoteachd on instance {instance:?} first"
    )]
    NoDaemon {
        /// The first service missing.
        service: String,
        /// How long the plant waited, s.
        timeout: f64,
        /// The iceoryx2 instance.
        instance: String,
    },
    /// The simulator cannot be built.
    #[error(transparent)]
    Simulator(#[from] SimError),
    /// A step was refused: a torque or the integrated state is not finite.
    #[error("the simulation failed at step {step}: {source}")]
    Step {
        /// The step.
        step: u64,
        /// What was not finite.
        source: StepError,
    },
}

/// Runs the plant process until SIGTERM or SIGINT.
pub fn run(args: Args) -> Result<(), PlantError> {
    let config = PlantConfig::load(&args.config, args.instance.as_deref(), args.clock)?;
    signals::catch_stop().map_err(PlantError::Signals)?;
    shared_types::time::set_timer_slack(1_000);
    let settings = IpcSettings::new(&config.instance, &config.root_path)?;
    // The plant trusts no folder or file another user could have made or could change.
    let ipc = Ipc::new_checked(&settings, "exoteach-plant")?;
    let result = serve(&ipc, &config);
    // The last process of an instance removes iceoryx2's leftover global segment: the plant is
    // usually the last to stop.
    ipc.close();
    result
}

/// Opens the ports and runs the clock's loop until asked to stop.
fn serve(ipc: &Ipc, config: &PlantConfig) -> Result<(), PlantError> {
    let Some(ports) = Ports::open(ipc, config.connect_timeout)? else {
        return Ok(()); // asked to stop while waiting for the daemon
    };
    let mut plant = Plant::new(config)?;
    let result = match config.clock {
        Clock::Realtime => {
            // Below the daemon's control loop; what the system refuses is one warning.
            let report = shared_types::rt::apply_to_current_thread(&config.realtime, "the plant");
            if let Some(warning) = report.warning {
                tracing::warn!("{warning}");
            }
            // Spinning is only sensible on a SCHED_FIFO thread (docs/decisions.md, Runtime).
            let spin_ns = if report.fifo { config.spin_ns } else { 0 };
            plant.run_realtime(&ports, spin_ns)
        }
        Clock::Lockstep => plant.run_lockstep(&ports),
    };
    tracing::info!("{}", plant.report());
    result
}

/// The plant's ports.
pub struct Ports {
    state: StatePublisher,
    command: CommandSubscriber,
    interaction: InteractionSubscriber,
}

impl Ports {
    /// Opens the plant's services, retrying every 10 ms for up to `timeout` s; `None` if a
    /// shutdown was requested meanwhile.
    pub fn open(ipc: &Ipc, timeout: f64) -> Result<Option<Ports>, PlantError> {
        let start = Instant::now();
        loop {
            match Self::try_open(ipc) {
                Ok(ports) => return Ok(Some(ports)),
                Err(IpcError::DoesNotExist { service }) => {
                    if stop_requested() {
                        return Ok(None);
                    }
                    if start.elapsed().as_secs_f64() >= timeout {
                        return Err(PlantError::NoDaemon {
                            service,
                            timeout,
                            instance: ipc.settings().instance().to_owned(),
                        });
                    }
                    std::thread::sleep(Duration::from_millis(10));
                }
                Err(e) => return Err(e.into()),
            }
        }
    }

    /// Opens the services the daemon created, with exactly its QoS: a command service with room
    /// for a second publisher (or a state service for a second plant) is not the daemon's, so the
    /// plant takes commands from the daemon's one publisher only.
    fn try_open(ipc: &Ipc) -> Result<Ports, IpcError> {
        let state = ipc.open_plant_state()?;
        state.require_qos(services::PLANT_STATE_QOS)?;
        let command = ipc.open_plant_command()?;
        command.require_qos(services::PLANT_COMMAND_QOS)?;
        let interaction = ipc.open_plant_interaction()?;
        interaction.require_qos(services::PLANT_INTERACTION_QOS)?;
        ipc.check_files()?;
        Ok(Ports {
            state: state.publisher()?,
            command: command.subscriber()?,
            interaction: interaction.subscriber()?,
        })
    }
}

/// The simulated robot with its drive and sensors.
pub struct Plant {
    sim: Simulator,
    state: State,
    sensor: Sensor,
    drive: Drive,
    dt_ns: u64,
    step: u64,
    tau_command: Vec<f64>,
    tau_total: Vec<f64>,
    msg: JointState,
    /// Realtime: the wake-ups' lateness.
    lateness: Lateness,
    /// Realtime: periods skipped because a wake-up came more than a period late.
    overruns: u64,
    started: Option<Instant>,
}

impl Plant {
    /// A plant at rest at the configured initial posture.
    pub fn new(config: &PlantConfig) -> Result<Plant, PlantError> {
        let sim = Simulator::new(config.model.clone(), config.options)?;
        let n = config.model.nv();
        let effort: Vec<f64> = (0..n)
            .map(|i| config.model.joint(i).limits.effort.unwrap_or(f64::INFINITY))
            .collect();
        let realtime = config.clock == Clock::Realtime;
        let timeout = if realtime {
            config.command_timeout_ns
        } else {
            config.command_timeout_steps
        };
        Ok(Plant {
            sim,
            state: State::at_rest(config.q0.clone()),
            sensor: Sensor::new(
                config.noise_seed,
                config.position_std.clone(),
                config.velocity_std.clone(),
                config.encoder_resolution.clone(),
            ),
            drive: {
                let drive = Drive::new(&effort, timeout, realtime)
                    .with_max_state_lag(config.command_state_lag_steps);
                if config.wait_for_interaction {
                    drive.with_hand_in_loop()
                } else {
                    drive
                }
            },
            dt_ns: (config.options.dt * 1e9).round() as u64,
            step: 0,
            tau_command: vec![0.0; n],
            tau_total: vec![0.0; n],
            msg: JointState {
                count: n as u32,
                ..JointState::default()
            },
            lateness: Lateness::default(),
            overruns: 0,
            started: None,
        })
    }

    /// Publishes the measured state of the current step (`tau_applied`: the command torque of the
    /// step that led to it).
    fn publish(&mut self, ports: &Ports) -> Result<(), PlantError> {
        let n = self.tau_command.len();
        self.msg.seq = self.step;
        self.msg.sim_time_ns = self.step.saturating_mul(self.dt_ns);
        self.msg.overruns = u32::try_from(self.overruns).unwrap_or(u32::MAX);
        let JointState {
            q, dq, tau_applied, ..
        } = &mut self.msg;
        self.sensor
            .measure(&self.state.q, &self.state.dq, &mut q[..n], &mut dq[..n]);
        tau_applied[..n].copy_from_slice(&self.tau_command);
        self.msg.stamp_ns = monotonic_ns();
        ports.state.send(&self.msg)?;
        Ok(())
    }

    /// One integration step under the drive's torques for `now` (ns or step).
    fn integrate(&mut self, now: u64) -> Result<(), PlantError> {
        self.drive
            .torques(now, &mut self.tau_command, &mut self.tau_total);
        self.sim
            .step(&mut self.state, &self.tau_total)
            .map_err(|source| PlantError::Step {
                step: self.step,
                source,
            })?;
        self.step += 1;
        Ok(())
    }

    /// Offers every interaction torque received so far to the drive.
    fn drain_interactions(&mut self, ports: &Ports, now: u64) -> Result<(), PlantError> {
        while let Some(msg) = ports.interaction.receive()? {
            let _ = self.drive.offer_interaction(msg, now);
        }
        Ok(())
    }

    /// The realtime loop, until SIGTERM/SIGINT: steps on absolute deadlines every `dt`, the
    /// last `spin_ns` before each spun (only sensible with SCHED_FIFO).
    pub fn run_realtime(&mut self, ports: &Ports, spin_ns: u64) -> Result<(), PlantError> {
        self.started = Some(Instant::now());
        self.publish(ports)?;
        let mut ticker = Ticker::new(monotonic_ns(), self.dt_ns, spin_ns);
        while !stop_requested() {
            let tick = ticker.wait();
            let now = tick.deadline_ns + tick.lateness_ns;
            self.lateness.record(tick.lateness_ns);
            self.overruns += tick.missed;
            while let Some(msg) = ports.command.receive()? {
                let _ = self.drive.offer_command(msg, now, self.step);
            }
            self.drain_interactions(ports, now)?;
            self.integrate(now)?;
            self.publish(ports)?;
        }
        Ok(())
    }

    /// The lockstep loop, until SIGTERM/SIGINT: after publishing state k, waits for the command
    /// answering k (and, with the hand in the loop, the interaction torque answering k), then
    /// integrates step k.
    pub fn run_lockstep(&mut self, ports: &Ports) -> Result<(), PlantError> {
        self.started = Some(Instant::now());
        self.publish(ports)?;
        let mut backoff = Backoff::default();
        let mut last_connect = Instant::now();
        let (mut commanded, mut handled) = (false, false);
        while !stop_requested() {
            let step = self.step;
            let mut received = false;
            if !commanded && let Some(msg) = ports.command.receive()? {
                received = true;
                commanded = self.drive.offer_command(msg, 0, step).is_ok();
            }
            if self.drive.hand_in_loop() {
                while !handled && let Some(msg) = ports.interaction.receive()? {
                    received = true;
                    handled = self.drive.offer_interaction(msg, step).is_ok();
                }
            } else if commanded {
                self.drain_interactions(ports, step)?;
                handled = true;
            }
            if commanded && handled {
                self.integrate(step)?;
                self.publish(ports)?;
                (commanded, handled) = (false, false);
                backoff.reset();
            } else if !received {
                // Late subscribers get the current state (history) only when the publisher
                // updates its connections.
                if last_connect.elapsed() > Duration::from_millis(10) {
                    ports.state.update_connections()?;
                    last_connect = Instant::now();
                }
                backoff.wait();
            }
        }
        Ok(())
    }

    /// One line: steps, timing and what the drive dropped (key=value, for logs and tests).
    pub fn report(&self) -> String {
        let c = &self.drive.counters;
        let wall = self.started.map_or(0.0, |s| s.elapsed().as_secs_f64());
        let lateness = self.lateness.summary();
        format!(
            "stopped steps={} sim_time_s={:.3} wall_s={wall:.3} overruns={} median_lateness_us={} p99_lateness_us={} max_lateness_us={} \
             commands={} invalid_commands={} stale_commands={} command_timeouts={} interactions={} invalid_interactions={} stale_interactions={}",
            self.step,
            self.step as f64 * self.dt_ns as f64 * 1e-9,
            self.overruns,
            lateness.median_ns / 1000,
            lateness.p99_ns / 1000,
            lateness.max_ns / 1000,
            c.commands,
            c.invalid_commands,
            c.stale_commands,
            c.command_timeouts,
            c.interactions,
            c.invalid_interactions,
            c.stale_interactions,
        )
    }
}

/// Whether SIGTERM or SIGINT arrived.
fn stop_requested() -> bool {
    signals::received().is_some()
}

//! The wire contract's tests, one binary: layouts (Rust and the Python mirror), the iceoryx2
//! exchange, the Python client.

mod ipc_exchange;
#[allow(unsafe_code)]
mod layout;
#[allow(unsafe_code)]
mod measure;
mod python_client;
#[allow(unsafe_code)]
mod python_layout;

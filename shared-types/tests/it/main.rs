//! The wire contract's tests, one binary: layouts (Rust and the Python mirror), the iceoryx2
//! exchange, the Python client.

mod ipc_exchange;
mod layout;
mod measure;
mod python_client;
mod python_layout;

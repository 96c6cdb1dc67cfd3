//! Control laws and safety checks: pure, allocation-free, called from the control loop.

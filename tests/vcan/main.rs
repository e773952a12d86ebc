//! Integration tests against a real SocketCAN `vcan0` (feature `vcan-tests`; run by
//! `tests/vcan/run`, which boots a VM when the host kernel has no vcan).

mod infra;

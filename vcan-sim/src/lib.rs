//! vcan-sim: a simulated rehabilitation robot that feeds the bus (see the vcan-sim issue).

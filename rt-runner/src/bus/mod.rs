//! Transports between the runner and the robot.

pub mod can;

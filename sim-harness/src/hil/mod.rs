//! Hardware-in-the-loop: the simulator stands in for the robot across a real zenoh link, so
//! that the runtime binary is tested exactly as it runs on the TurtleBot.

pub mod faults;
pub mod serve;

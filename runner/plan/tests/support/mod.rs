pub mod sim_frame;

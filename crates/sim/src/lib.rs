//! panonav-sim

//! panonav-agent

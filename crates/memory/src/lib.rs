//! panonav-memory

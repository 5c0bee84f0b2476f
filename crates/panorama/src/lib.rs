//! panonav-panorama

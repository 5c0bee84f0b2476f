//! Basis Universal textures: the `.basis` container (`container`), decoding `.basis` and
//! KTX2 to RGBA8 mip levels (`decode`, what the glTF reader's `GOOGLE_texture_basis` and
//! `KHR_texture_basisu` use) and encoding them ([`encode`], for test scenes and tools).

pub(crate) mod container;
pub(crate) mod decode;
pub mod encode;
mod error;

pub use encode::{encode_basis, encode_ktx2, BasisCodec, EncodeError};
pub use error::TextureError;

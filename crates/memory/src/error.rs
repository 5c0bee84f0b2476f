//! Errors of the memory crate.

/// Why a memory queue or policy could not be built.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum MemoryError {
    #[error("a memory queue needs a capacity of at least 1 (got 0); to run without memory use the memory policy \"never\" instead")]
    ZeroCapacity,
    #[error("unknown memory policy {0:?}; use one of \"when-full\" (the paper's), \"always\" or \"never\"")]
    UnknownPolicy(String),
}

//! The Dynamic Bounded Memory Queue of PanoNav (paper, "Navigation Decision-Making with Dynamic
//! Memory"): a FIFO of the last `n` global summaries, with the full flag `f_t`, and the policy
//! that decides when the queue enters the decision input.

mod error;
mod policy;
mod queue;

pub use error::MemoryError;
pub use policy::MemoryPolicy;
pub use queue::MemoryQueue;

/// The paper's memory capacity n (its ablation finds 5 best).
pub const DEFAULT_CAPACITY: usize = 5;

//! `panonav.MemoryQueue`: the paper's bounded FIFO memory (`panonav_memory::MemoryQueue`) of
//! arbitrary Python objects, for people building their own agents.

use crate::errors::value_err;
use panonav_memory::MemoryQueue;
use pyo3::gc::PyVisit;
use pyo3::prelude::*;
use pyo3::types::PyList;
use pyo3::PyTraverseError;

/// A FIFO of at most `capacity` entries (capacity >= 1): push appends the newest entry and,
/// once the queue is full, drops and returns the oldest. `is_full` is the paper's flag f_t.
/// len(q), iter(q) (oldest first), q.items(), q.newest, q.oldest, q.clear().
#[pyclass(name = "MemoryQueue", module = "panonav")]
pub struct PyMemoryQueue {
    queue: MemoryQueue<Py<PyAny>>,
}

#[pymethods]
impl PyMemoryQueue {
    #[new]
    fn new(capacity: usize) -> PyResult<Self> {
        Ok(Self {
            queue: MemoryQueue::new(capacity).map_err(|e| value_err(e.to_string()))?,
        })
    }

    /// Appends `entry` as the newest; returns the entry dropped to make room, or None.
    fn push(&mut self, entry: Py<PyAny>) -> Option<Py<PyAny>> {
        self.queue.push(entry)
    }

    /// The entries, oldest first (a new list).
    fn items<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        PyList::new(py, self.queue.iter().map(|e| e.clone_ref(py)))
    }

    /// True once the queue holds `capacity` entries (the paper's full flag f_t).
    #[getter]
    fn is_full(&self) -> bool {
        self.queue.is_full()
    }

    /// The maximum number of entries n.
    #[getter]
    fn capacity(&self) -> usize {
        self.queue.capacity()
    }

    /// The newest entry, or None.
    #[getter]
    fn newest(&self, py: Python<'_>) -> Option<Py<PyAny>> {
        self.queue.newest().map(|e| e.clone_ref(py))
    }

    /// The oldest entry, or None.
    #[getter]
    fn oldest(&self, py: Python<'_>) -> Option<Py<PyAny>> {
        self.queue.oldest().map(|e| e.clone_ref(py))
    }

    /// Empties the queue; the capacity stays.
    fn clear(&mut self) {
        self.queue.clear();
    }

    fn __len__(&self) -> usize {
        self.queue.len()
    }

    fn __iter__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.items(py)?.into_any().try_iter().map(|i| i.into_any())
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let items = self.items(py)?.repr()?.to_string();
        Ok(format!(
            "MemoryQueue(capacity={}, items={items})",
            self.queue.capacity()
        ))
    }

    fn __traverse__(&self, visit: PyVisit<'_>) -> Result<(), PyTraverseError> {
        for e in self.queue.iter() {
            visit.call(e)?;
        }
        Ok(())
    }

    fn __clear__(&mut self) {
        self.queue.clear();
    }
}

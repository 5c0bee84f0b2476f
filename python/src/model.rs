//! Python callables as chat models: [`PyChatModel`] implements `panonav_panorama::ChatModel`
//! over a Python object (a callable, or an object with a `chat` method) that receives one
//! [`ModelRequest`] and returns the answer text. Also the endpoint form of a backend (an
//! OpenAI-compatible URL or a `ModelConfig` dict), resolved by [`backend_from_py`].
//!
//! Threads: the MLLM parser calls the model from several threads at once while the episode
//! loop runs without the GIL; each call attaches to the interpreter for the duration of the
//! Python call only. The first exception a callable raises is kept in [`CallbackState`], the
//! episode's stop flag is set so that the loop ends at its next check, and later calls return
//! at once; `run_episode` re-raises the kept exception once the log is closed.

use crate::convert::{json_dumps, rgb_to_array, to_py};
use panonav_agent::client::{ImageFormat, ModelConfig, OpenAiClient};
use panonav_agent::image_encoding::encode_image;
use panonav_panorama::{
    ChatModel, ChatRequest, ChatResponse, Message, ModelError, Part, ResponseSchema, Role,
};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList, PyString};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::Instant;

/// What the callables of one episode share: the first exception raised and the stop flag.
#[derive(Default)]
pub struct CallbackState {
    error: Mutex<Option<PyErr>>,
    pub stop: Arc<AtomicBool>,
}

impl CallbackState {
    /// Keeps `e` if it is the first error, and asks the episode to stop.
    pub fn fail(&self, e: PyErr) {
        if let Ok(mut slot) = self.error.lock() {
            slot.get_or_insert(e);
        }
        self.stop.store(true, Ordering::SeqCst);
    }

    /// The kept exception, if any (taken out).
    pub fn take_error(&self) -> Option<PyErr> {
        self.error.lock().ok().and_then(|mut e| e.take())
    }
}

/// One request to a Python model backend.
///
/// Attributes: `purpose` ("local:3", "global", "decision", "onestep"; a repair request after
/// an unreadable answer keeps the purpose of the call it repairs and carries no images),
/// `prompt` (every text part joined), `messages` (a list of {"role", "content"} where content
/// is a list of {"type": "text", "text": ...} and {"type": "image", "index": i} parts, the
/// form Hugging Face chat templates take), `images` (PNG bytes, in order), `num_images`,
/// `schema` (the JSON Schema the answer must follow, or None) and `schema_name`. `arrays()`
/// gives the images as numpy uint8 arrays of shape (height, width, 3), RGB order.
#[pyclass(name = "ModelRequest", module = "panonav", frozen)]
pub struct ModelRequest {
    request: ChatRequest,
    png: OnceLock<Vec<Vec<u8>>>,
}

impl ModelRequest {
    pub fn new(request: ChatRequest) -> Self {
        Self {
            request,
            png: OnceLock::new(),
        }
    }

    fn image_parts(&self) -> impl Iterator<Item = &Arc<image::RgbImage>> {
        self.request.messages.iter().flat_map(|m| m.images())
    }

    fn encoded(&self, py: Python<'_>) -> PyResult<&Vec<Vec<u8>>> {
        if let Some(p) = self.png.get() {
            return Ok(p);
        }
        let images: Vec<Arc<image::RgbImage>> = self.image_parts().cloned().collect();
        // encoding is pure Rust work: without the GIL, so that other requests' callables run
        let encoded = py.detach(move || {
            images
                .iter()
                .map(|i| encode_image(i, ImageFormat::Png, 90).map(|(_, b)| b))
                .collect::<Result<Vec<_>, _>>()
        });
        let encoded = encoded.map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(self.png.get_or_init(|| encoded))
    }
}

fn role_name(r: Role) -> &'static str {
    match r {
        Role::System => "system",
        Role::User => "user",
        Role::Assistant => "assistant",
    }
}

#[pymethods]
impl ModelRequest {
    /// A request of your own, e.g. to test a backend: an optional system message, then one
    /// user message with `prompt` followed by `images` (uint8 arrays (height, width, 3), RGB).
    #[new]
    #[pyo3(signature = (prompt, images=None, *, purpose="decision", system=None, schema=None,
        schema_name=None))]
    fn py_new(
        prompt: String,
        images: Option<Vec<Bound<'_, PyAny>>>,
        purpose: &str,
        system: Option<String>,
        schema: Option<&Bound<'_, PyAny>>,
        schema_name: Option<String>,
    ) -> PyResult<Self> {
        let mut messages = Vec::new();
        if let Some(s) = system {
            messages.push(Message::system(s));
        }
        let mut user = Message::user(prompt);
        for (i, img) in images.unwrap_or_default().iter().enumerate() {
            let rgb = crate::convert::array_to_rgb(img, &format!("images[{i}]"))?;
            user.parts.push(Part::Image(Arc::new(rgb)));
        }
        messages.push(user);
        let response_schema = match schema.filter(|s| !s.is_none()) {
            Some(s) => Some(ResponseSchema {
                name: schema_name.unwrap_or_else(|| "answer".into()),
                schema: crate::convert::from_py(s)?,
            }),
            None => None,
        };
        Ok(Self::new(ChatRequest {
            messages,
            response_schema,
            purpose: purpose.to_string(),
        }))
    }

    /// What the request is for: "local:<direction>", "global", "decision" or "onestep" (a
    /// repair request keeps the purpose of the call it repairs).
    #[getter]
    fn purpose(&self) -> &str {
        &self.request.purpose
    }

    /// Every text part of every message, joined (messages by a blank line).
    #[getter]
    fn prompt(&self) -> String {
        self.request
            .messages
            .iter()
            .map(|m| m.text())
            .filter(|t| !t.is_empty())
            .collect::<Vec<_>>()
            .join("\n\n")
    }

    /// The conversation: a list of {"role": "system"|"user"|"assistant", "content": [parts]}
    /// with parts {"type": "text", "text": str} and {"type": "image", "index": i} (i indexes
    /// `images` and `arrays()`).
    #[getter]
    fn messages<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let out = PyList::empty(py);
        let mut index = 0usize;
        for m in &self.request.messages {
            let content = PyList::empty(py);
            for p in &m.parts {
                let part = PyDict::new(py);
                match p {
                    Part::Text(t) => {
                        part.set_item("type", "text")?;
                        part.set_item("text", t)?;
                    }
                    Part::Image(_) => {
                        part.set_item("type", "image")?;
                        part.set_item("index", index)?;
                        index += 1;
                    }
                }
                content.append(part)?;
            }
            let msg = PyDict::new(py);
            msg.set_item("role", role_name(m.role))?;
            msg.set_item("content", content)?;
            out.append(msg)?;
        }
        Ok(out)
    }

    /// The images as PNG bytes, in the order they appear in `messages`.
    #[getter]
    fn images<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyBytes>>> {
        Ok(self
            .encoded(py)?
            .iter()
            .map(|b| PyBytes::new(py, b))
            .collect())
    }

    /// How many images the request carries.
    #[getter]
    fn num_images(&self) -> usize {
        self.image_parts().count()
    }

    /// The images as numpy uint8 arrays of shape (height, width, 3), RGB order (fresh copies).
    fn arrays<'py>(&self, py: Python<'py>) -> Vec<Bound<'py, numpy::PyArray3<u8>>> {
        self.image_parts().map(|i| rgb_to_array(py, i)).collect()
    }

    /// The JSON Schema (a dict) the answer must follow, or None.
    #[getter]
    fn schema(&self, py: Python<'_>) -> PyResult<Option<Py<PyAny>>> {
        self.request
            .response_schema
            .as_ref()
            .map(|s| to_py(py, &s.schema))
            .transpose()
    }

    /// The schema's name ("local_description", "global_summary", "decision"), or None.
    #[getter]
    fn schema_name(&self) -> Option<&str> {
        self.request
            .response_schema
            .as_ref()
            .map(|s| s.name.as_str())
    }

    fn __repr__(&self) -> String {
        format!(
            "ModelRequest(purpose={:?}, messages={}, images={}, schema={:?})",
            self.request.purpose,
            self.request.messages.len(),
            self.num_images(),
            self.schema_name()
        )
    }
}

/// A Python object as a [`ChatModel`].
pub struct PyChatModel {
    call: Py<PyAny>,
    name: String,
    state: Arc<CallbackState>,
}

impl PyChatModel {
    /// `obj.chat` when the object has a callable `chat`, else `obj` itself when callable.
    pub fn new(obj: &Bound<'_, PyAny>, state: Arc<CallbackState>, slot: &str) -> PyResult<Self> {
        let call = match obj.getattr("chat") {
            Ok(m) if m.is_callable() => m,
            _ if obj.is_callable() => obj.clone(),
            _ => {
                return Err(PyTypeError::new_err(format!(
                    "{slot} must be None, an endpoint (a base URL string or a dict with base_url \
                     and model), a callable taking a panonav.ModelRequest and returning str, or \
                     an object with such a chat method; got {}",
                    type_name(obj)
                )))
            }
        };
        let name = match obj.getattr("name") {
            Ok(n) if n.is_instance_of::<PyString>() => n.to_string(),
            _ => obj
                .getattr("__qualname__")
                .or_else(|_| obj.get_type().getattr("__qualname__"))
                .map(|n| n.to_string())
                .unwrap_or_else(|_| "callable".into()),
        };
        Ok(Self {
            call: call.unbind(),
            name: format!("python:{name}"),
            state,
        })
    }
}

fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".into())
}

impl ChatModel for PyChatModel {
    fn name(&self) -> String {
        self.name.clone()
    }

    fn chat(&self, request: &ChatRequest) -> Result<ChatResponse, ModelError> {
        if self.state.stop.load(Ordering::SeqCst) {
            return Err(ModelError::Interrupted);
        }
        let t0 = Instant::now();
        let out = Python::attach(|py| -> PyResult<String> {
            py.check_signals()?; // Ctrl-C while the loop ran without the GIL
            let req = Py::new(py, ModelRequest::new(request.clone()))?;
            let ret = self.call.bind(py).call1((req,))?;
            if let Ok(s) = ret.cast::<PyString>() {
                return Ok(s.to_string());
            }
            if ret.is_instance_of::<PyDict>() || ret.is_instance_of::<PyList>() {
                return json_dumps(&ret);
            }
            Err(PyTypeError::new_err(format!(
                "the model {} must return a str (or a dict, sent as JSON) for the {:?} request; \
                 it returned {}",
                self.name,
                request.purpose,
                type_name(&ret)
            )))
        });
        match out {
            Ok(text) => Ok(ChatResponse {
                text,
                prompt_tokens: None,
                completion_tokens: None,
                seconds: t0.elapsed().as_secs_f64(),
            }),
            Err(e) => {
                let msg = e.to_string();
                self.state.fail(e);
                Err(ModelError::Backend(format!(
                    "the Python model {} raised {msg}",
                    self.name
                )))
            }
        }
    }
}

/// A backend argument (`mllm=` / `llm=`) as a chat model: None; a base URL string or a
/// `ModelConfig` dict (an OpenAI-compatible client); or a Python callable / object with `chat`.
pub fn backend_from_py(
    obj: Option<&Bound<'_, PyAny>>,
    state: &Arc<CallbackState>,
    slot: &str,
) -> PyResult<Option<Arc<dyn ChatModel>>> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(None);
    };
    let config = if let Ok(url) = obj.cast::<PyString>() {
        Some(ModelConfig::new(url.to_string(), "default"))
    } else if let Ok(d) = obj.cast::<PyDict>() {
        let mut v = crate::convert::from_py(d.as_any())?;
        if let Some(m) = v.as_object_mut() {
            m.entry("model").or_insert_with(|| "default".into());
        }
        Some(serde_json::from_value::<ModelConfig>(v).map_err(|e| {
            PyValueError::new_err(format!(
                "{slot}: not a model endpoint config ({e}); give at least base_url, e.g. \
                 {{\"base_url\": \"http://127.0.0.1:8000/v1\", \"model\": \"Qwen/Qwen2.5-VL-7B-Instruct\"}}"
            ))
        })?)
    } else {
        None
    };
    match config {
        Some(c) => {
            let client =
                OpenAiClient::new(c).map_err(|e| PyValueError::new_err(format!("{slot}: {e}")))?;
            Ok(Some(Arc::new(client)))
        }
        None => Ok(Some(Arc::new(PyChatModel::new(obj, state.clone(), slot)?))),
    }
}

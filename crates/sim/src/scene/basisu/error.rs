//! Why a Basis Universal texture (`.basis` or KTX2) could not be decoded.

use basis_universal::TranscodeError;

/// A `.basis` or KTX2 texture that does not decode. The container checks' findings are
/// sentences ([`TextureError::Malformed`]); the `ktx2` reader's and zstd's errors are kept as
/// causes; the C++ transcoder's codes (which have no message of their own) are put in words.
#[derive(Debug, thiserror::Error)]
pub enum TextureError {
    /// The container's bytes are inconsistent, or hold what is not read (a size over the
    /// limit, a format other than ETC1S/UASTC).
    #[error("{0}")]
    Malformed(String),
    #[error("not a readable KTX2 file")]
    Ktx2(#[source] ktx2::ParseError),
    #[error("a .basis file whose level {level} does not transcode ({})", transcode_words(*.code))]
    Transcode { level: usize, code: TranscodeError },
    #[error("KTX2 level {level} does not decompress as zstd within {need} bytes")]
    Zstd {
        level: usize,
        need: usize,
        #[source]
        source: std::io::Error,
    },
}

impl From<String> for TextureError {
    fn from(s: String) -> Self {
        TextureError::Malformed(s)
    }
}

impl From<&str> for TextureError {
    fn from(s: &str) -> Self {
        TextureError::Malformed(s.to_string())
    }
}

/// The transcoder's code as a phrase.
fn transcode_words(code: TranscodeError) -> &'static str {
    match code {
        TranscodeError::TranscodeFormatNotSupported => "the transcoder cannot write RGBA32 for it",
        TranscodeError::ImageLevelNotFound => "the level is not in the file",
        TranscodeError::TranscodeFailed => "its slice data is damaged",
    }
}

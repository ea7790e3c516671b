//! The errors `bt-data` reports (with exit status 2).

use dataset_teacher::augment::run::AugmentError;
use dataset_teacher::build::BuildError;
use dataset_teacher::build::store::StoreError;
use dataset_teacher::corpus::CorpusError;
use dataset_teacher::file_error::FileError;
use dataset_teacher::paper::PaperError;
use dataset_teacher::split::SplitError;
use dataset_teacher::teacher::ClientError;

/// Why a subcommand could not do its work.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// `build` or `merge` failed.
    #[error(transparent)]
    Build(#[from] BuildError),
    /// A build directory could not be read.
    #[error(transparent)]
    Store(#[from] StoreError),
    /// `augment` failed.
    #[error(transparent)]
    Augment(#[from] AugmentError),
    /// `split` failed.
    #[error(transparent)]
    Split(#[from] SplitError),
    /// `paper-splits` failed.
    #[error(transparent)]
    Paper(#[from] PaperError),
    /// A teacher corpus could not be read.
    #[error(transparent)]
    Corpus(#[from] CorpusError),
    /// A configuration or log file could not be read.
    #[error(transparent)]
    File(#[from] FileError),
    /// The teacher client could not be set up.
    #[error("teacher client: {0}")]
    Client(ClientError),
    /// An operating-system resource (a directory, a socket, the async runtime) failed.
    #[error("{what}: {cause}")]
    Io {
        /// What was being done.
        what: String,
        /// The cause.
        cause: std::io::Error,
    },
}

impl Error {
    /// An [`Error::Io`] while doing `what`.
    pub fn io(what: impl std::fmt::Display) -> impl FnOnce(std::io::Error) -> Error {
        move |source| Error::Io { what: what.to_string(), cause: source }
    }
}

// The cause is part of the message, so it is not also the error's `source()` (an error chain
// would print it twice).
impl From<ClientError> for Error {
    fn from(e: ClientError) -> Self {
        Error::Client(e)
    }
}

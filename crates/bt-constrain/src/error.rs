//! Why a constraint could not be built or a token could not be taken.

/// Everything that can go wrong in this crate. Bad input is reported, never panicked on.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ConstrainError {
    /// `allowed_actions` is empty: no tree could be written.
    #[error("the allowed action list is empty: a tree needs at least one action")]
    NoActions,
    /// An allowed primitive or object name is not allowed (bt-core's rule).
    #[error(transparent)]
    Allowed(#[from] bt_core::allowed::AllowedError),
    /// The objects list is given but empty.
    #[error("the available-objects list is empty (leave it out to allow any object name)")]
    NoObjects,
    /// A control or decorator of the structure cannot be used.
    #[error("{id} cannot be used as a {role}: {reason}")]
    UnsupportedNode {
        /// The node type.
        id: String,
        /// `control` or `decorator`.
        role: &'static str,
        /// Why not.
        reason: String,
    },
    /// A subtree name cannot be used.
    #[error("subtree name {name:?} is invalid: {reason}")]
    InvalidSubtree {
        /// The name as given.
        name: String,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// A declared action signature cannot be written as a tree node.
    #[error("action signature '{signature}' cannot be written as a node: {reason}")]
    InvalidSignature {
        /// The signature as declared.
        signature: String,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// A structural limit is zero.
    #[error("structure limit '{0}' must be at least 1")]
    ZeroLimit(&'static str),
    /// The tokenizer's token bytes cannot be recovered.
    #[error("unsupported tokenizer: {0}")]
    Tokenizer(String),
    /// An end-of-sequence token is missing or outside the vocabulary.
    #[error("end-of-sequence token {token} is outside the vocabulary of {vocab} tokens")]
    EosOutOfRange {
        /// The token id.
        token: u32,
        /// The vocabulary size.
        vocab: usize,
    },
    /// No end-of-sequence token was given.
    #[error("at least one end-of-sequence token is needed")]
    NoEos,
    /// The logits are shorter than the tokenizer's vocabulary.
    #[error("logits of length {logits} cannot hold the tokenizer's {vocab} tokens")]
    LogitsTooShort {
        /// The length asked for.
        logits: usize,
        /// The tokenizer's vocabulary size.
        vocab: usize,
    },
    /// A logits slice of the wrong length was passed.
    #[error("logits have length {got}, the vocabulary has {expected} tokens")]
    LogitsLength {
        /// The slice length.
        got: usize,
        /// The vocabulary size.
        expected: usize,
    },
    /// The grammar engine rejected the grammar (a bug in the generated grammar).
    #[error("grammar engine error: {0}")]
    Engine(String),
    /// A token that the mask did not allow was committed.
    #[error("token {token} ({text:?}) does not keep the output a prefix of the required format")]
    TokenNotAllowed {
        /// The token id.
        token: u32,
        /// Its text, for the message.
        text: String,
    },
    /// The output could not be completed by [`crate::TokenConstraint::finish`].
    #[error("could not complete the output within {0} bytes")]
    CannotFinish(usize),
}

/// Result with [`ConstrainError`].
pub type Result<T, E = ConstrainError> = std::result::Result<T, E>;

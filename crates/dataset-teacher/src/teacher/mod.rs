//! The teacher: Scene Analysis, then the Architect, checked by the Conformance Validator, with
//! the Architect re-asked on a failed check.

pub mod client;
pub mod conformance;
pub mod mock;
pub mod parse;
pub mod prompts;

pub use client::{ApiKey, ChatClient, ClientConfig, ClientError, Usage};
pub use conformance::Conformance;
pub use prompts::Prompts;

use serde::{Deserialize, Serialize};

/// Architect attempts per episode by default (the first and two re-asks).
pub const DEFAULT_ARCHITECT_ATTEMPTS: u32 = 3;

/// Which teacher step failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    /// The Scene Analysis call.
    SceneAnalysis,
    /// The Architect call or its check.
    Architect,
}

/// A teacher-annotated episode.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Annotation {
    /// The scene analysis YAML block, stripped.
    pub scene_analysis: String,
    /// The accepted tree, as the Architect wrote it.
    pub tree_xml: String,
    /// Why each earlier Architect answer was rejected, in order.
    pub rejected: Vec<String>,
    /// Tokens used.
    pub usage: Usage,
}

/// Why an episode could not be annotated.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{stage:?} failed: {}", reasons.join("; "))]
pub struct TeacherFailure {
    /// The step that failed.
    pub stage: Stage,
    /// Every attempt's reason, in order.
    pub reasons: Vec<String>,
    /// Tokens used before giving up.
    pub usage: Usage,
    /// Whether the last reason is an endpoint error no retry can cure
    /// ([`ClientError::is_permanent`]): every other episode would fail the same way.
    pub permanent: bool,
}

/// The teacher loop for one model endpoint.
#[derive(Debug, Clone)]
pub struct Teacher {
    /// The endpoint.
    pub client: ChatClient,
    /// The templates.
    pub prompts: Prompts,
    /// The check.
    pub conformance: Conformance,
    /// Architect attempts before the episode is recorded as failed.
    pub architect_attempts: u32,
}

impl Teacher {
    /// A teacher with the embedded prompts, the linear PAL v1 check and 3 Architect attempts.
    pub fn new(client: ChatClient) -> Self {
        Self {
            client,
            prompts: Prompts::default(),
            conformance: Conformance::linear_pal_v1(),
            architect_attempts: DEFAULT_ARCHITECT_ATTEMPTS,
        }
    }

    /// Annotates one episode from its instruction and contact sheet (JPEG).
    pub async fn annotate(&self, instruction: &str, sheet_jpeg: &[u8]) -> Result<Annotation, TeacherFailure> {
        let mut usage = Usage::default();
        let scene_prompt = prompts::render(&self.prompts.scene_analysis, &[("instruction", instruction)]);
        let scene = self.client.complete(&scene_prompt, Some(sheet_jpeg), None).await;
        let scene_analysis = match scene {
            Ok(completion) => {
                usage.add(completion.usage);
                parse::scene_analysis(&completion.content)
                    .ok_or_else(|| ("the Scene Analysis answer is empty".to_owned(), false))
            }
            Err(e) => Err((e.to_string(), e.is_permanent())),
        }
        .map_err(|(reason, permanent)| TeacherFailure {
            stage: Stage::SceneAnalysis,
            reasons: vec![reason],
            usage,
            permanent,
        })?;

        let architect_prompt = prompts::render(
            &self.prompts.architect,
            &[("instruction", instruction), ("scene_analysis", &scene_analysis)],
        );
        let mut rejected: Vec<String> = Vec::new();
        for _ in 0..self.architect_attempts.max(1) {
            let prompt = match rejected.last() {
                None => architect_prompt.clone(),
                Some(reason) => format!(
                    "{architect_prompt}\n\nYour previous answer was rejected: {reason}. Answer again, following every rule."
                ),
            };
            let verdict = match self.client.complete(&prompt, Some(sheet_jpeg), None).await {
                Ok(completion) => {
                    usage.add(completion.usage);
                    match parse::architect_xml(&completion.content) {
                        Some(xml) => self.conformance.check(&xml).map(|()| xml),
                        None => Err("no XML tree in the Architect answer".to_owned()),
                    }
                }
                Err(e) if e.is_permanent() => {
                    rejected.push(e.to_string());
                    return Err(TeacherFailure { stage: Stage::Architect, reasons: rejected, usage, permanent: true });
                }
                Err(e) => Err(e.to_string()),
            };
            match verdict {
                Ok(tree_xml) => return Ok(Annotation { scene_analysis, tree_xml, rejected, usage }),
                Err(reason) => rejected.push(reason),
            }
        }
        Err(TeacherFailure { stage: Stage::Architect, reasons: rejected, usage, permanent: false })
    }
}

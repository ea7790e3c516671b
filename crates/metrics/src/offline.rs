//! The offline (structural) metrics: a predicted tree against the reference tree of the same
//! sample, then aggregated over a set of samples.
//!
//! Per sample ([`OfflineScorer::score`]), with the prediction's tree taken as
//! [`tree_text`] says (raw model text has its tree extracted):
//!
//! | metric | definition | edge cases |
//! |---|---|---|
//! | **XML validity** | the tree is well-formed XML 1.0 (bt-validate `xml_valid`) | no tree in the text, or no prediction: invalid |
//! | **BT-CPP validity** (mmbt's, strict) | BehaviorTree.CPP 4.8.2 would load it with the primitive library registered (bt-validate `btcpp_valid`) | stricter than the reference's check: unknown node IDs, undeclared ports and a missing main tree fail here |
//! | **BT-CPP validity** (the reference's reading) | well-formed, ≥ 1 `BehaviorTree`, each with an `ID` and exactly one child element ([`TreeShape::reference_btcpp`]) | what the reference's `validate_btcpp_format` reported |
//! | **Structural compliance** | the prediction is well-formed and its decorator-tag set ([`TreeShape::decorators`]) equals the reference tree's | judged on every sample, whether or not it is BT-CPP valid; a linear reference requires none of the tags; a reference that is not well-formed has the empty set (as in the reference code) |
//! | **Action Jaccard** | [`jaccard`] of the two action sets ([`TreeShape::actions`]: distinct primitives, structural tags excluded) | 0 when either tree is not well-formed, and 0 when both sets are empty |
//!
//! Aggregates ([`summarize`]) over `n` samples:
//!
//! * XML, BT-CPP (both readings) and structural compliance as [`Ratio`]s over all `n` samples;
//!   also structural compliance among the BT-CPP-valid ones, under each reading
//!   (`structural_of_btcpp`, `structural_of_btcpp_reference`).
//! * **Jaccard, three conventions, labelled as such wherever printed**:
//!   [`OfflineSummary::jaccard_valid`] averages over the (strictly) BT-CPP-valid predictions only,
//!   [`OfflineSummary::jaccard_valid_reference`] over those valid in the reference's reading (what
//!   the reference reports; its `n` is that valid count: a model that emits one perfect tree and
//!   227 broken ones scores 1.0), [`OfflineSummary::jaccard_all`] over all `n` samples with every
//!   strictly invalid prediction counted as 0.
//! * Time: mean ± population std over the samples that carry a time (`None` if none does).
//! * [`OfflineReport`] holds the summary of all samples and of the linear and decorator subsets.
//!
//! ```
//! use metrics::offline::{OfflineScorer, Subset, summarize};
//!
//! let scorer = OfflineScorer::default();
//! let gold = scorer.gold(r#"<root main_tree_to_execute="MainTree"><BehaviorTree ID="MainTree"><Sequence>
//!     <Action ID="NAVIGATE_TO" obj="cup"/><Action ID="GRASP" obj="cup"/></Sequence></BehaviorTree></root>"#, None);
//! assert_eq!(gold.subset, Subset::Linear); // inferred: no decorator tag
//! let good = scorer.score(&gold, Some(r#"<root main_tree_to_execute="MainTree"><BehaviorTree ID="MainTree">
//!     <Sequence><Action ID="GRASP" obj="cup"/></Sequence></BehaviorTree></root>"#));
//! assert!(good.xml_valid && good.btcpp_valid && good.btcpp_valid_reference && good.structural_match);
//! assert_eq!(good.jaccard, 0.5);
//! let broken = scorer.score(&gold, Some("<root><BehaviorTree ID=\"MainTree\">"));
//! assert!(!broken.xml_valid && !broken.structural_match && broken.jaccard == 0.0);
//! let summary = summarize([&good, &broken]);
//! assert_eq!((summary.btcpp_valid.count, summary.btcpp_valid.total), (1, 2));
//! assert_eq!(summary.jaccard_valid.unwrap().mean, 0.5);  // over the 1 valid prediction
//! assert_eq!(summary.jaccard_all.unwrap().mean, 0.25);   // over both, invalid = 0
//! ```

use crate::stats::{MeanStd, Ratio, mean_std};
use crate::structure::{TagSet, TreeShape, jaccard};
use bt_core::extract::tree_text;
use bt_validate::Validator;
use serde::{Deserialize, Serialize};
use std::fmt;

/// Which half of the benchmark a reference tree belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Subset {
    /// A linear tree (one Sequence of Actions).
    Linear,
    /// A tree with decorators (retries, fallbacks, conditions, timeouts, subtrees).
    Decorator,
}

impl Subset {
    /// Reads a subset label: `linear` / `base`, or `decorator` / `decorated` / `augmented`
    /// (any case). `None` for anything else.
    pub fn parse(label: &str) -> Option<Subset> {
        match label.trim().to_ascii_lowercase().as_str() {
            "linear" | "base" => Some(Subset::Linear),
            "decorator" | "decorators" | "decorated" | "augmented" => Some(Subset::Decorator),
            _ => None,
        }
    }
}

impl fmt::Display for Subset {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Subset::Linear => "linear",
            Subset::Decorator => "decorator",
        })
    }
}

/// A reference tree, read once.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GoldTree {
    /// Its shape; `None` when it is not well-formed (then both of its sets are empty).
    pub shape: Option<TreeShape>,
    /// Its subset, as labelled or inferred.
    pub subset: Subset,
}

/// One sample's verdicts.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SampleScore {
    /// The reference tree's subset.
    pub subset: Subset,
    /// The prediction's tree is well-formed XML 1.0.
    pub xml_valid: bool,
    /// BehaviorTree.CPP would load it.
    pub btcpp_valid: bool,
    /// It passes the reference's BT-CPP format check.
    pub btcpp_valid_reference: bool,
    /// Well-formed, and the same decorator-tag set as the reference.
    pub structural_match: bool,
    /// Action Jaccard (0 for a prediction that is not well-formed).
    pub jaccard: f64,
    /// Seconds the prediction took, when known.
    pub time: Option<f64>,
}

/// Scores predictions against reference trees.
#[derive(Debug, Clone)]
pub struct OfflineScorer {
    validator: Validator,
    tags: TagSet,
}

impl Default for OfflineScorer {
    /// The PAL v1 library, every primitive allowed, the paper's five tags.
    fn default() -> Self {
        OfflineScorer::new(Validator::new(bt_core::Registry::pal_v1(), Default::default()), TagSet::Paper)
    }
}

impl OfflineScorer {
    /// A scorer that judges BT-CPP validity with `validator` and compares the tags of `tags`.
    pub fn new(validator: Validator, tags: TagSet) -> Self {
        OfflineScorer { validator, tags }
    }

    /// The tag set compared.
    pub fn tags(&self) -> TagSet {
        self.tags
    }

    /// Reads a reference tree. Without a label the subset is inferred: linear when the tree has
    /// none of the scorer's decorator tags (an unreadable tree is therefore linear).
    pub fn gold(&self, xml: &str, subset: Option<Subset>) -> GoldTree {
        let shape = TreeShape::from_xml(xml);
        let subset = subset.unwrap_or_else(|| match &shape {
            Some(s) if !s.decorators(self.tags).is_empty() => Subset::Decorator,
            _ => Subset::Linear,
        });
        GoldTree { shape, subset }
    }

    /// Scores one prediction (`None`: there is none, every verdict false and Jaccard 0).
    pub fn score(&self, gold: &GoldTree, output: Option<&str>) -> SampleScore {
        let mut score = SampleScore {
            subset: gold.subset,
            xml_valid: false,
            btcpp_valid: false,
            btcpp_valid_reference: false,
            structural_match: false,
            jaccard: 0.0,
            time: None,
        };
        let Some(output) = output else { return score };
        let report = self.validator.validate_model_output(output);
        score.xml_valid = report.xml_valid;
        score.btcpp_valid = report.btcpp_valid;
        let shape = if report.xml_valid { tree_text(output).and_then(|t| TreeShape::from_xml(&t)) } else { None };
        if let Some(shape) = shape {
            score.btcpp_valid_reference = shape.reference_btcpp;
            let empty = TreeShape::default();
            let reference = gold.shape.as_ref().unwrap_or(&empty);
            score.structural_match = shape.decorators(self.tags) == reference.decorators(self.tags);
            if gold.shape.is_some() {
                score.jaccard = jaccard(&shape.actions, &reference.actions);
            }
        }
        score
    }
}

/// The aggregates over a set of samples (see the [module docs](self)).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct OfflineSummary {
    /// Samples.
    pub n: usize,
    /// XML-valid predictions, of all.
    pub xml_valid: Ratio,
    /// BT-CPP-valid predictions, of all.
    pub btcpp_valid: Ratio,
    /// Predictions valid in the reference's BT-CPP reading, of all.
    pub btcpp_valid_reference: Ratio,
    /// Structurally compliant predictions, of all.
    pub structural: Ratio,
    /// Structurally compliant predictions among the BT-CPP-valid ones.
    pub structural_of_btcpp: Ratio,
    /// Structurally compliant predictions among those valid in the reference's reading.
    pub structural_of_btcpp_reference: Ratio,
    /// Action Jaccard over the BT-CPP-valid predictions only.
    pub jaccard_valid: Option<MeanStd>,
    /// Action Jaccard over the predictions valid in the reference's reading only (the reference's
    /// number).
    pub jaccard_valid_reference: Option<MeanStd>,
    /// Action Jaccard over all samples, invalid predictions counted as 0.
    pub jaccard_all: Option<MeanStd>,
    /// Seconds per prediction, over those that carry one.
    pub time: Option<MeanStd>,
}

/// Aggregates sample scores.
pub fn summarize<'a>(scores: impl IntoIterator<Item = &'a SampleScore>) -> OfflineSummary {
    let scores: Vec<&SampleScore> = scores.into_iter().collect();
    let mut s = OfflineSummary { n: scores.len(), ..OfflineSummary::default() };
    for score in &scores {
        s.xml_valid.add(score.xml_valid);
        s.btcpp_valid.add(score.btcpp_valid);
        s.structural.add(score.structural_match);
        s.btcpp_valid_reference.add(score.btcpp_valid_reference);
        if score.btcpp_valid {
            s.structural_of_btcpp.add(score.structural_match);
        }
        if score.btcpp_valid_reference {
            s.structural_of_btcpp_reference.add(score.structural_match);
        }
    }
    s.jaccard_valid = mean_std(scores.iter().filter(|x| x.btcpp_valid).map(|x| x.jaccard));
    s.jaccard_valid_reference = mean_std(scores.iter().filter(|x| x.btcpp_valid_reference).map(|x| x.jaccard));
    s.jaccard_all = mean_std(scores.iter().map(|x| if x.btcpp_valid { x.jaccard } else { 0.0 }));
    s.time = mean_std(scores.iter().filter_map(|x| x.time));
    s
}

/// The summaries of all samples and of each subset.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct OfflineReport {
    /// Every sample.
    pub all: OfflineSummary,
    /// Samples whose reference tree is linear.
    pub linear: OfflineSummary,
    /// Samples whose reference tree has decorators.
    pub decorator: OfflineSummary,
}

impl OfflineReport {
    /// Summarizes `scores` overall and per subset.
    pub fn new(scores: &[SampleScore]) -> OfflineReport {
        let of = |subset| summarize(scores.iter().filter(|s| s.subset == subset));
        OfflineReport { all: summarize(scores), linear: of(Subset::Linear), decorator: of(Subset::Decorator) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tree(body: &str) -> String {
        format!(r#"<root main_tree_to_execute="MainTree"><BehaviorTree ID="MainTree">{body}</BehaviorTree></root>"#)
    }

    const LINEAR: &str = r#"<Sequence><Action ID="NAVIGATE_TO" obj="cup"/><Action ID="GRASP" obj="cup"/>
        <Action ID="PLACE_ON_TOP" obj="table"/><Action ID="RELEASE"/></Sequence>"#;
    const DECORATED: &str = r#"<Sequence><Action ID="NAVIGATE_TO" obj="cup"/>
        <RetryUntilSuccessful num_attempts="3"><Action ID="GRASP" obj="cup"/></RetryUntilSuccessful>
        <Action ID="PLACE_ON_TOP" obj="table"/></Sequence>"#;

    /// Six hand-computed samples: four linear references, two decorated.
    fn samples() -> Vec<SampleScore> {
        let scorer = OfflineScorer::default();
        let linear = scorer.gold(&tree(LINEAR), Some(Subset::Linear));
        let decorated = scorer.gold(&tree(DECORATED), Some(Subset::Decorator));
        let mut scores = vec![
            // 1. identical: valid, compliant, J = 1.
            scorer.score(&linear, Some(&tree(LINEAR))),
            // 2. raw model text, missing RELEASE: J = 3/4; linear: compliant.
            scorer.score(
                &linear,
                Some(&format!(
                    "scene_analysis:\n  target: cup\nPlan:\n```xml\n{}\n```",
                    tree(r#"<Sequence><Action ID="NAVIGATE_TO" obj="cup"/><Action ID="GRASP" obj="cup"/><Action ID="PLACE_ON_TOP" obj="table"/></Sequence>"#)
                )),
            ),
            // 3. well-formed but GRAB is unknown to BT.CPP: not BT-CPP valid; a Fallback breaks compliance.
            scorer.score(
                &linear,
                Some(&tree(r#"<Fallback><Action ID="GRAB" obj="cup"/><Action ID="GRASP" obj="cup"/></Fallback>"#)),
            ),
            // 4. broken XML.
            scorer.score(&linear, Some("<root><BehaviorTree ID=\"MainTree\"><Sequence>")),
            // 5. decorated reference, linear prediction: valid, not compliant, J = 3/3.
            scorer.score(
                &decorated,
                Some(&tree(r#"<Sequence><Action ID="NAVIGATE_TO" obj="cup"/><Action ID="GRASP" obj="cup"/><Action ID="PLACE_ON_TOP" obj="table"/></Sequence>"#)),
            ),
            // 6. decorated reference, no prediction at all.
            scorer.score(&decorated, None),
        ];
        for (s, t) in scores.iter_mut().zip([1.0, 2.0, 3.0, 4.0, 5.0, 6.0]) {
            s.time = Some(t);
        }
        scores
    }

    #[test]
    fn per_sample_verdicts() {
        let s = samples();
        let v: Vec<(bool, bool, bool)> = s.iter().map(|x| (x.xml_valid, x.btcpp_valid, x.structural_match)).collect();
        assert_eq!(
            v,
            [
                (true, true, true),
                (true, true, true),
                (true, false, false),
                (false, false, false),
                (true, true, false),
                (false, false, false)
            ]
        );
        // The reference's reading accepts sample 3 (GRAB is an unknown node, not a shape error).
        let reference: Vec<bool> = s.iter().map(|x| x.btcpp_valid_reference).collect();
        assert_eq!(reference, [true, true, true, false, true, false]);
        let j: Vec<f64> = s.iter().map(|x| x.jaccard).collect();
        // Sample 3: {GRAB, GRASP} vs {NAVIGATE_TO, GRASP, PLACE_ON_TOP, RELEASE} = 1/5 (kept per
        // sample, but not averaged in: it is not BT-CPP valid).
        assert_eq!(j, [1.0, 0.75, 0.2, 0.0, 1.0, 0.0]);
    }

    #[test]
    fn aggregates_by_hand() {
        let s = samples();
        let report = OfflineReport::new(&s);
        let all = report.all;
        assert_eq!(all.n, 6);
        assert_eq!(all.xml_valid, Ratio::new(4, 6));
        assert_eq!(all.btcpp_valid, Ratio::new(3, 6));
        assert_eq!(all.structural, Ratio::new(2, 6));
        assert_eq!(all.structural_of_btcpp, Ratio::new(2, 3));
        assert_eq!(all.btcpp_valid_reference, Ratio::new(4, 6));
        assert_eq!(all.structural_of_btcpp_reference, Ratio::new(2, 4));
        // Reference-valid only: (1 + 0.75 + 0.2 + 1) / 4.
        let reference = all.jaccard_valid_reference.unwrap();
        assert!((reference.mean - 2.95 / 4.0).abs() < 1e-12 && reference.n == 4);
        // Valid only: (1 + 0.75 + 1) / 3; all: (1 + 0.75 + 0 + 0 + 1 + 0) / 6.
        let valid = all.jaccard_valid.unwrap();
        assert!((valid.mean - 2.75 / 3.0).abs() < 1e-12 && valid.n == 3);
        let every = all.jaccard_all.unwrap();
        assert!((every.mean - 2.75 / 6.0).abs() < 1e-12 && every.n == 6);
        let time = all.time.unwrap();
        assert!((time.mean - 3.5).abs() < 1e-12 && (time.std - (35.0f64 / 12.0).sqrt()).abs() < 1e-12);
        assert_eq!((report.linear.n, report.linear.structural), (4, Ratio::new(2, 4)));
        assert_eq!((report.decorator.n, report.decorator.structural), (2, Ratio::new(0, 2)));
        assert_eq!(report.decorator.jaccard_valid.unwrap().mean, 1.0);
        assert_eq!(report.decorator.jaccard_all.unwrap().mean, 0.5);
    }

    #[test]
    fn empty_sets_and_unreadable_references() {
        let scorer = OfflineScorer::default();
        let summary = summarize(std::iter::empty());
        assert_eq!((summary.n, summary.xml_valid.rate(), summary.jaccard_valid), (0, None, None));
        // A broken reference has empty sets: a linear prediction is compliant, Jaccard 0.
        let gold = scorer.gold("<root><BehaviorTree>", None);
        assert_eq!((gold.shape.is_none(), gold.subset), (true, Subset::Linear));
        let s = scorer.score(&gold, Some(&tree(LINEAR)));
        assert!(s.structural_match && s.btcpp_valid && s.jaccard == 0.0, "{s:?}");
        // Two trees without primitives: Jaccard 0, by the reference's convention.
        let bare = scorer.gold(&tree("<Sequence/>"), None);
        assert_eq!(scorer.score(&bare, Some(&tree("<Sequence/>"))).jaccard, 0.0);
    }

    #[test]
    fn tag_set_variants() {
        let inverted = tree(
            r#"<Sequence><Action ID="GRASP" obj="cup"/><Inverter><Action ID="OPEN" obj="box"/></Inverter></Sequence>"#,
        );
        let paper = OfflineScorer::default();
        let reference =
            OfflineScorer::new(Validator::new(bt_core::Registry::pal_v1(), Default::default()), TagSet::Reference);
        let linear = tree(LINEAR);
        // Inverter is not one of the paper's five: compliant against a linear reference there only.
        assert!(paper.score(&paper.gold(&linear, None), Some(&inverted)).structural_match);
        assert!(!reference.score(&reference.gold(&linear, None), Some(&inverted)).structural_match);
        assert_eq!(reference.gold(&inverted, None).subset, Subset::Decorator);
        assert_eq!(paper.gold(&inverted, None).subset, Subset::Linear);
    }

    #[test]
    fn subset_labels() {
        assert_eq!(Subset::parse("Linear"), Some(Subset::Linear));
        assert_eq!(Subset::parse("augmented"), Some(Subset::Decorator));
        assert_eq!(Subset::parse("decorator"), Some(Subset::Decorator));
        assert_eq!(Subset::parse("other"), None);
    }
}
